"""Type stubs for the compiled core ``scppl._native`` (crates/scppl_py).

Errors raise the classes of :mod:`scppl.errors` (``ConfigError``, ``TerrainError``,
``ActionError``, ``SimulationError``); a Rust panic becomes ``SimulationError``.
One :class:`SimConfig` configures both :class:`Sim` and :class:`VecSim`. An action is
any array-like of two floating-point numbers ``(v, omega)``; another shape or dtype, or
NaN/inf, raises ``ActionError`` and nothing steps (finite values are clamped to ±2).
Frames: world ENU (z up), body x forward / y left / z up; SI units.
"""

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_UNTRAVERSABLE_COST: float
"""Cost per untraversable cell of a cost-to-go field by default (1e3; crates/planning)."""

class Terrain:
    """An immutable heightfield in metres (``heights[row, col]``, row ↔ y, col ↔ x,
    origin at the grid centre) with its surface-class map."""

    @staticmethod
    def generate(
        seed: int,
        *,
        size: float = 100.0,
        cell_size: float = 0.25,
        difficulty: float = 1.0,
        walls: Sequence[tuple[float, float, float, float, float]] | None = None,
    ) -> Terrain:
        """Procedural terrain: ``size`` and ``cell_size`` in metres, ``difficulty`` in [0, 1],
        with rock ``walls`` ``(x0, y0, x1, y1, height)`` in metres laid over it (none: the
        terrain as it was before walls existed)."""
    @staticmethod
    def from_array(heights: npt.NDArray[np.float32], cell_size: float) -> Terrain:
        """Terrain from a float32 (rows, cols) array of heights in metres; cell size in metres."""
    @property
    def heights(self) -> npt.NDArray[np.float32]:
        """Heights (rows, cols) in metres (a copy)."""
    @property
    def surface(self) -> npt.NDArray[np.uint8]:
        """Surface classes (rows, cols): 0 grass, 1 dirt, 2 gravel, 3 rock."""
    @property
    def cell_size(self) -> float:
        """Grid spacing in metres."""
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
    def slope_map(self) -> npt.NDArray[np.float32]:
        """Slope of every sample in radians."""
    def roughness_map(self) -> npt.NDArray[np.float32]:
        """Roughness of every sample in metres."""
    def height_at(self, x: float, y: float) -> float:
        """Bilinear surface height at world (x, y) in metres."""
    def contains(self, x: float, y: float) -> bool:
        """Whether world (x, y) lies on the grid."""

class SimConfig:
    """The settings of a simulation besides its terrain and route, validated once here
    (``ConfigError`` names the first bad field). An argument left out or ``None`` keeps
    the core's default (shown)."""

    def __init__(
        self,
        *,
        friction: float | None = None,
        imu_noise: float | None = None,
        lidar_noise: float | None = None,
        sensor_seed: int | None = None,
        reach_radius: float | None = None,
        max_steps: int | None = None,
        camera_height: int | None = None,
        camera_width: int | None = None,
    ) -> None: ...
    @property
    def friction(self) -> float:
        """Wheel–ground friction coefficient (0.5)."""
    @property
    def imu_noise(self) -> float:
        """IMU noise σ in rad/s and m/s² (0.005)."""
    @property
    def lidar_noise(self) -> float:
        """LiDAR range noise σ in metres (0.0)."""
    @property
    def sensor_seed(self) -> int:
        """Seed of the sensor-noise streams (0)."""
    @property
    def reach_radius(self) -> float:
        """A goalpoint counts as reached within this distance in metres (1.0)."""
    @property
    def max_steps(self) -> int:
        """Step limit of an episode (2000)."""
    @property
    def camera_height(self) -> int:
        """Camera rows (64)."""
    @property
    def camera_width(self) -> int:
        """Camera columns (64)."""

class SimSnapshot:
    """The whole mutable state of a :class:`Sim` (the terrain is shared, not copied)."""

    @property
    def step(self) -> int:
        """Control step at which the snapshot was taken."""

class Sim:
    """One Jackal on one terrain driving a route of goalpoints.

    ``start_pose`` is ``(x, y, yaw)`` in metres/radians; ``goalpoints`` are world ``(x, y)``;
    ``config`` defaults to ``SimConfig()``.
    """

    def __init__(
        self,
        terrain: Terrain,
        start_pose: tuple[float, float, float],
        goalpoints: list[tuple[float, float]],
        config: SimConfig | None = None,
    ) -> None: ...
    def step(self, action: npt.ArrayLike) -> str:
        """One 0.1 s control step holding ``(v, omega)``; returns the event name."""
    def step_observe(self, action: npt.ArrayLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Steps, then observes: ``(obs, info)`` with the dict of :meth:`info`."""
    def info(self) -> dict[str, Any]:
        """The last step's info: event, pose (x, y, z, roll, pitch, yaw), twist (6,),
        waypoint_index, route_completion, step."""
    def observe(self) -> dict[str, np.ndarray]:
        """The observation of the current state: ``camera`` (3, H, W) uint8, ``lidar``
        (rays,), ``imu`` (6,), ``goal`` (2,) and ``proprio`` (4,) float32 = (wheel-odometry
        forward speed m/s, wheel-odometry yaw rate rad/s, previous requested v m/s and omega
        rad/s after clamping to ±2; zeros before the first step)."""
    def state(self) -> dict[str, Any]:
        """The privileged robot state as a dict of numpy arrays."""
    def predict(
        self, action: npt.ArrayLike, horizon: int
    ) -> list[tuple[dict[str, np.ndarray], dict[str, Any], str, int]]:
        """``horizon`` steps ahead holding ``action``: ``(obs, state, event, waypoint_index)``
        per step; the simulation is unchanged afterwards."""
    def snapshot(self) -> SimSnapshot:
        """Captures the whole mutable state."""
    def restore(self, snapshot: SimSnapshot) -> None:
        """Returns to a snapshot of this simulation."""
    @property
    def waypoint_index(self) -> int:
        """Index of the goalpoint being driven to."""
    @property
    def route_completion(self) -> float:
        """Fraction of goalpoints reached."""
    def goal_vector(self) -> tuple[float, float]:
        """(distance m, heading rad in [-pi, pi]) to the current goalpoint."""
    def wheel_poses(self) -> list[list[float]]:
        """World poses of the four wheels as (x, y, z, qx, qy, qz, qw)."""

class VecSim:
    """n simulations stepped together, in parallel across cores, all configured as
    ``config`` (default ``SimConfig()``) but for their sensor seed and step limit."""

    def __init__(
        self, n: int, config: SimConfig | None = None, *, spin_us: int = 200, threads: int = 0
    ) -> None:
        """``n`` in [1, 4096]; ``spin_us`` in [0, 100000]: how long pool workers stay
        awake after a step; ``threads``: at most this many threads step a batch, the
        caller included (0: the caller and every pool worker; 1: the caller alone, for a
        process that shares the cores with others)."""
    @property
    def threads(self) -> int:
        """The thread limit given at construction."""
    def set(
        self,
        i: int,
        terrain: Terrain,
        start_pose: tuple[float, float, float],
        goalpoints: list[tuple[float, float]],
        sensor_seed: int,
        max_steps: int | None = None,
    ) -> None:
        """(Re)builds simulation ``i``; it times out after ``max_steps`` steps (default: the
        config's)."""
    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[
        dict[str, np.ndarray],
        npt.NDArray[np.float32],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, np.ndarray],
    ]:
        """Steps every simulation with ``actions`` (n, 2) (float32 converts fastest); one
        whose episode ended at the last step starts it again instead (its action ignored).
        Returns observations, rewards (all 0), terminated, truncated (bool arrays) and infos
        (as :meth:`infos`, plus ``event``, an object array of event names)."""
    def observe(self) -> dict[str, np.ndarray]:
        """Batched observations without stepping: the keys of :meth:`Sim.observe` with a
        leading batch axis (``proprio`` (n, 4))."""
    def infos(self) -> dict[str, np.ndarray]:
        """Batched info: pose (n, 6), twist (n, 6), waypoint_index (n,), route_completion (n,)."""
    def state(self, i: int) -> dict[str, Any]:
        """State of simulation ``i``."""
    def waypoint_index(self, i: int) -> int:
        """Goalpoints reached by simulation ``i``."""
    def route_completion(self, i: int) -> float:
        """Route completion of simulation ``i``."""
    def snapshot(self, i: int) -> SimSnapshot:
        """Snapshot of simulation ``i``."""
    def pause(self, i: int) -> None:
        """Leaves simulation ``i`` out of :meth:`step` and :meth:`observe` until the next
        :meth:`set` of ``i``: it keeps its state, its action is ignored, its observation
        reads zeros and its event ``"running"``."""
    def is_paused(self, i: int) -> bool:
        """Whether simulation ``i`` is paused."""
    def __len__(self) -> int: ...

def plan_grid_path(
    costs: npt.NDArray[np.float32], start: tuple[int, int], goals: list[tuple[int, int]]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Optimal 8-connected A* over a float32 (rows, cols) cost grid (inf = untraversable)
    from ``start`` through every goal cell in order: ``(cells (N, 2), leg_ends, leg_costs)``."""

def cost_to_go_field(
    costs: npt.NDArray[np.float32],
    goal: tuple[int, int],
    untraversable_cost: float = 1e3,
) -> npt.NDArray[np.float64]:
    """Cost-to-go (cost × cells, 0 at the goal) of every cell of a float32 (rows, cols) cost
    grid to the ``goal`` cell: Dijkstra over A*'s moves, with each untraversable (inf) cell
    costing ``untraversable_cost``, so every value is finite. Every finite cost must be > 0.
    ``PlanningError`` (``goal_index`` 0) for an untraversable goal; ``ConfigError`` for bad
    input."""

def descend_field(
    costs: npt.NDArray[np.float32],
    field: npt.NDArray[np.float64],
    start: tuple[int, int],
    max_steps: int,
    untraversable_cost: float = 1e3,
) -> npt.NDArray[np.int64]:
    """The cells ``(row, col)`` (N, 2) of the descent of ``field`` (made on ``costs`` with
    ``untraversable_cost``) from ``start``, at most ``max_steps`` moves, each to the neighbour
    that starts an optimal path; ends at the goal unless the steps run out."""

class PursuitTrack:
    """A ``scppl.expert.pursuit.Track`` and a ``PursuitConfig`` in Rust (crates/planning,
    ``pursuit.rs``): the same pure pursuit bit for bit, from plain floats. The arrays are
    converted and checked once, here (``ConfigError``: inconsistent lengths, a leg index
    outside the vertices, a non-finite value, ``s`` decreasing, ``seg_len2 <= 0``, or a bad
    config)."""

    def __init__(
        self,
        xy: npt.NDArray[np.float64],
        s: npt.NDArray[np.float64],
        kappa: npt.NDArray[np.float64],
        slope: npt.NDArray[np.float64],
        crest: npt.NDArray[np.float64],
        leg_starts: npt.NDArray[np.int64],
        leg_ends: npt.NDArray[np.int64],
        seg: npt.NDArray[np.float64],
        seg_len2: npt.NDArray[np.float64],
        config: Any,
        action_low: tuple[float, float],
        action_high: tuple[float, float],
    ) -> None: ...
    @property
    def n_legs(self) -> int:
        """Number of legs."""
    def project(self, leg: int, x: float, y: float) -> tuple[float, float]:
        """``(s, distance)`` of the nearest point to ``(x, y)`` on leg ``leg`` (``project``);
        ``ConfigError`` for a leg outside the track."""
    def point_at(self, s: float) -> tuple[float, float]:
        """``(x, y)`` at arc length ``s`` (``np.interp`` of the vertices)."""
    def aim(
        self, leg: int, s_p: float, x: float, y: float, yaw: float, v_meas: float
    ) -> tuple[float, float, float]:
        """``(alpha, dx, dy)``: heading error (rad) from ``yaw`` at ``(x, y)`` to the lookahead
        point of leg ``leg`` for arc length ``s_p`` and speed ``v_meas``, and the world offset
        to it; ``ConfigError`` for a leg outside the track."""
    def act(
        self,
        x: float,
        y: float,
        yaw: float,
        roll: float,
        pitch: float,
        v_meas: float,
        w_meas: float,
        leg: int,
        s_p: float | None = None,
    ) -> tuple[float, float]:
        """``(v, omega)`` of ``pursuit_action`` on leg ``leg`` in float64 (``(0, 0)`` outside the
        legs); ``s_p``, if given, is the robot's ``project`` onto that leg."""
    def limit(self, v: float, w: float, v_meas: float, w_meas: float) -> tuple[float, float]:
        """``(v, omega)`` of ``_limit``: rate limits around the measured velocities, then the
        yaw-rate and action bounds."""
    def __len__(self) -> int: ...
