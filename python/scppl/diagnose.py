"""Recovery from a learner's failures: can the expert drive on? (``scppl diagnose``).

Interactive learners learn from the expert's action where the learner goes wrong, so those
labels are worth as much as the expert's driving from such states (docs/benchmark.md).

1. The policy drives each route exactly as :func:`scppl.rollout.run_episode` would (env
   from ``backend.make_env``, ``reset(seed=route.route_seed)``, clipped actions, the same
   stop rule), the snapshot and observation before each step kept for the last ``max(k)``.
2. If it ends in one of :data:`FAILURE_EVENTS` at its ``F``-th step, then for every expert
   and ``k`` the state ``k`` steps before the failing step (step counter ``F − k``; ``k = 1``
   is where the failing step started) is restored, or the first state if the episode was
   shorter (``short``), and that expert, built for the env's route, drives on as
   :class:`scppl.rollout.ExpertAgent`.

**Step budgets.** The simulator's step counter is part of a snapshot, and it reports
``timeout`` on a ``running`` step once the counter reaches its ``max_steps`` (a goalpoint
step at the limit is not one; the next step is). Under the normal limit ``B`` a restored
drive would get only ``B − (F − k)`` steps, so the env is built with ``2·B``, which never
fires, and the core's rule is applied here: the policy drives until its counter reaches
``B``; each expert at most ``B`` steps counted from its restore point. ``B`` is
``max_steps``, else the env's own limit (``TerrainNavEnv.max_steps``); nothing else reads
the limit, so the policy's drive is ``run_episode``'s episode.

Route completion counts the goalpoints reached by the end of a drive, the policy's before
the restore point included. The simulator is bit-exact across snapshot/restore, so the same
inputs give the same numbers. The files are :mod:`scppl.diagnose_report`'s.
"""

from __future__ import annotations

import copy
import functools
import time
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from scppl import episode, metrics
from scppl.diagnose_report import DIAGNOSE_JSON, DIAGNOSE_MD, markdown, provenance, write
from scppl.episode import Episode, Observer, Step
from scppl.errors import ConfigError, PlanningError
from scppl.evaluate import evaluate_routes
from scppl.heldout import EvalRoute
from scppl.rollout import Agent, AgentDriver, AgentSpec, Backend, ExpertAgent

FAILURE_EVENTS = ("rollover", "stuck")
"""Final events that count as the policy's failure (a timeout is not diagnosed)."""
EXPERTS = ("path", "field")
"""Expert kinds that can be tested (:class:`scppl.rollout.Backend`'s ``expert``)."""
DEFAULT_KS = (5, 20, 50)
"""Control steps before the failing step that are restored, by default."""

__all__ = [
    "DEFAULT_KS",
    "DIAGNOSE_JSON",
    "DIAGNOSE_MD",
    "EXPERTS",
    "FAILURE_EVENTS",
    "Drive",
    "Recovery",
    "RouteDiagnosis",
    "diagnose",
    "diagnose_route",
    "markdown",
    "parse_experts",
    "parse_ks",
    "write",
]


def _items(value: str | Sequence[Any]) -> list[Any]:
    return [v.strip() for v in value.split(",")] if isinstance(value, str) else list(value)


def parse_ks(value: str | Sequence[int]) -> tuple[int, ...]:
    """``"5,20,50"`` (or a sequence) as sorted distinct positive ints; else ConfigError."""
    items = _items(value)
    ok = [
        (isinstance(i, str) and i.isdigit()) or (isinstance(i, int | np.integer) and i is not True)
        for i in items
    ]
    if not items or not all(ok) or min(int(i) for i in items) < 1:
        raise ConfigError(
            f"--k must be positive integers separated by commas (e.g. 5,20,50), got {value!r}"
        )
    return tuple(sorted({int(i) for i in items}))


def parse_experts(value: str | Sequence[str]) -> tuple[str, ...]:
    """``"path,field"`` (or a sequence) as distinct expert kinds in that order; else
    ConfigError."""
    names = list(dict.fromkeys(_items(value)))
    bad = [n for n in names if n not in EXPERTS]
    if bad or not names:
        raise ConfigError(
            f"--expert must name experts among {', '.join(EXPERTS)} separated by commas, "
            f"got {value!r}"
        )
    return tuple(names)


@dataclass(frozen=True)
class Drive:
    """How one drive ended: steps driven, final event, the route's goalpoints reached."""

    steps: int
    final_event: str
    goalpoints_reached: int
    num_goalpoints: int

    @property
    def success(self) -> bool:
        """All goalpoints reached."""
        return self.final_event == "success"

    @property
    def route_completion(self) -> float:
        """Goalpoints reached / total (:func:`scppl.metrics.route_completion`)."""
        return metrics.route_completion(self.goalpoints_reached, self.num_goalpoints)

    def row(self) -> dict[str, Any]:
        """Plain JSON data."""
        return {**asdict(self), "success": self.success, "route_completion": self.route_completion}


@dataclass(frozen=True, kw_only=True)
class Recovery(Drive):
    """One expert's drive from one restore point before a policy's failure.

    Attributes:
        expert, k: the expert kind and the requested steps before the failing step.
        start_step: the simulator's step counter at the restore point (``F − k``, or 0).
        short: the episode was shorter than ``k`` steps, so its first state was restored.
        start_position, final_position: chassis position (m) at restore and at the end.
        final_event: also ``no-plan`` where the expert could not plan the route.
    """

    expert: str
    k: int
    start_step: int
    short: bool
    start_position: tuple[float, ...]
    final_position: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class RouteDiagnosis(Drive):
    """The policy's episode on one route (``budget``: its step budget ``B``), and the
    experts' recoveries if it failed."""

    route: EvalRoute
    budget: int
    recoveries: tuple[Recovery, ...] = ()

    @property
    def failed(self) -> bool:
        """The policy's episode ended in one of :data:`FAILURE_EVENTS`."""
        return self.final_event in FAILURE_EVENTS

    def row(self) -> dict[str, Any]:
        """Plain JSON data: the route, the policy's outcome and one row per recovery."""
        r = self.route
        own = Drive(self.steps, self.final_event, self.goalpoints_reached, self.num_goalpoints)
        return {
            "route": r.name,
            "terrain_seed": r.terrain_seed,
            "route_seed": r.route_seed,
            "budget": self.budget,
            **own.row(),
            "recoveries": [x.row() for x in self.recoveries],
        }


def _limited(event: str, steps: int, budget: int) -> str:
    """The core's timeout rule with our own counter: a running step at the budget."""
    return "timeout" if event == "running" and steps >= budget else event


class _Drive(Observer):
    """A drive's steps, its event under the budget rule, the highest goalpoint index seen."""

    def __init__(self, budget: int, reached: int) -> None:
        self.budget, self.steps, self.event, self.reached = budget, 0, "running", reached

    def on_step(self, ep: Episode, step: Step) -> None:
        self.steps += 1
        self.event = _limited(str(step.info["event"]), self.steps, self.budget)
        self.reached = max(self.reached, int(step.info.get("waypoint_index", 0)))


class _Keeping:
    """A driver that keeps the ``(snapshot, observation)`` before each of its steps."""

    def __init__(self, inner: AgentDriver, keep: deque) -> None:
        self.inner, self.keep = inner, keep

    def reset(self, ep: Episode) -> None:
        self.inner.reset(ep)

    def act(self, ep: Episode) -> np.ndarray:
        self.keep.append((ep.sim.snapshot(), ep.obs))
        return self.inner.act(ep)


def _drive(
    agent: Agent, env: Any, obs: dict, budget: int, keep: deque | None = None
) -> tuple[int, str, int]:
    """Steps ``agent`` (already reset) from where ``env`` stands until a terminal event or
    ``budget`` steps; ``keep`` gets the ``(snapshot, observation)`` before every step.
    Returns (steps, final event, the highest goalpoint index seen)."""
    drive = _Drive(budget, int(env.unwrapped.state().waypoint_index))
    driver = AgentDriver(agent) if keep is None else _Keeping(AgentDriver(agent), keep)
    ep = Episode(env, None, obs, {})  # under way: reset (or restored) by the caller
    episode.run_episode(ep, driver, [drive], until=lambda: drive.event == "timeout")
    return drive.steps, drive.event, drive.reached


def _position(env: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(env.unwrapped.state().position).reshape(3))


def _recover(
    env: Any, ring: deque, k: int, name: str, backend: Backend, budget: int, num: int
) -> Recovery:
    back = min(k, len(ring))
    snap, obs = ring[-back]
    u = env.unwrapped
    u.restore(snap)
    state, start = u.state(), _position(env)
    expert_backend = copy.copy(backend)
    expert_backend.expert = name
    try:
        expert = expert_backend.make_expert(env)
    except PlanningError:
        steps, event, reached = 0, "no-plan", int(state.waypoint_index)
    else:
        agent = ExpertAgent()
        agent.reset(env, expert)
        steps, event, reached = _drive(agent, env, obs, budget)
        reached = num if event == "success" else reached
    return Recovery(
        steps,
        event,
        reached,
        num,
        expert=name,
        k=k,
        start_step=int(state.step),
        short=back < k,
        start_position=start,
        final_position=_position(env),
    )


def _route_limit(backend: Backend, route: EvalRoute) -> int:
    env = backend.make_env(route)
    try:
        return int(env.unwrapped.max_steps)
    finally:
        env.close()


def diagnose_route(
    agent: Agent,
    route: EvalRoute,
    *,
    backend: Backend | None = None,
    max_steps: int | None = None,
    ks: str | Sequence[int] = DEFAULT_KS,
    experts: str | Sequence[str] = EXPERTS,
) -> RouteDiagnosis:
    """The policy's episode on ``route`` and, if it failed, every expert's recovery from
    ``k`` steps before the failing step, for every ``k`` (see the module notes).

    Args:
        agent: the driver (:class:`scppl.rollout.Agent`); it is reset with the backend's
            expert, as in ``run_episode``.
        backend: builds the env and the experts (default :class:`Backend`); each expert
            is built by a copy of it with ``expert`` set to the expert's kind.
        max_steps: the step budget ``B`` of the policy and of each expert's drive
            (default: the env's own limit for the route).
    """
    ks, experts = parse_ks(ks), parse_experts(experts)
    backend = backend or Backend()
    budget = int(max_steps) if max_steps is not None else _route_limit(backend, route)
    env = backend.make_env(route, 2 * budget)
    try:
        obs, _ = env.reset(seed=route.route_seed)
        num = len(env.unwrapped.route.goalpoints)
        try:
            expert = backend.make_expert(env)
        except PlanningError:  # run_episode drives without one too
            expert = None
        agent.reset(env, expert)
        ring: deque = deque(maxlen=max(ks))
        steps, event, reached = _drive(agent, env, obs, budget, keep=ring)
        reached = num if event == "success" else reached
        recoveries: list[Recovery] = []
        if event in FAILURE_EVENTS:
            for name in experts:
                for k in ks:
                    recoveries.append(_recover(env, ring, k, name, backend, budget, num))
    finally:
        env.close()
    return RouteDiagnosis(
        steps, event, reached, num, route=route, budget=budget, recoveries=tuple(recoveries)
    )


@dataclass(frozen=True)
class _Given:
    """An agent instance in :class:`AgentSpec`'s place (it must pickle for workers > 1)."""

    agent: Any
    kind: str = "agent"

    def build(self) -> Any:
        return self.agent


def _events(rows: Sequence[Any]) -> dict[str, int]:
    return dict(sorted(Counter(r.final_event for r in rows).items()))


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def diagnose(
    agent: Agent | AgentSpec,
    routes: Sequence[EvalRoute],
    *,
    ks: str | Sequence[int] = DEFAULT_KS,
    experts: str | Sequence[str] = EXPERTS,
    backend: Backend | None = None,
    max_steps: int | None = None,
    workers: int = 2,
    progress: bool = True,
    route_set: str = "custom",
    command: str | None = None,
) -> dict[str, Any]:
    """Diagnose ``agent`` on every route; ``workers`` routes at a time in processes
    (:func:`scppl.evaluate.evaluate_routes`'s pool). Returns the result written by
    :func:`write`: the policy's outcome, per expert and ``k`` the number of failures,
    the success fraction and mean route completion of the recoveries, per-route rows,
    and ``provenance`` (the only part that differs between identical runs).

    Args:
        agent: an :class:`AgentSpec` (e.g. a run directory), or an agent (it must pickle
            when ``workers > 1``).
        route_set: a label for the tables (e.g. ``validation``).
        command: the command line, for the provenance.

    Raises:
        ConfigError: bad ``ks`` or ``experts``, or no routes.
        EvaluationError: a route's episode raised in a worker.
    """
    ks, experts = parse_ks(ks), parse_experts(experts)
    routes = list(routes)
    if not routes:
        raise ConfigError("diagnose: no routes to drive")
    spec = agent if isinstance(agent, AgentSpec) else _Given(agent)
    start = time.perf_counter()
    results: list[RouteDiagnosis] = evaluate_routes(
        spec,  # type: ignore[arg-type]  # anything with build()
        routes,
        backend=backend,
        workers=workers,
        max_steps=max_steps,
        progress=progress,
        desc="diagnose",
        episode=functools.partial(diagnose_route, ks=ks, experts=experts),
    )
    failed = [r for r in results if r.failed]
    summary: dict[str, dict[str, Any]] = {}
    for name in experts:
        summary[name] = {}
        for k in ks:
            rec = [x for r in failed for x in r.recoveries if x.expert == name and x.k == k]
            summary[name][str(k)] = {
                "failures": len(rec),
                "success": _mean([float(x.success) for x in rec]),
                "route_completion": _mean([x.route_completion for x in rec]),
                "short": sum(x.short for x in rec),
                "events": _events(rec),
            }
    agent_desc = asdict(spec) if isinstance(spec, AgentSpec) else {"kind": type(agent).__name__}
    return {
        "agent": {k: v for k, v in agent_desc.items() if v is not None},
        "route_set": route_set,
        "route_scale": sorted({r.scale for r in routes}),
        "num_routes": len(routes),
        "ks": list(ks),
        "experts": list(experts),
        "policy": {
            "success": _mean([float(r.success) for r in results]),
            "route_completion": _mean([r.route_completion for r in results]),
            "failures": len(failed),
            "events": _events(results),
        },
        "summary": summary,
        "routes": [r.row() for r in results],
        "provenance": provenance(command, workers, time.perf_counter() - start),
    }
