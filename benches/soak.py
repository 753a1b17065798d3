"""Soak: random-action steps with resets on generated terrain; checks for NaN and that
resident memory stays flat, and does 100K snapshot/restore cycles.

    .venv/bin/python benches/soak.py [--steps 100000]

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--snapshots", type=int, default=100_000)
    args = parser.parse_args()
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
