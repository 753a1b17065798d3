"""Expert benchmark (issue 5): the expert against a naive drive-at-the-goal controller.

Runs every ``(terrain_seed, route_seed)`` pair in the real simulator, one process per
core, and prints Markdown tables:

1. default difficulty: success, route completion, mean CTE (footprint on the terrain to
   the expert's path, m), max |roll| and |pitch| (deg), plan time and wall time per route,
   for the expert and the naive controller;
2. success against difficulty 0, 0.25, 0.5, 0.75, 1.

Usage::

    python benches/expert_eval.py                       # 10 seeds × 10 routes + sweep
    python benches/expert_eval.py --seeds 3 --routes 2 --sweep-routes 1   # smoke run
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import sys
import time
from collections import defaultdict
from dataclasses import asdict, dataclass

import numpy as np

from scppl.config import EnvConfig

TERRAIN_SEED_BASE = 5000
"""Bench terrains: seeds 5000…, outside the training (0–99) and held-out (1000–1009) sets."""


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    controller: str
    difficulty: float
    terrain_seed: int
    route_seed: int


@dataclass
class Result:
    """One episode's outcome."""

    controller: str
    difficulty: float
    terrain_seed: int
    route_seed: int
    event: str
    success: float
    completion: float
    mean_cte: float
    max_roll_deg: float
    max_pitch_deg: float
    plan_s: float
    wall_s: float
    steps: int
    w_jitter: float


def naive_action(state: object, goal: np.ndarray) -> np.ndarray:
    """Turn towards the current goalpoint and drive at it (no terrain awareness)."""
    p = np.asarray(state.position)[:2]  # type: ignore[attr-defined]
    yaw = float(state.rpy[2])  # type: ignore[attr-defined]
    dx, dy = goal - p
    err = math.atan2(math.sin(math.atan2(dy, dx) - yaw), math.cos(math.atan2(dy, dx) - yaw))
    v = 1.5 * max(0.0, math.cos(err))
    return np.array([v, float(np.clip(2.0 * err, -2.0, 2.0))], dtype=np.float32)


def run(job: Job) -> Result | None:
    """Drive one route; None when no route can be sampled on that terrain."""
    import scppl
    from scppl.expert import Expert
    from scppl.planning.planner import _CACHE

    try:
        env = scppl.TerrainNavEnv(
            terrain_seed=job.terrain_seed, route_seed=job.route_seed, difficulty=job.difficulty
        )
    except scppl.TerrainError as err:
        print(f"skip {job}: {err}", file=sys.stderr)
        return None
    u = env.unwrapped
    _CACHE.clear()  # time the cost map too (the route sampler left it cached)
    t0 = time.perf_counter()
    expert = Expert(u)
    try:
        expert.plan()
    except scppl.PlanningError as err:
        print(f"skip {job}: {err}", file=sys.stderr)
        return None
    plan_s = time.perf_counter() - t0
    env.reset(seed=job.route_seed)
    goals = np.asarray(u.route.goalpoints, dtype=np.float64)
    event, steps, cte, rp, acts = "running", 0, [], [], []
    t0 = time.perf_counter()
    info: dict = {}
    while True:
        s = u.state()
        if job.controller == "expert":
            a = expert.act(s)
        else:
            a = naive_action(s, goals[min(s.waypoint_index, len(goals) - 1)])
        _, _, term, trunc, info = env.step(a)
        acts.append(a)
        steps += 1
        pose = np.asarray(info["pose"], dtype=np.float64)
        cte.append(expert.cross_track_error(pose[:3]))
        rp.append(np.abs(pose[3:5]))
        event = str(info["event"])
        if term or trunc:
            break
    wall_s = time.perf_counter() - t0
    rp_max = np.degrees(np.max(rp, axis=0))
    success = event == "success"
    return Result(
        job.controller,
        job.difficulty,
        job.terrain_seed,
        job.route_seed,
        event,
        float(success),
        1.0 if success else float(info["waypoint_index"]) / len(goals),
        float(np.mean(cte)),
        float(rp_max[0]),
        float(rp_max[1]),
        plan_s,
        wall_s,
        steps,
        float(np.abs(np.diff(np.asarray(acts)[:, 1])).mean() / 0.1) if len(acts) > 1 else 0.0,
    )


NUM = (
    "success",
    "completion",
    "mean_cte",
    "max_roll_deg",
    "max_pitch_deg",
    "plan_s",
    "wall_s",
    "w_jitter",
)


def summary_table(results: list[Result], title: str) -> str:
    """Markdown table of the per-controller means."""
    by = defaultdict(list)
    for r in results:
        by[r.controller].append(r)
    lines = [
        f"### {title}",
        "",
        "| controller | routes | success | route completion | mean CTE (m) | "
        "max abs roll (deg) | max abs pitch (deg) | W-jitter (rad/s²) | plan incl. cost map (ms) | "
        "wall per route (s) | failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, rs in sorted(by.items()):
        fails = defaultdict(int)
        for r in rs:
            if not r.success:
                fails[r.event] += 1
        fail_text = ", ".join(f"{k} {v}" for k, v in sorted(fails.items())) or "-"
        mean = {k: float(np.mean([getattr(r, k) for r in rs])) for k in asdict(rs[0]) if k in NUM}
        worst_roll = max(r.max_roll_deg for r in rs)
        worst_pitch = max(r.max_pitch_deg for r in rs)
        lines.append(
            f"| {name} | {len(rs)} | {mean['success']:.1%} | {mean['completion']:.3f} | "
            f"{mean['mean_cte']:.3f} | {mean['max_roll_deg']:.1f} (worst {worst_roll:.1f}) | "
            f"{mean['max_pitch_deg']:.1f} (worst {worst_pitch:.1f}) | {mean['w_jitter']:.2f} | "
            f"{1e3 * mean['plan_s']:.0f} | {mean['wall_s']:.2f} | {fail_text} |"
        )
    return "\n".join(lines)


def sweep_table(results: list[Result]) -> str:
    """Markdown table of success (and completion) against difficulty."""
    diffs = sorted({r.difficulty for r in results})
    names = sorted({r.controller for r in results})
    head = "| difficulty | " + " | ".join(f"{n} success | {n} completion" for n in names) + " |"
    lines = ["### Success against difficulty", "", head, "|---" * (1 + 2 * len(names)) + "|"]
    for d in diffs:
        cells = []
        for n in names:
            rs = [r for r in results if r.difficulty == d and r.controller == n]
            if rs:
                cells.append(f"{np.mean([r.success for r in rs]):.0%} ({len(rs)})")
                cells.append(f"{np.mean([r.completion for r in rs]):.3f}")
            else:
                cells += ["-", "-"]
        lines.append(f"| {d:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--seeds", type=int, default=10, help="terrain seeds at the default difficulty")
    p.add_argument("--routes", type=int, default=10, help="routes per terrain seed")
    p.add_argument(
        "--difficulty", type=float, default=EnvConfig.difficulty, help="the default difficulty"
    )
    p.add_argument("--sweep", type=float, nargs="*", default=[0.0, 0.25, 0.5, 0.75, 1.0])
    p.add_argument("--sweep-seeds", type=int, default=5, help="terrain seeds per sweep level")
    p.add_argument("--sweep-routes", type=int, default=4, help="routes per seed per sweep level")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--csv", default=None, help="also write every episode to this CSV file")
    args = p.parse_args(argv)

    main_jobs = [
        Job(c, args.difficulty, TERRAIN_SEED_BASE + t, r)
        for c in ("expert", "naive")
        for t in range(args.seeds)
        for r in range(args.routes)
    ]
    sweep_jobs = [
        Job(c, d, TERRAIN_SEED_BASE + t, r)
        for d in args.sweep
        for c in ("expert", "naive")
        for t in range(args.sweep_seeds)
        for r in range(args.sweep_routes)
        if not (d == args.difficulty and t < args.seeds and r < args.routes)
    ]
    jobs = main_jobs + sweep_jobs
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        results = [r for r in pool.imap_unordered(run, jobs, chunksize=1) if r is not None]
    elapsed = time.perf_counter() - t0
    main_res = [r for r in results if r.difficulty == args.difficulty]
    default = [
        r
        for r in main_res
        if r.terrain_seed < TERRAIN_SEED_BASE + args.seeds and r.route_seed < args.routes
    ]
    print(
        summary_table(
            default,
            f"Difficulty {args.difficulty:g}: {args.seeds} terrain seeds × {args.routes} routes",
        )
    )
    print()
    print(sweep_table(results))
    print(f"\n{len(results)} episodes in {elapsed:.0f} s on {args.workers} processes")
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(asdict(results[0])))
            w.writeheader()
            for r in sorted(results, key=lambda r: (r.controller, r.difficulty, r.terrain_seed)):
                w.writerow(asdict(r))


if __name__ == "__main__":
    main()
