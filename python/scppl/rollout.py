"""Agents and episodes: what drives the robot, and one episode of it, recorded.

The layer between the environment (:mod:`scppl.env`, the expert) and what consumes
episodes — :mod:`scppl.evaluate` (metrics over route sets, worker pools, result files)
and :mod:`scppl.viz` (rerun recordings) — so that neither of those imports the other:

* agents: the :class:`Agent` protocol and :class:`PolicyAgent` (a trained policy),
  :class:`ExpertAgent` (the privileged expert), :class:`BlindAgent` (go-to-goal with no
  perception, the floor a policy with eyes must beat) and :class:`RandomAgent`;
  :class:`AgentSpec`, a picklable recipe that rebuilds one in a worker process, and
  :func:`load_policy`;
* :class:`Backend`, which builds the environment and the expert for a route;
* :func:`run_episode`, one evaluation episode until success, failure or timeout: the
  agent drives (:class:`AgentDriver`) through :func:`scppl.episode.run_episode`,
  :class:`TraceRecorder` and any further :class:`~scppl.episode.Observer` s watch, and it
  returns an :class:`EpisodeTrace` (poses, actions, events, per-step cross-track error
  and the per-episode metrics of :mod:`scppl.metrics`);
* :func:`footprint` (with :func:`~scppl.planning.planner.surface_height`, re-exported):
  the robot dropped onto the terrain surface, which is what the cross-track error
  compares with the expert's path;
* :func:`single_threaded_torch`, for batch-1 inference.

The reference path for the cross-track error is the expert's planned path
(``expert.path``, a polyline on the terrain surface); the robot is compared through
its footprint on that surface, ``(x, y, h(x, y))``, so driving exactly on the path
scores 0 whatever the chassis height.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from scppl import blocking, episode, metrics
from scppl.episode import Driver, Episode, Observer, Step
from scppl.errors import ConfigError
from scppl.expert.expert import DEFAULT_EXPERT, EXPERT_KINDS
from scppl.heldout import EvalRoute
from scppl.planning.planner import surface_height
from scppl.types import ACTION_HIGH, ACTION_LOW

__all__ = [
    "BLIND_DEFAULT_SPEED",
    "BLIND_SPEEDS",
    "Agent",
    "AgentDriver",
    "AgentSpec",
    "Backend",
    "BlindAgent",
    "EpisodeTrace",
    "ExpertAgent",
    "Observer",
    "PolicyAgent",
    "RandomAgent",
    "TraceRecorder",
    "footprint",
    "load_policy",
    "run_episode",
    "single_threaded_torch",
    "check_blind_speed",
    "surface_height",
]

BLIND_SPEEDS = blocking.BLIND_SPEEDS
"""The blind agent's candidate speeds (m/s); a study picks one on the validation routes
(the same speeds a ``blocked`` route's legs are checked at)."""
BLIND_DEFAULT_SPEED = 1.0
""":class:`BlindAgent`'s speed when none is given (m/s)."""


class Agent(Protocol):
    """What the evaluation loop drives: reset once per episode, then act per step."""

    def reset(self, env: Any, expert: Any) -> None:
        """Start an episode on ``env`` (the expert is given for privileged agents)."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Action ``(v, ω)`` for one observation."""


class PolicyAgent:
    """A learned policy (anything with ``act(obs) -> action``), e.g. ``load_policy(run)``."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def reset(self, env: Any, expert: Any) -> None:
        """Stateless policies need no reset; call the policy's own if it has one."""
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The policy's action."""
        return np.asarray(self.policy.act(obs), dtype=np.float32).reshape(2)


class ExpertAgent:
    """The privileged expert: acts on the true state of the environment."""

    def reset(self, env: Any, expert: Any) -> None:
        """Bind to the episode's env and expert."""
        self.env, self.expert = env.unwrapped, expert

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``expert.act(env.state())``."""
        return np.asarray(self.expert.act(self.env.state()), dtype=np.float32).reshape(2)


class RandomAgent:
    """Uniform random actions in the action box, reseeded every episode (reproducible)."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, env: Any, expert: Any) -> None:
        """Restart the action sequence, so results do not depend on episode order."""
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """A uniform sample of ``[-2, 2]²``."""
        return self.rng.uniform(ACTION_LOW, ACTION_HIGH).astype(np.float32)


class BlindAgent:
    """Go-to-goal with no perception: it reads only ``obs["goal"]`` (distance m, heading rad).

    ``ω = clip(2 · heading, −2, 2)``; ``v = speed``, or 0.2 m/s while ``|heading| > 70°``
    (turn nearly in place towards a goal behind). Camera, LiDAR and IMU are ignored, so a
    route it completes needs no eyes: the floor of a benchmark that should need them.

    Raises:
        ConfigError: ``speed`` is not finite or outside ``(0, 2.0]`` m/s.
    """

    TURN_GAIN = blocking.BLIND_GAIN
    """rad/s of ω per rad of heading error."""
    SLOW_SPEED = blocking.BLIND_SLOW_SPEED
    """Forward speed (m/s) while the goal lies more than :attr:`SLOW_HEADING` off the nose."""
    SLOW_HEADING = float(np.deg2rad(blocking.BLIND_TURN_DEG))
    """Heading error (rad) beyond which the agent slows to :attr:`SLOW_SPEED`."""

    def __init__(self, speed: float = BLIND_DEFAULT_SPEED) -> None:
        self.speed = check_blind_speed(speed)

    def reset(self, env: Any, expert: Any) -> None:
        """Stateless: nothing to reset."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(v, ω)`` from the goal's heading alone."""
        heading = float(np.asarray(obs["goal"], dtype=np.float64).reshape(-1)[1])
        return np.array(blocking.blind_action(heading, self.speed), dtype=np.float32)


def check_blind_speed(speed: Any, name: str = "speed") -> float:
    """``speed`` as a float if it is finite and in ``(0, ACTION_HIGH[0]]``, else ConfigError."""
    high = float(ACTION_HIGH[0])
    try:
        value = float(speed)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and 0.0 < value <= high):
        raise ConfigError(f"{name} must be finite and in (0, {high}] m/s, got {speed!r}")
    return value


@dataclass(frozen=True)
class AgentSpec:
    """A picklable recipe for an agent, rebuilt inside each worker process.

    Attributes:
        kind: ``"run"`` (a trained run directory), ``"expert"``, ``"random"`` or ``"blind"``.
        run_dir: the run directory for ``kind="run"``.
        seed: RNG seed for ``kind="random"``.
        speed: :class:`BlindAgent`'s speed for ``kind="blind"`` (default 1.0 m/s); ``None``
            for every other kind.

    Raises:
        ConfigError: a blind speed out of range, or a speed given to another kind.
    """

    kind: str
    run_dir: str | None = None
    seed: int = 0
    speed: float | None = None

    def __post_init__(self) -> None:
        if self.kind == "blind":
            speed = BLIND_DEFAULT_SPEED if self.speed is None else self.speed
            object.__setattr__(self, "speed", check_blind_speed(speed))
        elif self.speed is not None:
            raise ConfigError(f"speed is for the blind agent only, not kind {self.kind!r}")

    @classmethod
    def parse(cls, text: str) -> AgentSpec:
        """``"expert"``, ``"random"``, ``"blind"`` or a run directory."""
        if text in ("expert", "random", "blind"):
            return cls(kind=text)
        return cls(kind="run", run_dir=str(text))

    def build(self) -> Agent:
        """Instantiate the agent (loads the checkpoint for a run)."""
        if self.kind == "expert":
            return ExpertAgent()
        if self.kind == "random":
            return RandomAgent(self.seed)
        if self.kind == "blind":
            return BlindAgent(BLIND_DEFAULT_SPEED if self.speed is None else self.speed)
        if self.kind == "run" and self.run_dir:
            return PolicyAgent(load_policy(self.run_dir))
        raise ValueError(f"unknown agent kind {self.kind!r}")


def load_policy(run_dir: str | Path) -> Any:
    """``scppl.load_policy`` (or ``scppl.checkpoint.load_policy``) on a run directory."""
    import scppl

    fn = getattr(scppl, "load_policy", None)
    if fn is None:
        from scppl.checkpoint import load_policy as fn
    return fn(str(run_dir))


class Backend:
    """Builds the environment and the expert for a route (the real simulator by default).

    ``Backend()`` builds the default expert, the cost-to-go field expert;
    ``Backend(expert="path")`` the path expert (see :class:`~scppl.expert.ExpertConfig`'s
    ``kind``), with which the committed studies were made.
    Subclass it (at module level, so it pickles) to evaluate on another simulator.
    """

    def __init__(self, expert: str = DEFAULT_EXPERT) -> None:
        if expert not in EXPERT_KINDS:
            raise ValueError(f"unknown expert kind {expert!r}: expected one of {EXPERT_KINDS}")
        self.expert = expert

    def make_env(self, route: EvalRoute, max_steps: int | None = None) -> Any:
        """``scppl.TerrainNavEnv(terrain_seed=…, route_seed=…, route_scale=…)``."""
        import scppl

        overrides: dict[str, Any] = {"terrain_seed": route.terrain_seed}
        overrides["route_seed"] = route.route_seed
        overrides["route_scale"] = route.scale
        if max_steps is not None:
            overrides["max_steps"] = int(max_steps)
        return scppl.TerrainNavEnv(**overrides)

    def make_expert(self, env: Any) -> Any:
        """The field expert on ``env.unwrapped`` (``scppl.Expert``, the path expert, for
        ``expert="path"``) with its plan computed."""
        if getattr(self, "expert", DEFAULT_EXPERT) == "field":
            from scppl.expert import FieldExpert as cls
        else:
            import scppl

            cls = getattr(scppl, "Expert", None)
            if cls is None:
                from scppl.expert import Expert as cls
        expert = cls(env.unwrapped)
        if hasattr(expert, "plan"):
            expert.plan()
        return expert


def footprint(env: Any, positions: np.ndarray) -> np.ndarray:
    """The robot's positions dropped onto the terrain surface: ``(x, y, h(x, y))``."""
    u = env.unwrapped
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 3).copy()
    if len(pts):
        pts[:, 2] = surface_height(u.heightfield, float(u.cell_size), pts[:, :2])
    return pts


@dataclass
class EpisodeTrace:
    """Everything recorded over one episode (T control steps).

    Attributes:
        route: the evaluated route.
        positions, rpy: shape (T, 3), pose after each step (m, rad).
        actions: shape (T, 2), the commanded, bound-clipped ``(v, ω)``.
        events: ``info["event"]`` after each step.
        cte: shape (T,), per-step cross-track error (m); NaN without an expert path.
        goalpoints_reached, num_goalpoints, success: route progress at the end.
        metrics: the per-episode metrics of :data:`scppl.metrics.EPISODE_METRICS`.
    """

    route: EvalRoute
    positions: np.ndarray
    rpy: np.ndarray
    actions: np.ndarray
    events: list[str]
    cte: np.ndarray
    goalpoints_reached: int
    num_goalpoints: int
    success: bool
    wall_time_s: float
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def final_event(self) -> str:
        """The event that ended the episode."""
        return self.events[-1] if self.events else "running"

    def row(self) -> dict[str, Any]:
        """One flat CSV/JSON row: route, outcome and every metric."""
        return {
            "route": self.route.name,
            "terrain_seed": self.route.terrain_seed,
            "route_seed": self.route.route_seed,
            "steps": len(self.actions),
            "final_event": self.final_event,
            "goalpoints_reached": self.goalpoints_reached,
            "num_goalpoints": self.num_goalpoints,
            "wall_time_s": round(self.wall_time_s, 3),
            **self.metrics,
        }


class AgentDriver:
    """An :class:`Agent` as the episode's driver: its action, clipped into the action box."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent

    def reset(self, ep: Episode) -> None:
        """``agent.reset(env, expert)``."""
        self.agent.reset(ep.env, ep.expert)

    def act(self, ep: Episode) -> np.ndarray:
        """``clip(agent.act(obs))``, float32."""
        return np.clip(self.agent.act(ep.obs), ACTION_LOW, ACTION_HIGH).astype(np.float32)


class TraceRecorder(Observer):
    """Builds the episode's expert (its path is the cross-track reference) and records the
    pose, action and event of every step; :meth:`trace` turns them into an
    :class:`EpisodeTrace`."""

    def __init__(self, route: EvalRoute, backend: Backend) -> None:
        self.route, self.backend = route, backend
        self.path: np.ndarray | None = None
        self.positions: list[np.ndarray] = []
        self.rpy: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.events: list[str] = []
        self.reached = 0

    def make_expert(self, env: Any) -> Any:
        """The backend's expert, or ``None`` (with a warning) where it cannot plan."""
        try:
            expert = self.backend.make_expert(env)
            self.path = np.asarray(expert.path, dtype=np.float64).reshape(-1, 3)
        except (ImportError, ValueError, RuntimeError) as err:  # no plan: no CTE reference
            print(f"warning: no expert path for {self.route.name}: {err}", file=sys.stderr)
            expert, self.path = None, None
        return expert

    def on_step(self, ep: Episode, step: Step) -> None:
        """Keep the pose, the action, the event and the goalpoints reached."""
        self.record(step.info, step.action)

    def record(self, info: dict[str, Any], action: np.ndarray) -> None:
        """One step's pose, action, event and goalpoints reached (``info`` as ``env.step``
        gives it; the batched loop passes each slot's share of the vector sim's)."""
        pose = np.asarray(info["pose"], dtype=np.float64)
        self.positions.append(pose[:3])
        self.rpy.append(pose[3:6])
        self.actions.append(action)
        self.events.append(str(info["event"]))
        self.reached = max(self.reached, int(info.get("waypoint_index", 0)))

    def trace(self, env: Any) -> EpisodeTrace:
        """The recorded episode with its cross-track error and metrics."""
        num_goals = len(env.unwrapped.route.goalpoints)
        events, path = self.events, self.path
        success = events[-1] == "success" if events else False
        reached = num_goals if success else self.reached
        pos = np.asarray(self.positions).reshape(-1, 3)
        ground = footprint(env, pos)
        cte = (
            metrics.point_to_polyline_distance(ground, path)
            if path is not None and len(pos)
            else np.full(len(pos), np.nan)
        )
        trace = EpisodeTrace(
            route=self.route,
            positions=pos,
            rpy=np.asarray(self.rpy).reshape(-1, 3),
            actions=np.asarray(self.actions, dtype=np.float32).reshape(-1, 2),
            events=events,
            cte=cte,
            goalpoints_reached=reached,
            num_goalpoints=num_goals,
            success=success,
            wall_time_s=0.0,
        )
        trace.metrics = metrics.episode_metrics(
            positions=trace.positions,
            rpy=trace.rpy,
            actions=trace.actions,
            path=path if path is not None else pos[:1],
            cte_positions=ground,
            goalpoints_reached=reached,
            num_goalpoints=num_goals,
            success=success,
        )
        if path is None:
            trace.metrics["mean_cte"] = float("nan")
        return trace


def run_episode(
    agent: Agent,
    route: EvalRoute,
    *,
    backend: Backend | None = None,
    max_steps: int | None = None,
    observers: Sequence[Observer] = (),
    driver: Driver | None = None,
) -> EpisodeTrace:
    """Drive ``agent`` over one route until success, failure or timeout
    (:func:`scppl.episode.run_episode`, reset with ``route.route_seed``).

    Args:
        agent: the driver (see :class:`Agent`).
        route: which terrain and route.
        backend: builds env and expert (default :class:`Backend`, the simulator).
        max_steps: episode limit override (default: the env's own timeout).
        observers: :class:`scppl.episode.Observer` s that see the episode after the
            trace's own recorder (recordings, monitors).
        driver: drives in ``agent``'s place (default ``AgentDriver(agent)``), e.g. one
            that wraps it and hands a failing action over to the expert.
    """
    backend = backend or Backend()
    start = time.perf_counter()
    env = backend.make_env(route, max_steps)
    try:
        record = TraceRecorder(route, backend)
        driver = driver or AgentDriver(agent)
        everyone = [record, *observers]
        ep = episode.start_episode(env, route.route_seed, record.make_expert, driver, everyone)
        episode.run_episode(ep, driver, everyone)
        trace = record.trace(env)
    finally:
        env.close()
    trace.wall_time_s = time.perf_counter() - start
    return trace


@contextmanager
def single_threaded_torch() -> Iterator[None]:
    """Batch-1 inference on one torch thread (restored afterwards).

    A small policy runs ~10× faster on one thread than on two contended ones, and
    the evaluation's parallelism is across episodes anyway.
    """
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    if torch is not None:
        torch.set_num_threads(1)
    try:
        yield
    finally:
        if torch is not None and before is not None:
            torch.set_num_threads(before)
