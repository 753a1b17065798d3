"""A tiny pure-Python stand-in for ``scppl.TerrainNavEnv`` and ``scppl.expert.Expert``.

Same API as the real pair (docs/architecture.md), so learner tests run in seconds: a unicycle with
first-order velocity lag on an analytic gentle terrain, random camera/LiDAR arrays from a
seeded sensor-noise RNG, ``snapshot``/``restore`` of everything ``step`` changes,
``predict``, and an expert steering at the current goalpoint with a ``path`` polyline.
Entry points for :mod:`scppl.train`: ``fake_env:FakeTerrainNavEnv`` and ``fake_env:FakeExpert``.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scppl.types import ACTION_HIGH, ACTION_LOW, RobotState, Route

DT = 0.1
STUCK_WINDOW = 30
STUCK_DISTANCE = 0.3


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def real_env_available() -> bool:
    """True once the real simulator (``scppl.TerrainNavEnv``) and expert are importable."""
    try:
        import scppl
        import scppl.expert

        return hasattr(scppl, "TerrainNavEnv") and hasattr(scppl.expert, "Expert")
    except ImportError:
        return False


def random_obs(batch: int | None = None, seed: int = 0) -> dict[str, np.ndarray]:
    """A raw observation (or batch of them) with the env's shapes and dtypes."""
    r = np.random.default_rng(seed)
    lead = () if batch is None else (batch,)
    return {
        "camera": r.integers(0, 256, (*lead, 3, 64, 64), dtype=np.uint8),
        "lidar": r.random((*lead, 675), dtype=np.float32),
        "imu": r.standard_normal((*lead, 6)).astype(np.float32),
        "goal": (r.random((*lead, 2)) * [10, 6] - [0, 3]).astype(np.float32),
        "proprio": (r.random((*lead, 4)) * 4 - 2).astype(np.float32),
    }


class FakeTerrainNavEnv(gym.Env):
    """Kinematic unicycle; terminated on success/rollover/stuck, truncated on timeout."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        config: Any = None,
        *,
        terrain_seed: int = 0,
        route_seed: int = 0,
        difficulty: float = 0.5,
        max_steps: int = 200,
    ) -> None:
        self.observation_space = spaces.Dict(
            {
                "camera": spaces.Box(0, 255, (3, 64, 64), np.uint8),
                "lidar": spaces.Box(0.0, 1.0, (675,), np.float32),
                "imu": spaces.Box(-np.inf, np.inf, (6,), np.float32),
                "goal": spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "proprio": spaces.Box(-4.0, 4.0, (4,), np.float32),
            }
        )
        self.action_space = spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self.difficulty, self.max_steps, self.cell_size = difficulty, max_steps, 0.25
        rng = np.random.default_rng([terrain_seed, route_seed])
        yaw0 = float(rng.uniform(-math.pi, math.pi))
        pts, p, heading = [], np.zeros(2), yaw0
        for _ in range(3):
            heading += rng.uniform(-1.0, 1.0)
            p = p + rng.uniform(3.0, 5.0) * np.array([math.cos(heading), math.sin(heading)])
            pts.append(p)
        self.route = Route(start_pose=(0.0, 0.0, yaw0), goalpoints=np.array(pts, np.float64))
        g = (np.arange(128) - 64) * self.cell_size
        self.heightfield = self._height(g[None, :], g[:, None]).astype(np.float32)
        self.step_calls = 0  # counts every step() including look-aheads (not part of state)
        self._s: dict[str, Any] = {}
        self.np_random  # noqa: B018 - materialise the RNG

    def _height(self, x: Any, y: Any) -> Any:
        return 0.5 * self.difficulty * np.sin(0.4 * x) * np.cos(0.3 * y)

    def _rpy(self) -> tuple[float, float, float]:
        s = self._s
        x, y, yaw = s["x"], s["y"], s["yaw"]
        hx = 0.2 * self.difficulty * math.cos(0.4 * x) * math.cos(0.3 * y)
        hy = -0.15 * self.difficulty * math.sin(0.4 * x) * math.sin(0.3 * y)
        fwd = hx * math.cos(yaw) + hy * math.sin(yaw)
        lat = -hx * math.sin(yaw) + hy * math.cos(yaw)
        return math.atan(lat), -math.atan(fwd), yaw

    def _obs(self) -> dict[str, np.ndarray]:
        s, r = self._s, self.np_random
        goal = self.route.goalpoints[min(s["wp"], len(self.route.goalpoints) - 1)]
        dx, dy = goal[0] - s["x"], goal[1] - s["y"]
        angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 675, dtype=np.float32)
        lidar = 0.5 + 0.2 * np.sin(angles + s["yaw"]) + 0.01 * r.standard_normal(675)
        imu = np.array([0.0, 0.0, s["w"], (s["v"] - s["v_prev"]) / DT, s["v"] * s["w"], 9.81])
        return {
            "camera": r.integers(0, 256, (3, 64, 64), dtype=np.uint8),
            "lidar": np.clip(lidar, 0.0, 1.0).astype(np.float32),
            "imu": (imu + 0.005 * r.standard_normal(6)).astype(np.float32),
            "goal": np.array(
                [math.hypot(dx, dy), _wrap(math.atan2(dy, dx) - s["yaw"])], np.float32
            ),
            # odometry: the unicycle's own (v, ω), no slip; then the last clamped action
            "proprio": np.array([s["v"], s["w"], *s["a_prev"]], np.float32),
        }

    def _info(self, event: str) -> dict[str, Any]:
        s = self._s
        pose = np.array([s["x"], s["y"], float(self._height(s["x"], s["y"])), *self._rpy()])
        n = len(self.route.goalpoints)
        return {
            "event": event,
            "pose": pose,
            "waypoint_index": s["wp"],
            "route_completion": s["wp"] / n,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Back to the route's start; ``seed`` seeds the sensor noise."""
        super().reset(seed=seed)
        x, y, yaw = self.route.start_pose
        self._s = {
            "x": x,
            "y": y,
            "yaw": yaw,
            "v": 0.0,
            "w": 0.0,
            "v_prev": 0.0,
            "a_prev": (0.0, 0.0),
            "wp": 0,
            "step": 0,
            "trail": [(x, y)],
        }
        return self._obs(), self._info("running")

    def step(self, action: np.ndarray):
        """One 0.1 s control step holding ``action``."""
        a = np.clip(np.asarray(action, np.float64), ACTION_LOW, ACTION_HIGH)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite with shape (2,), got {action!r}")
        self.step_calls += 1
        s = self._s
        s["v_prev"] = s["v"]
        s["a_prev"] = (float(a[0]), float(a[1]))
        s["v"] += 0.5 * (a[0] - s["v"])
        s["w"] += 0.5 * (a[1] - s["w"])
        s["yaw"] = _wrap(s["yaw"] + s["w"] * DT)
        s["x"] += s["v"] * math.cos(s["yaw"]) * DT
        s["y"] += s["v"] * math.sin(s["yaw"]) * DT
        s["step"] += 1
        s["trail"] = [*s["trail"][-(STUCK_WINDOW - 1) :], (s["x"], s["y"])]
        goals = self.route.goalpoints
        event, terminated = "running", False
        if math.hypot(goals[s["wp"]][0] - s["x"], goals[s["wp"]][1] - s["y"]) < 1.0:
            s["wp"] += 1
            event, terminated = ("success", True) if s["wp"] == len(goals) else ("waypoint", False)
        elif max(abs(t) for t in self._rpy()[:2]) > 1.0:
            event, terminated = "rollover", True
        elif (
            len(s["trail"]) == STUCK_WINDOW
            and math.dist(s["trail"][0], s["trail"][-1]) < STUCK_DISTANCE
        ):
            event, terminated = "stuck", True
        truncated = not terminated and s["step"] >= self.max_steps
        if truncated:
            event = "timeout"
        return self._obs(), 0.0, terminated, truncated, self._info(event)

    def state(self) -> RobotState:
        """Privileged state now."""
        s = self._s
        roll, pitch, yaw = self._rpy()
        cr, sr, cp, sp, cy, sy = (
            math.cos(roll / 2),
            math.sin(roll / 2),
            math.cos(pitch / 2),
            math.sin(pitch / 2),
            math.cos(yaw / 2),
            math.sin(yaw / 2),
        )
        quat = [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
        return RobotState(
            position=np.array([s["x"], s["y"], float(self._height(s["x"], s["y"]))]),
            quaternion=np.array(quat),
            rpy=np.array([roll, pitch, yaw]),
            lin_vel_body=np.array([s["v"], 0.0, 0.0]),
            ang_vel_body=np.array([0.0, 0.0, s["w"]]),
            wheel_speeds=np.full(4, s["v"] / 0.098),
            waypoint_index=s["wp"],
            step=s["step"],
        )

    def snapshot(self) -> dict[str, Any]:
        """Everything step() changes: kinematic state, route progress and sensor RNG."""
        return {
            "s": copy.deepcopy(self._s),
            "rng": copy.deepcopy(self.np_random.bit_generator.state),
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to ``snap`` exactly."""
        self._s = copy.deepcopy(snap["s"])
        self.np_random.bit_generator.state = copy.deepcopy(snap["rng"])

    def predict(self, action: np.ndarray, horizon: int) -> list[tuple[dict, RobotState]]:
        """Hold ``action`` for ``horizon`` steps; world unchanged afterwards."""
        snap, out = self.snapshot(), []
        try:
            for _ in range(horizon):
                obs, _, term, trunc, _ = self.step(action)
                out.append((obs, self.state()))
                if term or trunc:
                    break
        finally:
            self.restore(snap)
        return out


class FakeExpert:
    """Steers at the current goalpoint; a pure function of the state."""

    def __init__(self, env: FakeTerrainNavEnv) -> None:
        self.route = env.route
        pts = np.vstack([np.array(env.route.start_pose[:2])[None], env.route.goalpoints])
        seg = [np.linspace(pts[i], pts[i + 1], 40, endpoint=False) for i in range(len(pts) - 1)]
        xy = np.vstack([*seg, pts[-1:]])
        self.path = np.column_stack([xy, env._height(xy[:, 0], xy[:, 1])])
        self.calls = 0

    def act(self, state: RobotState) -> np.ndarray:
        """(v, ω) towards the current goalpoint."""
        self.calls += 1
        goals = self.route.goalpoints
        gx, gy = goals[min(state.waypoint_index, len(goals) - 1)]
        dx, dy = gx - state.position[0], gy - state.position[1]
        err = _wrap(math.atan2(dy, dx) - state.yaw)
        v = min(1.5, 0.3 + 0.4 * math.hypot(dx, dy)) * max(math.cos(err), 0.0)
        return np.array([v, np.clip(2.0 * err, -2.0, 2.0)], np.float32)

    def cross_track_error(self, xyz: np.ndarray) -> float:
        """3-D distance from ``xyz`` to the nearest path point (m)."""
        return float(np.min(np.linalg.norm(self.path - np.asarray(xyz)[None, :3], axis=1)))


ENV_ENTRY_POINT = "fake_env:FakeTerrainNavEnv"
"""``TrainConfig.env_entry_point`` selecting this stand-in."""
EXPERT_ENTRY_POINT = "fake_env:FakeExpert"
"""``TrainConfig.expert_entry_point`` selecting this stand-in."""
FAST_TRAIN_ARGS: dict[str, Any] = {
    "env_entry_point": ENV_ENTRY_POINT,
    "expert_entry_point": EXPERT_ENTRY_POINT,
    "batch_size": 16,
    "grad_steps": 2,
    "update_every": 25,
    "log_every": 25,
    "checkpoint_every": 100,
    "progress": False,
    "num_threads": 1,
    "train_terrain_seeds": (0, 1),
    "train_route_seeds": (0,),
    "max_episode_steps": 120,
}
"""TrainConfig overrides for second-scale training runs on the fake env."""
