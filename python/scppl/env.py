"""``TerrainNavEnv``: the gymnasium environment over the Rust simulator.

Reward-free (reward is always 0.0): learners are supervised by the expert, and
episodes end on success (every goalpoint reached), rollover, getting stuck or timeout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scppl import _native
from scppl.config import EnvConfig
from scppl.errors import ConfigError
from scppl.routes import ROUTE_SCALES, route_length, sample_route
from scppl.types import ACTION_HIGH, ACTION_LOW, RobotState, Route
from scppl.walls import as_tuples, terrain_walls

CONTROL_DT = 0.1
"""Seconds per control step (10 Hz)."""
LIDAR_RAYS = 675
TERMINAL_EVENTS = frozenset({"success", "rollover", "stuck"})
IMU_RANGE = np.array([34.906586] * 3 + [156.9065] * 3, np.float32)
"""IMU saturation: ±2000 °/s gyro, ±16 g accelerometer (the core clamps to it)."""
MAX_GOAL_DISTANCE = 1500.0
"""Bound of the goal distance (m): the diagonal of the largest allowed map."""
PROPRIO_RANGE = np.concatenate([2.0 * ACTION_HIGH, ACTION_HIGH]).astype(np.float32)
"""Bounds of ``proprio``: the wheel odometry (v, ω) saturates at twice the action bounds,
±(4 m/s, 4 rad/s) (the core clamps to it; the motors track the command, so only wheels
driven past their torque limit read more than ±2); the previous action lies within the
action bounds ±(2, 2)."""


@functools.lru_cache(maxsize=16)
def procedural_terrain(
    seed: int, size: float, cell_size: float, difficulty: float, walls: int = 0
) -> _native.Terrain:
    """The procedural terrain for these parameters (cached: terrains are immutable), with
    ``walls`` rock walls laid over it (:func:`scppl.walls.terrain_walls`)."""
    return _native.Terrain.generate(
        seed,
        size=size,
        cell_size=cell_size,
        difficulty=difficulty,
        walls=as_tuples(terrain_walls(seed, walls, size)) if walls else None,
    )


@functools.lru_cache(maxsize=256)
def _cached_route(
    seed: int,
    size: float,
    cell_size: float,
    difficulty: float,
    route_seed: int,
    n: int | None,
    radius: float,
    scale: str,
) -> Route:
    walls = ROUTE_SCALES[scale].walls
    terrain = procedural_terrain(seed, size, cell_size, difficulty, walls)
    return sample_route(
        terrain.heights,
        cell_size,
        route_seed,
        num_goalpoints=n,
        reach_radius=radius,
        scale=scale,
        walls=terrain_walls(seed, walls, size) if walls else None,
    )


def default_max_steps(route: Route) -> int:
    """Step limit derived from the route: its length at 0.4 m/s plus 30 s, at 10 Hz."""
    return int((route_length(route) / 0.4 + 30.0) / CONTROL_DT)


def state_from_dict(d: dict[str, Any], waypoint_index: int) -> RobotState:
    """Builds a :class:`RobotState` from the core's state dict."""
    return RobotState(
        position=d["position"],
        quaternion=d["quaternion"],
        rpy=d["rpy"],
        lin_vel_body=d["lin_vel_body"],
        ang_vel_body=d["ang_vel_body"],
        wheel_speeds=d["wheel_speeds"],
        waypoint_index=int(waypoint_index),
        step=int(d["step"]),
    )


@dataclass(frozen=True)
class EnvSnapshot:
    """Everything :meth:`TerrainNavEnv.step` changes; :meth:`TerrainNavEnv.restore` takes it."""

    native: _native.SimSnapshot
    episode: int
    last_action: np.ndarray


class TerrainNavEnv(gym.Env):
    """A Jackal driving a route of goalpoints on uneven terrain.

    Observation: ``Dict(camera uint8 (3, H, W), lidar float32 (675,) in [0, 1],
    imu float32 (6,), goal float32 (2,) = (distance m, heading rad), proprio float32 (4,) =
    (wheel-odometry forward speed m/s, wheel-odometry yaw rate rad/s, previous commanded
    v m/s, previous commanded omega rad/s))``; the previous action is the last step's, as
    clamped to the action bounds, zeros after reset (see :data:`PROPRIO_RANGE`).
    Action: ``(v m/s, omega rad/s)`` in ``[-2, 2]²``, any array-like of two floating-point
    numbers (finite values outside are clamped by the core; NaN/inf, another shape or a
    non-floating dtype raise :class:`scppl.ActionError`, and nothing steps).

    ``reset(seed=k)`` reseeds the sensor-noise streams; ``reset(options={"route_seed": k})``
    or ``options={"route": Route(...)}`` switches the route on the same terrain.

    Args:
        config: an :class:`EnvConfig`; ``overrides`` replace its fields by name.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, **overrides: Any) -> None:
        self.config = EnvConfig.from_overrides(config, **overrides)
        self.render_mode = self.config.render_mode
        cfg = self.config
        if cfg.heightfield is not None:
            self.terrain = _native.Terrain.from_array(cfg.heightfield, cfg.cell_size)
        else:
            self.terrain = procedural_terrain(
                cfg.terrain_seed,
                float(cfg.terrain_size),
                float(cfg.cell_size),
                float(cfg.difficulty),
                ROUTE_SCALES[cfg.route_scale].walls,
            )
        self.heightfield: np.ndarray = self.terrain.heights
        self.surface: np.ndarray = self.terrain.surface
        self.cell_size: float = float(self.terrain.cell_size)
        self.route: Route = self._make_route(cfg.route_seed)
        h, w = cfg.camera_size
        self.observation_space = spaces.Dict(
            {
                "camera": spaces.Box(0, 255, (3, h, w), np.uint8),
                "lidar": spaces.Box(0.0, 1.0, (LIDAR_RAYS,), np.float32),
                "imu": spaces.Box(-IMU_RANGE, IMU_RANGE, dtype=np.float32),
                "goal": spaces.Box(
                    np.array([0.0, -np.pi], np.float32),
                    np.array([MAX_GOAL_DISTANCE, np.pi], np.float32),
                ),
                "proprio": spaces.Box(-PROPRIO_RANGE, PROPRIO_RANGE, dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self._sim: _native.Sim | None = None
        self._sensor_seed = cfg.sensor_seed
        self._episode = 0
        self._last_action = np.zeros(2, np.float32)
        self._last_obs: dict[str, np.ndarray] | None = None

    # ----------------------------------------------------------------- routes
    def _make_route(self, route_seed: int) -> Route:
        cfg = self.config
        if cfg.goalpoints is not None and cfg.start_pose is not None:
            return Route(cfg.start_pose, np.asarray(cfg.goalpoints, np.float64), cfg.reach_radius)
        if cfg.heightfield is not None:
            route = sample_route(
                self.heightfield,
                self.cell_size,
                route_seed,
                num_goalpoints=cfg.num_goalpoints,
                reach_radius=cfg.reach_radius,
                scale=cfg.route_scale,
            )
        else:
            route = _cached_route(
                cfg.terrain_seed,
                float(cfg.terrain_size),
                float(cfg.cell_size),
                float(cfg.difficulty),
                route_seed,
                cfg.num_goalpoints,
                float(cfg.reach_radius),
                cfg.route_scale,
            )
        start = cfg.start_pose if cfg.start_pose is not None else route.start_pose
        goals = (
            np.asarray(cfg.goalpoints, np.float64)
            if cfg.goalpoints is not None
            else route.goalpoints
        )
        return Route(start, goals, cfg.reach_radius, dict(route.meta))

    @property
    def max_steps(self) -> int:
        """Step limit of the current route."""
        return self.config.max_steps or default_max_steps(self.route)

    # --------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._sensor_seed = int(seed)
        options = dict(options or {})
        if "route" in options:
            route = options.pop("route")
            if not isinstance(route, Route):
                raise ConfigError(
                    f"options['route'] must be a scppl.Route, got {type(route).__name__}"
                )
            self.route = route
        if "route_seed" in options:
            self.route = self._make_route(int(options.pop("route_seed")))
        if options:
            raise ConfigError(f"unknown reset options {sorted(options)}; known: route, route_seed")
        native_config = self.config.sim_config(
            sensor_seed=self._sensor_seed,
            reach_radius=self.route.reach_radius,
            max_steps=self.max_steps,
        )
        self._sim = _native.Sim(
            self.terrain,
            tuple(float(v) for v in self.route.start_pose),
            [tuple(float(v) for v in g) for g in self.route.goalpoints],
            native_config,
        )
        self._episode += 1
        self._last_action = np.zeros(2, np.float32)
        obs = self._sim.observe()
        self._last_obs = obs
        return obs, self._sim.info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        sim = self._require_sim()
        # The core converts the action and checks its values (ActionError, nothing stepped).
        obs, info = sim.step_observe(action)
        self._last_action = np.array(action, np.float32)
        self._last_obs = obs
        event = info["event"]
        return obs, 0.0, event in TERMINAL_EVENTS, event == "timeout", info

    def render(self) -> np.ndarray | None:
        """The robot's camera as an (H, W, 3) uint8 frame in ``rgb_array`` mode."""
        if self.render_mode != "rgb_array" or self._last_obs is None:
            return None
        return np.ascontiguousarray(self._last_obs["camera"].transpose(1, 2, 0))

    # ------------------------------------------------------ privileged access
    def state(self) -> RobotState:
        """The privileged robot state (pose, velocities, current waypoint)."""
        sim = self._require_sim()
        return state_from_dict(sim.state(), sim.waypoint_index)

    def snapshot(self) -> EnvSnapshot:
        """Captures everything :meth:`step` changes."""
        sim = self._require_sim()
        return EnvSnapshot(sim.snapshot(), self._episode, self._last_action.copy())

    def restore(self, snapshot: EnvSnapshot) -> None:
        """Returns to a snapshot taken in the current episode; stepping then replays exactly."""
        sim = self._require_sim()
        if not isinstance(snapshot, EnvSnapshot) or snapshot.episode != self._episode:
            raise ConfigError("snapshot must come from this environment's current episode")
        sim.restore(snapshot.native)
        self._last_action = snapshot.last_action.copy()
        self._last_obs = None

    def predict(self, action: Any, horizon: int) -> list[tuple[dict[str, np.ndarray], RobotState]]:
        """Predicts ``horizon`` control steps holding ``action`` with the physics engine.

        Returns one ``(obs, state)`` per predicted step (fewer if the episode would end);
        the environment is unchanged afterwards.
        """
        sim = self._require_sim()
        if (
            isinstance(horizon, bool)
            or not isinstance(horizon, int | np.integer)
            or not 1 <= horizon <= 1000
        ):
            raise ConfigError(f"horizon must be an integer in [1, 1000], got {horizon!r}")
        steps = sim.predict(action, int(horizon))
        return [(obs, state_from_dict(st, wp)) for obs, st, _event, wp in steps]

    def _require_sim(self) -> _native.Sim:
        if self._sim is None:
            raise gym.error.ResetNeeded("call reset() before using the environment")
        return self._sim
