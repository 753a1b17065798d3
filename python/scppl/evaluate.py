"""Evaluate a policy on held-out routes (docs/architecture.md): per-episode and per-run metrics.

``scppl evaluate --run runs/NAME`` drives the run's policy over the held-out set
(:mod:`scppl.heldout`), one process per core, and writes ``runs/NAME/eval.json``
(per-episode metrics, their mean, and the training summary's data-usage figures),
``runs/NAME/eval_episodes.csv`` and ``runs/NAME/eval_cte.npz`` (per-step
cross-track errors, for the CTE distribution figure).

The agents and the episode loop live in :mod:`scppl.rollout`; this module runs them
over route sets (a process pool, :func:`evaluate_routes`) and writes the results. The
rollout names are re-exported here for existing callers.
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, as_completed, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from scppl import metrics, rollout
from scppl.batched_rollout import DEFAULT_BATCH, batch_actor, run_batched
from scppl.errors import EvaluationError
from scppl.heldout import EvalRoute, heldout_routes
from scppl.machine import machine_info
from scppl.rollout import (
    BLIND_SPEEDS,
    Agent,
    AgentSpec,
    Backend,
    BlindAgent,
    EpisodeTrace,
    ExpertAgent,
    Observer,
    PolicyAgent,
    RandomAgent,
    footprint,
    load_policy,
    run_episode,
    single_threaded_torch,
    surface_height,
)

EVAL_JSON = "eval.json"
EVAL_CSV = "eval_episodes.csv"
EVAL_CTE = "eval_cte.npz"

__all__ = [
    "BLIND_SPEEDS",
    "EVAL_CSV",
    "EVAL_CTE",
    "EVAL_JSON",
    "Agent",
    "AgentSpec",
    "Backend",
    "BlindAgent",
    "EpisodeTrace",
    "EvalRoute",
    "ExpertAgent",
    "Observer",
    "PolicyAgent",
    "RandomAgent",
    "evaluate_routes",
    "evaluate_run",
    "footprint",
    "load_policy",
    "run_episode",
    "single_threaded_torch",
    "surface_height",
    "training_summary",
    "write_results",
]


# ---------------------------------------------------------------- parallel evaluation
_WORKER: dict[str, Any] = {}


def _init_worker(
    spec: AgentSpec,
    backend: Backend,
    max_steps: int | None,
    episode: Callable[..., Any] = run_episode,
) -> None:
    try:
        agent = spec.build()
    except Exception as err:  # kept for the first episode to raise, back in the parent
        _WORKER.update(error=err)  # (an initializer's own exception only breaks the pool)
        return
    _WORKER.update(agent=agent, backend=backend, max_steps=max_steps, episode=episode, pooled=True)
    if "torch" in sys.modules:  # one core per worker: the pool is the parallelism
        sys.modules["torch"].set_num_threads(1)


def _worker_routes(items: list[tuple[int, EvalRoute]], batch: int, done: Any) -> list[Any]:
    """A worker's share of the routes, batched where its agent allows (else one by one);
    ``done`` (a queue) hears whether each route succeeded as it ends, for the parent's bar."""
    if "error" in _WORKER:
        raise _WORKER["error"]
    return _drive(items, batch, lambda i, t: done.put(t.success))


def _drive(
    items: list[tuple[int, EvalRoute]], batch: int, on_episode: Callable[[int, Any], None]
) -> list[tuple[int, Any]]:
    """``(index, trace)`` of each route in ``items``: over the vector sim ``batch`` at a
    time when the worker's agent acts on observations alone and the default episode runs,
    else through :func:`_worker_episode` one by one."""
    batchable = _batchable(_WORKER["backend"], _WORKER["episode"])
    act = batch_actor(_WORKER["agent"]) if batchable else None
    if act is None or batch <= 1:
        out = []
        for index, route in items:
            trace = _worker_episode(route)
            on_episode(index, trace)
            out.append((index, trace))
        return out
    routes = [route for _, route in items]
    # A pool worker is one of several processes on the cores: its batch stays on its
    # own thread. Alone, the batch's simulations step on every core.
    threads = 1 if _WORKER.get("pooled") else 0
    traces = run_batched(
        act,
        routes,
        backend=_WORKER["backend"],
        batch=batch,
        max_steps=_WORKER["max_steps"],
        on_episode=lambda j, t: on_episode(items[j][0], t),
        threads=threads,
    )
    return [(index, trace) for (index, _), trace in zip(items, traces, strict=True)]


def _batchable(backend: Any, episode: Callable[..., Any]) -> bool:
    """Batched only for the default episode on the simulator's own envs (a backend that
    builds its own, for another simulator, runs route by route)."""
    own_envs = getattr(type(backend), "make_env", None) is rollout.Backend.make_env
    return episode is run_episode and own_envs


BATCHED_KINDS = frozenset({"run", "blind"})
"""Agent kinds whose agents act on the observation alone (:func:`batch_actor` batches
them); the others (expert, random) keep the route-by-route pool and its per-route
scheduling."""


def _worker_episode(route: EvalRoute) -> Any:
    if "error" in _WORKER:
        raise _WORKER["error"]
    episode = _WORKER.get("episode", run_episode)
    return episode(
        _WORKER["agent"], route, backend=_WORKER["backend"], max_steps=_WORKER["max_steps"]
    )


def evaluate_routes(
    spec: AgentSpec,
    routes: Sequence[EvalRoute],
    *,
    backend: Backend | None = None,
    workers: int = 2,
    max_steps: int | None = None,
    progress: bool = True,
    desc: str = "evaluate",
    episode: Callable[..., Any] = run_episode,
    batch: int = DEFAULT_BATCH,
) -> list[Any]:
    """Run every route, ``workers`` processes at a time, each ``batch`` routes at once.

    Each worker builds the agent once from ``spec`` (so a checkpoint loads once per
    core) and drives its share of the routes (every ``workers``-th); results come back
    in route order. ``workers=1`` runs in this process. Where the agent acts on the
    observation alone (a learned policy, the blind rule; see
    :func:`scppl.batched_rollout.batch_actor`) and ``episode`` is the default, a worker
    keeps ``batch`` routes in one vector sim with one policy forward a step
    (:func:`scppl.batched_rollout.run_batched`); ``batch=1``, any other agent, another
    ``episode`` or a backend with its own ``make_env`` run :func:`run_episode` route by
    route, exactly as before batching.

    ``episode`` is what runs one route: ``episode(agent, route, backend=…, max_steps=…)``
    (default :func:`run_episode`, one :class:`EpisodeTrace` per route). It must pickle (a
    module-level function or a ``functools.partial`` of one), and what it returns needs a
    ``success`` for the bar, as :mod:`scppl.diagnose`'s results have.

    Raises:
        EvaluationError: a worker's episode (or its agent's build, e.g. a corrupt
            checkpoint) raised, or a worker process died; the message names the route
            and the worker's own error, which is chained as ``__cause__``.
    """
    from tqdm.auto import tqdm

    backend = backend or Backend()
    bar = tqdm(total=len(routes), desc=desc, unit="ep", disable=not progress, leave=False)
    traces: dict[int, Any] = {}
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= 4096:
        raise ValueError(f"batch must be an integer in [1, 4096], got {batch!r}")
    successes: list[bool] = []

    def tick(success: bool) -> None:
        successes.append(bool(success))
        bar.set_postfix(success=f"{sum(successes) / len(successes):.2f}")
        bar.update()

    try:
        if workers <= 1 or len(routes) <= 1:
            _WORKER.update(
                agent=spec.build(), backend=backend, max_steps=max_steps, episode=episode
            )
            with single_threaded_torch():
                items = list(enumerate(routes))
                for i, trace in _drive(items, batch, lambda i, t: tick(t.success)):
                    traces[i] = trace
        elif (
            batch > 1
            and _batchable(backend, episode)
            and getattr(spec, "kind", None) in BATCHED_KINDS
        ):
            traces = _pool_batched(spec, routes, backend, workers, max_steps, episode, batch, tick)
        else:
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(
                min(workers, len(routes)),
                ctx,
                _init_worker,
                (spec, backend, max_steps, episode),
            ) as pool:
                futures = {pool.submit(_worker_episode, r): i for i, r in enumerate(routes)}
                for fut in as_completed(futures):
                    try:
                        traces[futures[fut]] = fut.result()
                    except Exception as err:
                        pool.shutdown(cancel_futures=True)
                        raise _worker_error(routes[futures[fut]], err) from err
                    tick(traces[futures[fut]].success)
    finally:
        bar.close()
        _WORKER.clear()
    return [traces[i] for i in range(len(routes))]


def _pool_batched(
    spec: AgentSpec,
    routes: Sequence[EvalRoute],
    backend: Backend,
    workers: int,
    max_steps: int | None,
    episode: Callable[..., Any],
    batch: int,
    tick: Callable[[bool], None],
) -> dict[int, Any]:
    """Every ``workers``-th route to each of ``workers`` processes, batched there; the bar
    ticks as each route ends (the workers report through a queue)."""
    ctx = mp.get_context("spawn")
    n = min(workers, len(routes))
    shares = [list(enumerate(routes))[w::n] for w in range(n)]
    traces: dict[int, Any] = {}
    with (
        ctx.Manager() as manager,
        ProcessPoolExecutor(n, ctx, _init_worker, (spec, backend, max_steps, episode)) as pool,
    ):
        done = manager.Queue()
        futures = {pool.submit(_worker_routes, share, batch, done): share for share in shares}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            while not done.empty():
                tick(done.get())
            for fut in finished:
                try:
                    traces.update(fut.result())
                except Exception as err:
                    pool.shutdown(cancel_futures=True)
                    raise _worker_error(_first_missing(futures[fut], traces), err) from err
        while not done.empty():
            tick(done.get())
    return traces


def _first_missing(share: list[tuple[int, EvalRoute]], traces: dict[int, Any]) -> EvalRoute:
    """The first route of a failed worker's share without a trace (where it failed, or
    near it: a batch has several routes under way)."""
    return next((route for i, route in share if i not in traces), share[0][1])


def _worker_error(route: EvalRoute, err: Exception) -> EvaluationError:
    """One scppl error for a failed worker episode, naming the route and the cause."""
    if isinstance(err, BrokenProcessPool):
        cause = f"a worker process died ({err})"
    else:
        cause = f"{type(err).__name__}: {err}"
    return EvaluationError(f"evaluating route {route.name} failed in a worker: {cause}")


def training_summary(run_dir: Path) -> dict[str, Any]:
    """The run's ``summary.json`` (empty if the run has none)."""
    path = Path(run_dir) / "summary.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _one_scale(traces: Sequence[EpisodeTrace]) -> str | list[str]:
    """The route scale of an evaluation (a sorted list if its routes mix scales)."""
    scales = sorted({getattr(t.route, "scale", "study") for t in traces})
    return scales[0] if len(scales) == 1 else scales


def write_results(
    out_dir: Path,
    spec: AgentSpec,
    traces: Sequence[EpisodeTrace],
    expert: str = "path",
    extra: dict[str, Any] | None = None,
) -> dict:
    """Write ``eval.json``, ``eval_episodes.csv`` and ``eval_cte.npz`` into ``out_dir``.

    ``expert`` names the backend's expert kind (:class:`Backend`'s ``expert``): the one
    ``spec.kind == "expert"`` drove, and whose path is every episode's CTE reference.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [t.row() for t in traces]
    train = training_summary(out_dir) if spec.kind == "run" else {}
    agent = {k: v for k, v in asdict(spec).items() if k != "speed" or v is not None}
    result = {
        "agent": agent,  # a speed only for the blind agent: other files stay as they were
        "num_episodes": len(rows),
        "routes": [t.route.name for t in traces],
        "route_scale": _one_scale(traces),
        "expert": expert,
        "summary": metrics.mean_over_episodes([t.metrics for t in traces]),
        "failures": metrics.failure_taxonomy(
            [t.final_event for t in traces], [t.actions for t in traces]
        ),
        "training": {
            "method": train.get("method", spec.kind),
            "seed": train.get("seed"),
            "expert_data_percentage": train.get("expert_data_percentage"),
            "total_data_usage": train.get("total_data_usage", train.get("total_steps")),
            "interventions": train.get("interventions"),
            "label_error_by_horizon": train.get("label_error_by_horizon"),
            "wall_time_s": train.get("wall_time_s"),
        },
        "machine": machine_info(),
        **(extra or {}),
        "episodes": rows,
    }
    (out_dir / EVAL_JSON).write_text(json.dumps(_jsonable(result), indent=2))
    with open(out_dir / EVAL_CSV, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["route"])
        writer.writeheader()
        writer.writerows(rows)
    np.savez_compressed(
        out_dir / EVAL_CTE, **{t.route.name: t.cte.astype(np.float32) for t in traces}
    )
    return result


def failure_line(failures: dict[str, dict[str, float]]) -> str:
    """``stuck 12 (0.61 m/s) | rollover 3 (0.80 m/s) | timeout 0``: each failure kind's
    count and its mean commanded speed over the last steps before it."""
    parts = []
    for kind, f in failures.items():
        speed = next((v for k, v in f.items() if k.startswith("mean_speed")), float("nan"))
        parts.append(f"{kind} {f['count']}" + (f" ({speed:.2f} m/s)" if f["count"] else ""))
    return " | ".join(parts)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def evaluate_run(
    run_dir: str | Path,
    *,
    routes: Sequence[EvalRoute] | None = None,
    episodes: int | None = None,
    workers: int = 2,
    batch: int = DEFAULT_BATCH,
    backend: Backend | None = None,
    max_steps: int | None = None,
    progress: bool = True,
    spec: AgentSpec | None = None,
    out_dir: str | Path | None = None,
    log: Callable[[str], None] | None = print,
    diagnostics: bool = False,
) -> dict:
    """Evaluate a trained run (or ``spec``) and write its results into the run directory.

    Args:
        run_dir: ``runs/NAME`` holding the checkpoint and ``summary.json``.
        routes: route set (default: the held-out set of :func:`heldout_routes`).
        episodes: evaluate only the first N routes.
        workers: parallel worker processes.
        batch: routes a worker drives at once (see :func:`evaluate_routes`).
        backend: builds env and expert (default :class:`Backend`: the path expert);
            ``Backend(expert="field")`` evaluates with the field expert.
        spec: evaluate this agent instead of the run's policy (e.g. the expert).
        out_dir: where to write (default ``run_dir``).
        diagnostics: also the run's open-loop fit on expert states and its success on its
            own training routes (:func:`scppl.fit.run_diagnostics`; a trained run only),
            written as ``eval.json``'s ``diagnostics``.
    """
    routes = list(heldout_routes() if routes is None else routes)
    if episodes is not None:
        if not 0 < episodes <= len(routes):
            raise ValueError(f"episodes must be in 1..{len(routes)}, got {episodes}")
        routes = routes[:episodes]
    spec = spec or AgentSpec(kind="run", run_dir=str(run_dir))
    if diagnostics and spec.kind != "run":
        raise ValueError("diagnostics need a trained run (--run), not --policy")
    start = time.perf_counter()
    traces = evaluate_routes(
        spec,
        routes,
        backend=backend,
        workers=workers,
        batch=batch,
        max_steps=max_steps,
        progress=progress,
        desc=f"eval {Path(run_dir).name}",
    )
    expert = getattr(backend, "expert", "path") if backend is not None else "path"
    extra = None
    if diagnostics:
        from scppl.fit import run_diagnostics

        extra = {"diagnostics": run_diagnostics(run_dir, backend=backend, workers=workers)}
    result = write_results(Path(out_dir or run_dir), spec, traces, expert, extra)
    if log is not None:
        s = result["summary"]
        log(
            f"{Path(run_dir).name}: {len(traces)} episodes in {time.perf_counter() - start:.1f}s"
            f" | success {s.get('success', float('nan')):.2f}"
            f" | completion {s.get('route_completion', float('nan')):.2f}"
            f" | CTE {s.get('mean_cte', float('nan')):.3f} m"
        )
        log("failures: " + failure_line(result["failures"]))
        if extra is not None:
            from scppl.fit import diagnostics_line

            log(diagnostics_line(extra["diagnostics"]))
    return result
