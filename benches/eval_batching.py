"""Batched evaluation against today's (issue #31, item 1): speed, and what batching changes.

``--speed`` times, in one run on this machine, on the same routes and policy:

- ``loop``: the one-process loop (``load_policy``, one env per route, ``policy.act`` each
  step: ``run_episode`` route by route), one torch thread;
- ``batch B, 1 core``: :func:`scppl.batched_rollout.run_batched` in one process pinned to
  one core (``os.sched_setaffinity``), for each ``--batches`` B;
- ``evaluate (W workers, batch 1)``: ``evaluate_routes`` as before batching;
- ``evaluate (defaults)``: ``evaluate_routes`` at its defaults (2 workers, batch 16).

Episodes differ between the two loops (the batched forward rounds differently), so the
figure is episodes/s *and* control steps/s; the steps/s ratio is the fair one.

``--paired RUN ...`` evaluates each run on the validation routes twice, ``--batch 1`` and
batched, and prints success and route completion with the paired bootstrap interval of
batched − sequential over routes (the runs as seeds): no change beyond noise is an
interval that holds 0. Never the held-out routes.

Usage::

    python benches/eval_batching.py --speed --routes 32
    python benches/eval_batching.py --paired results/full/runs/bc-s0-98320e22a8 ...
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np


def _routes(n: int, scale: str, split: str) -> list[Any]:
    from scppl.heldout import heldout_routes, validation_routes

    if split == "validation":
        routes = validation_routes(routes_per_seed=max(1, -(-n // 10)), scale=scale)
    else:
        routes = heldout_routes(scale=scale)
    return routes[:n]


def _warm(routes: list[Any]) -> None:
    """Build every route once (the route cache), so no timing pays for route sampling."""
    from scppl.rollout import Backend

    for r in routes:
        Backend().make_env(r).close()


def speed(run: str, routes: list[Any], batches: list[int], workers: int) -> None:
    import torch

    from scppl.batched_rollout import batch_actor, run_batched
    from scppl.evaluate import evaluate_routes
    from scppl.rollout import AgentSpec, Backend, PolicyAgent, load_policy, run_episode

    _warm(routes)
    rows: list[tuple[str, float, int]] = []
    torch.set_num_threads(1)
    agent = PolicyAgent(load_policy(run))
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    t = time.perf_counter()
    traces = [run_episode(agent, r, backend=Backend()) for r in routes]
    rows.append(("loop (1 process, 1 core)", time.perf_counter() - t, _steps(traces)))
    for b in batches:
        t = time.perf_counter()
        traces = run_batched(batch_actor(agent), routes, backend=Backend(), batch=b)
        rows.append((f"batch {b}, 1 core", time.perf_counter() - t, _steps(traces)))
    os.sched_setaffinity(0, cores)
    spec = AgentSpec(kind="run", run_dir=run)
    for label, kw in (
        (f"evaluate ({workers} workers, batch 1)", {"batch": 1}),
        (f"evaluate ({workers} workers, batch 16: defaults)", {}),
    ):
        t = time.perf_counter()
        traces = evaluate_routes(spec, routes, workers=workers, progress=False, **kw)
        rows.append((label, time.perf_counter() - t, _steps(traces)))
    base_eps, base_steps = len(routes) / rows[0][1], rows[0][2] / rows[0][1]
    print(f"{len(routes)} routes, policy {run}")
    print("| loop | wall s | episodes/s | × | control steps/s | × |")
    print("|---|---:|---:|---:|---:|---:|")
    for label, wall, steps in rows:
        eps, sps = len(routes) / wall, steps / wall
        print(
            f"| {label} | {wall:.1f} | {eps:.2f} | {eps / base_eps:.2f} | {sps:.0f} "
            f"| {sps / base_steps:.2f} |"
        )


def _steps(traces: list[Any]) -> int:
    return int(sum(len(t.actions) for t in traces))


def paired(runs: list[str], routes: list[Any], workers: int, batch: int) -> None:
    from scppl.evaluate import evaluate_routes
    from scppl.paired import paired_bootstrap
    from scppl.rollout import AgentSpec

    _warm(routes)
    per: dict[int, dict[str, list[list[float]]]] = {1: {}, batch: {}}
    for run in runs:
        spec = AgentSpec(kind="run", run_dir=run)
        for b in (1, batch):
            traces = evaluate_routes(spec, routes, workers=workers, batch=b, progress=False)
            for key in ("success", "route_completion"):
                per[b].setdefault(key, []).append([float(t.metrics[key]) for t in traces])
        seq, bat = per[1]["success"][-1], per[batch]["success"][-1]
        same = sum(a == b for a, b in zip(seq, bat, strict=True))
        print(f"{run}: success {np.mean(seq):.3f} → {np.mean(bat):.3f} ({same}/{len(seq)} same)")
    print(f"{len(runs)} runs × {len(routes)} validation routes, batched (B={batch}) − sequential")
    print("| metric | sequential | batched | batched − sequential [95 % CI] |")
    print("|---|---:|---:|---|")
    for key in ("success", "route_completion"):
        a, b = np.asarray(per[batch][key]), np.asarray(per[1][key])
        mean, lo, hi = paired_bootstrap(a, b)
        print(f"| {key} | {b.mean():.3f} | {a.mean():.3f} | {mean:+.3f} [{lo:+.3f}, {hi:+.3f}] |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", action="store_true")
    ap.add_argument("--paired", nargs="+", metavar="RUN", default=None)
    ap.add_argument("--run", default="results/full/runs/bc-s0-98320e22a8")
    ap.add_argument("--routes", type=int, default=32)
    ap.add_argument("--scale", default="study", help="route scale (the runs' own: study)")
    ap.add_argument("--batches", type=int, nargs="+", default=[16])
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ns = ap.parse_args()
    if ns.speed:
        speed(ns.run, _routes(ns.routes, ns.scale, "validation"), ns.batches, ns.workers)
    if ns.paired:
        paired(ns.paired, _routes(ns.routes, ns.scale, "validation"), ns.workers, ns.batch)


if __name__ == "__main__":
    main()
