"""Speed-up of the Rust-batched vector env over the same envs stepped one after another.

    .venv/bin/python benches/vec_speedup.py [--envs 2] [--blocks 24] [--spin-us 200]

Alternates blocks of 25 back-to-back ``VecTerrainNavEnv(k).step`` calls with 25 rounds of
stepping the same k routes in turn through the binding, same actions, so both see the
same drift of this machine's speed; prints the ratio of the medians and both medians
(µs). To compare two builds, run it for each in turn, several times.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import scppl


def speedup(k: int, blocks: int = 24, spin_us: int = 200) -> tuple[float, float, float]:
    """(speed-up, median batched step µs, median in-turn round µs) for k sub-environments.

    ``spin_us`` is the vector env's: at the default the worker falls asleep during each
    block stepped in turn; 100000 keeps it awake through them.
    """
    actions = np.tile(np.array([1.0, 0.2], np.float32), (k, 1))
    batched = scppl.VecTerrainNavEnv(k, terrain_seed=0, route_seed=0, spin_us=spin_us)
    batched.reset(seed=0)
    singles = [scppl.TerrainNavEnv(terrain_seed=0, route_seed=i) for i in range(k)]
    for env in singles:
        env.reset(seed=0)
    batch_times, turn_times = [], []
    for _ in range(blocks):
        for _ in range(25):
            t0 = time.perf_counter()
            batched.step(actions)
            batch_times.append(time.perf_counter() - t0)
        for _ in range(25):
            t0 = time.perf_counter()
            for env in singles:
                env.unwrapped._sim.step_observe(actions[0])
            turn_times.append(time.perf_counter() - t0)
    batch, turn = statistics.median(batch_times) * 1e6, statistics.median(turn_times) * 1e6
    return turn / batch, batch, turn


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--envs", type=int, default=2, help="sub-environments k")
    parser.add_argument("--blocks", type=int, default=24, help="alternating blocks of 25 steps")
    parser.add_argument("--spin-us", type=int, default=200, help="the vector env's spin_us")
    args = parser.parse_args()
    x, batch, turn = speedup(args.envs, args.blocks, args.spin_us)
    print(f"VecTerrainNavEnv({args.envs}): {x:.2f}x  (batch {batch:.0f} µs, in turn {turn:.0f} µs)")


if __name__ == "__main__":
    main()
