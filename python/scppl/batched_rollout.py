"""Many routes at once: evaluation over the vector sim, one batched policy forward a step.

:func:`run_batched` keeps ``batch`` routes in the slots of one ``VecSim``. Every control
step it makes one forward of the policy over all ``batch`` rows of observations and steps
the simulations still driving in one native call; a route that ends frees its slot for
the next, and a slot with no route left is paused. Each route gives the same
:class:`~scppl.rollout.EpisodeTrace` as :func:`~scppl.rollout.run_episode` would (same
reset seed, step limit, expert reference and metrics).

What changes is the float arithmetic of the policy: the batched convolutions and matrix
products accumulate in another order than at batch 1, so an action can differ from the
sequential one in its last bits (about 2e-7; ``tests/test_batched_eval.py`` bounds it),
and the episode may then take another course: these rough-terrain episodes are chaotic
enough that a last-bit change of one action often changes where the robot ends up. The
simulation itself is bit for bit the single env's.

Every forward has the same shape, ``batch`` rows, however many slots are still driving
(the rows of free slots are ignored), and a row's output depends on that row alone
(checked in the tests), so a route's episode depends on the route, the policy and
``batch`` only: not on which routes share its batch, their order, or the worker count.

Only agents that act on the observation alone can share a forward:
:func:`batch_actor` says which (a learned policy without per-episode state, the blind
rule). Privileged agents (the expert) and observers stay on the sequential loop.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from scppl import _native
from scppl.heldout import EvalRoute
from scppl.rollout import BlindAgent, EpisodeTrace, PolicyAgent, TraceRecorder
from scppl.types import ACTION_HIGH, ACTION_LOW
from scppl.vector import route_args

DEFAULT_BATCH = 16
"""Routes a worker drives at once (``scppl evaluate --batch``)."""

BatchActor = Callable[[dict[str, np.ndarray]], np.ndarray]
"""Batched observations (leading axis n) → actions (n, 2), float32."""


def batch_actor(agent: Any) -> BatchActor | None:
    """A batched ``act`` for ``agent``, or ``None`` if it needs the sequential loop.

    A :class:`~scppl.rollout.PolicyAgent` whose policy has no ``reset`` (no per-episode
    state) acts through one batched forward; a :class:`~scppl.rollout.BlindAgent` row by
    row (it is a pure function of ``obs["goal"]``). Anything else may read the true state
    of its own env, which lives in the vector sim here, so it is not batched.
    """
    if isinstance(agent, PolicyAgent) and not hasattr(agent.policy, "reset"):
        policy = agent.policy
        return lambda obs: np.asarray(policy.act(obs), dtype=np.float32).reshape(-1, 2)
    if type(agent) is BlindAgent:
        return lambda obs: np.stack(
            [agent.act({"goal": g}) for g in np.asarray(obs["goal"])]
        ).astype(np.float32)
    return None


@dataclass
class _Slot:
    """One route being driven in slot ``i`` of the vector sim."""

    index: int
    route: EvalRoute
    env: Any
    record: TraceRecorder
    start: float


def run_batched(
    act: BatchActor,
    routes: Sequence[EvalRoute],
    *,
    backend: Any,
    batch: int = DEFAULT_BATCH,
    max_steps: int | None = None,
    on_episode: Callable[[int, EpisodeTrace], None] | None = None,
    threads: int | None = None,
) -> list[EpisodeTrace]:
    """Drive every route, ``batch`` at a time, and return their traces in route order.

    Args:
        act: batched observations → actions (:func:`batch_actor`).
        routes: the routes, started in this order as slots free up.
        backend: builds each route's env and expert (:class:`~scppl.rollout.Backend`).
        batch: slots of the vector sim, in [1, 4096]; more than the routes are not used.
        max_steps: episode limit override (default: each env's own timeout).
        on_episode: called ``(route index, trace)`` as each route ends (progress bars).
        threads: at most this many threads step the simulations, this one included: 1
            where several evaluating processes share the cores, 0 for every core
            (default: 1 if this process may run on one core only, else 0).
    """
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= 4096:
        raise ValueError(f"batch must be an integer in [1, 4096], got {batch!r}")
    if not routes:
        return []
    pending: Iterator[tuple[int, EvalRoute]] = iter(enumerate(routes))
    n = min(batch, len(routes))
    slots: list[_Slot | None] = [None] * n
    traces: dict[int, EpisodeTrace] = {}
    vec, obs, config = None, None, None
    for i in range(n):
        slot, first = _open(next(pending), backend, max_steps)
        if vec is None:
            config = _sim_config(slot.env)
            if threads is None:
                threads = 1 if len(os.sched_getaffinity(0)) == 1 else 0
            vec = _native.VecSim(n, config, spin_us=0, threads=threads)
            # `batch` rows whatever the number of routes: every forward has the one shape
            obs = {k: np.repeat(v[None], batch, axis=0) for k, v in first.items()}
        _place(vec, i, slot, first, obs, config)
        slots[i] = slot
    assert vec is not None and obs is not None
    while any(s is not None for s in slots):
        live = [i for i, s in enumerate(slots) if s is not None]
        actions = np.zeros((n, 2), np.float32)
        chosen = act(obs)[live]  # rows of free slots hold their last route's: ignored
        actions[live] = np.clip(chosen, ACTION_LOW, ACTION_HIGH).astype(np.float32)
        step_obs, _, terminated, truncated, infos = vec.step(actions)
        for k in obs:
            obs[k][live] = step_obs[k][live]
        for i in live:
            slot = slots[i]
            assert slot is not None
            info = {k: infos[k][i] for k in ("pose", "event", "waypoint_index")}
            slot.record.record(info, actions[i].copy())
            if terminated[i] or truncated[i]:
                trace = _finish(slot)
                traces[slot.index] = trace
                if on_episode is not None:
                    on_episode(slot.index, trace)
                nxt = next(pending, None)
                slots[i] = None
                if nxt is None:
                    vec.pause(i)  # no route left for this slot: stop stepping it
                else:
                    slot, first = _open(nxt, backend, max_steps)
                    _place(vec, i, slot, first, obs, config)
                    slots[i] = slot
    return [traces[i] for i in range(len(routes))]


def _sim_config(env: Any) -> Any:
    """The vector sim's shared config: the first route's env's (seed and limit per slot)."""
    u = env.unwrapped
    return u.config.sim_config(
        sensor_seed=0, reach_radius=u.route.reach_radius, max_steps=u.max_steps
    )


SHARED_SIM_SETTINGS = (
    "friction",
    "imu_noise",
    "lidar_noise",
    "reach_radius",
    "camera_height",
    "camera_width",
)
"""What every simulation of one ``VecSim`` shares (the seed and step limit are per slot)."""


def _same_sim(a: Any, b: Any) -> bool:
    return all(getattr(a, k) == getattr(b, k) for k in SHARED_SIM_SETTINGS)


def _open(item: tuple[int, EvalRoute], backend: Any, max_steps: int | None) -> Any:
    """Build a route's env and expert reference exactly as ``run_episode`` does."""
    index, route = item
    start = time.perf_counter()
    env = backend.make_env(route, max_steps)
    first, _ = env.reset(seed=route.route_seed)
    record = TraceRecorder(route, backend)
    record.make_expert(env)  # its path is the cross-track reference
    return _Slot(index, route, env, record, start), first


def _place(
    vec: Any, i: int, slot: _Slot, first: dict[str, np.ndarray], obs: dict, config: Any
) -> None:
    """Start ``slot`` in simulation ``i`` of ``vec`` (its first observation into ``obs``)."""
    u = slot.env.unwrapped
    if not _same_sim(_sim_config(slot.env), config):
        raise ValueError(
            f"route {slot.route.name}: its simulation settings differ from the batch's "
            "first route (evaluate such routes in separate batches)"
        )
    vec.set(i, u.terrain, *route_args(u.route), int(slot.route.route_seed), u.max_steps)
    for k, v in first.items():
        obs[k][i] = v


def _finish(slot: _Slot) -> EpisodeTrace:
    """The trace of a finished slot, as ``run_episode`` builds it."""
    trace = slot.record.trace(slot.env)
    slot.env.close()
    trace.wall_time_s = time.perf_counter() - slot.start
    return trace


__all__ = ["DEFAULT_BATCH", "BatchActor", "batch_actor", "run_batched"]
