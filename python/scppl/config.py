"""Typed configuration of the terrain-navigation environment.

Every field is validated in :meth:`EnvConfig.validate`; a bad value raises
:class:`scppl.ConfigError` naming the field and its allowed range.
:meth:`EnvConfig.sim_config` turns it into the one config object the Rust core takes
(``scppl._native.SimConfig``), for a single simulation and for a batch alike.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from scppl import _native
from scppl.errors import ConfigError


@dataclass
class EnvConfig:
    """Configuration of :class:`scppl.TerrainNavEnv`.

    Attributes:
        terrain_seed: seed of the procedural terrain (ignored when ``heightfield`` is given).
        difficulty: terrain difficulty in [0, 1]: 0 gentle rolling ground, 1 steep hills,
            ridges, pits and many rocks. The default 1.0 is the one the study runs use:
            hard enough that driving straight at the goalpoints fails often.
        terrain_size: side of the square procedural map in metres.
        heightfield: optional user height array in metres, ``heights[row, col]`` with
            row ↔ y and col ↔ x, origin at the grid centre, spacing ``cell_size``.
        cell_size: grid spacing in metres (procedural or user heightfield).
        route_seed: seed of the generated route (start pose and goalpoints).
        start_pose: optional ``(x, y, yaw)`` in metres/radians; overrides the generated start.
        goalpoints: optional list of ``(x, y)`` in metres; overrides the generated goalpoints.
        num_goalpoints: goalpoints of a generated route, 3–8 (None: drawn from the seed
            within the route scale's range).
        route_scale: the route preset, a name in ``scppl.routes.ROUTE_SCALES``:
            ``"blocked"`` (default) the perception benchmark: rock walls on the terrain and
            every leg's straight line blocked, expert paths of 45–55 m over 3–5 goalpoints
            (docs/benchmark.md); ``"study"`` the earlier default, the same scale on the bare
            terrain; ``"long"`` the first generator, 40–70 m straight-line routes over 3–8
            goalpoints (expert paths of about 90 m).
        reach_radius: a goalpoint counts as reached within this distance (m).
        max_steps: episode step limit; None derives it from the route length
            (time at 0.4 m/s plus 30 s, at 10 control steps per second).
        imu_noise: IMU Gaussian noise σ (rad/s and m/s²); 0 turns it off.
        lidar_noise: LiDAR range noise σ in metres; 0 turns it off.
        sensor_seed: seed of the sensor-noise streams.
        camera_size: ``(height, width)`` of the camera image in pixels.
        friction: wheel–ground friction coefficient.
        render_mode: ``None`` or ``"rgb_array"``.
    """

    terrain_seed: int = 0
    difficulty: float = 1.0
    terrain_size: float = 100.0
    heightfield: np.ndarray | None = None
    cell_size: float = 0.25
    route_seed: int = 0
    start_pose: tuple[float, float, float] | None = None
    goalpoints: list[tuple[float, float]] | None = None
    num_goalpoints: int | None = None
    route_scale: str = "blocked"
    reach_radius: float = 1.0
    max_steps: int | None = None
    imu_noise: float = 0.005
    lidar_noise: float = 0.0
    sensor_seed: int = 0
    camera_size: tuple[int, int] = (64, 64)
    friction: float = 0.5
    render_mode: str | None = None
    extra: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_overrides(cls, config: EnvConfig | None, **overrides: Any) -> EnvConfig:
        """A copy of ``config`` (or the defaults) with ``overrides`` applied and validated."""
        base = dataclasses.replace(config) if config is not None else cls()
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        for key, value in overrides.items():
            if key not in names:
                raise ConfigError(
                    f"unknown EnvConfig option {key!r}; known options: {', '.join(sorted(names))}"
                )
            setattr(base, key, value)
        base.validate()
        return base

    def sim_config(
        self,
        *,
        sensor_seed: int,
        reach_radius: float,
        max_steps: int,
        native: ModuleType = _native,
    ) -> _native.SimConfig:
        """The core's config of a simulation of this environment.

        The route decides ``reach_radius`` and ``max_steps``, and ``reset(seed=...)`` the
        ``sensor_seed``, so the caller passes them. ``native`` is the ``scppl._native``
        module, or another build of it (``tools/vec_ab.py`` loads two side by side).
        """
        height, width = self.camera_size
        return native.SimConfig(
            friction=self.friction,
            imu_noise=self.imu_noise,
            lidar_noise=self.lidar_noise,
            sensor_seed=sensor_seed,
            reach_radius=reach_radius,
            max_steps=max_steps,
            camera_height=height,
            camera_width=width,
        )

    def validate(self) -> None:
        """Raises :class:`ConfigError` naming the first field outside its allowed range."""
        _int_range("terrain_seed", self.terrain_seed, 0, 2**63 - 1)
        _int_range("route_seed", self.route_seed, 0, 2**63 - 1)
        _int_range("sensor_seed", self.sensor_seed, 0, 2**63 - 1)
        _float_range("difficulty", self.difficulty, 0.0, 1.0)
        _float_range("terrain_size", self.terrain_size, 5.0, 1000.0)
        _float_range("cell_size", self.cell_size, 0.05, 2.0)
        _float_range("reach_radius", self.reach_radius, 0.1, 10.0)
        _float_range("imu_noise", self.imu_noise, 0.0, 10.0)
        _float_range("lidar_noise", self.lidar_noise, 0.0, 5.0)
        _float_range("friction", self.friction, 0.0, 5.0)
        if self.num_goalpoints is not None:
            _int_range("num_goalpoints", self.num_goalpoints, 3, 8)
        from scppl.routes import ROUTE_SCALES

        if self.route_scale not in ROUTE_SCALES:
            raise ConfigError(
                f"route_scale must be one of {sorted(ROUTE_SCALES)}, got {self.route_scale!r}"
            )
        if self.max_steps is not None:
            _int_range("max_steps", self.max_steps, 1, 10_000_000)
        if (
            not isinstance(self.camera_size, tuple | list)
            or len(self.camera_size) != 2
            or not all(isinstance(v, int) and 8 <= v <= 512 for v in self.camera_size)
        ):
            raise ConfigError(
                "camera_size must be (height, width) with ints in [8, 512], "
                f"got {self.camera_size!r}"
            )
        if self.render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {self.render_mode!r}")
        if self.heightfield is not None:
            self.heightfield = _check_heightfield(self.heightfield)
        if self.start_pose is not None:
            self.start_pose = _finite_tuple("start_pose", self.start_pose, 3)
        if self.goalpoints is not None:
            pts = [_finite_tuple("goalpoints", p, 2) for p in self.goalpoints]
            if not pts:
                raise ConfigError("goalpoints must hold at least one (x, y) point")
            self.goalpoints = pts


def _int_range(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")


def _float_range(name: str, value: Any, lo: float, hi: float) -> None:
    ok = isinstance(value, int | float | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be a finite number in [{lo}, {hi}], got {value!r}")


def _finite_tuple(name: str, value: Any, n: int) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} entries must be {n} numbers, got {value!r}") from exc
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} entries must be {n} finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)


def _check_heightfield(heights: Any) -> np.ndarray:
    arr = np.asarray(heights)
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ConfigError(f"heightfield must be a 2-D array of at least 2x2, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number):
        raise ConfigError(f"heightfield must be numeric, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if not np.all(np.isfinite(arr)):
        raise ConfigError("heightfield must be finite (no NaN or inf)")
    return arr
