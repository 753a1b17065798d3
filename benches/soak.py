"""Soak: random-action steps with resets on generated terrain; checks for NaN and that
resident memory stays flat, and does 100K snapshot/restore cycles.

    .venv/bin/python benches/soak.py [--steps 100000] [--vec 16]

With ``--vec N`` it soaks ``VecTerrainNavEnv(N)`` instead (``--steps`` env steps in all,
episodes ending by themselves and reset by the autoreset), without the snapshot cycles.
Exits non-zero on a NaN observation or on resident memory growing more than 32 MiB
between the first and the last tenth of the run.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

import scppl


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def soak_vector(n: int, steps: int) -> int:
    """``steps`` env steps of ``VecTerrainNavEnv(n)`` with random actions; 0 when sound."""
    rng = np.random.default_rng(0)
    # Short episodes (30 s), so the autoreset runs often.
    env = scppl.VecTerrainNavEnv(n, difficulty=1.0, max_steps=300, route_seeds=list(range(n)))
    env.reset(seed=0)
    batches = max(1, steps // n)
    t0, ended, rss = time.perf_counter(), 0, []
    for i in range(batches):
        obs, _, term, trunc, _ = env.step(rng.uniform(-2, 2, (n, 2)).astype(np.float32))
        if not all(np.all(np.isfinite(v)) for v in obs.values()):
            print(f"NaN in the observation at batch {i}", file=sys.stderr)
            return 1
        ended += int(np.count_nonzero(term | trunc))
        if i % max(1, batches // 10) == 0:
            rss.append(rss_mib())
    steps_s = batches * n / (time.perf_counter() - t0)
    growth = rss[-1] - rss[1] if len(rss) > 2 else 0.0
    print(
        f"VecTerrainNavEnv({n}): {batches * n} env steps, {ended} episodes ended and "
        f"autoreset, {steps_s:.0f} env steps/s; RSS {rss[1]:.1f} → {rss[-1]:.1f} MiB"
    )
    return 0 if growth < 32 else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--snapshots", type=int, default=100_000)
    parser.add_argument("--vec", type=int, default=0, help="soak VecTerrainNavEnv(N) instead")
    args = parser.parse_args()
    if args.vec:
        return soak_vector(args.vec, args.steps)
    rng = np.random.default_rng(0)
    envs = [scppl.TerrainNavEnv(terrain_seed=s, route_seed=s, difficulty=1.0) for s in range(4)]
    env = envs[0]
    env.reset(seed=0)
    t0, episodes, rss = time.perf_counter(), 0, []
    for i in range(args.steps):
        obs, _, term, trunc, _ = env.step(rng.uniform(-2, 2, 2).astype(np.float32))
        if not all(np.all(np.isfinite(v)) for v in obs.values()):
            print(f"NaN in the observation at step {i}", file=sys.stderr)
            return 1
        if term or trunc or i % 500 == 499:
            episodes += 1
            env = envs[episodes % len(envs)]
            env.reset(seed=episodes)
        if i % max(1, args.steps // 10) == 0:
            rss.append(rss_mib())
    steps_s = args.steps / (time.perf_counter() - t0)
    snap = env.snapshot()
    before = rss_mib()
    for _ in range(args.snapshots):
        env.restore(env.snapshot())
    env.restore(snap)
    after = rss_mib()
    growth = rss[-1] - rss[1] if len(rss) > 2 else 0.0
    print(
        f"{args.steps} steps, {episodes} resets, {steps_s:.0f} steps/s; RSS {rss[1]:.1f} → "
        f"{rss[-1]:.1f} MiB; {args.snapshots} snapshot/restores: RSS {before:.1f} → {after:.1f} MiB"
    )
    return 0 if growth < 32 and after - before < 32 else 1


if __name__ == "__main__":
    sys.exit(main())
