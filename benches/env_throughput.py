"""Environment throughput: medians of a full step, predict(horizon=2), snapshot/restore and
the Rust-batched vector env, through Python, on the default terrain (100 m at 0.25 m,
difficulty 1.0).

    .venv/bin/python benches/env_throughput.py [--steps 2000]

Prints a Markdown table. Timings are wall-clock medians over repeated calls on this
machine; the criterion benches (``cargo bench``) measure the Rust parts without Python.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import statistics
import time

import numpy as np
from vec_speedup import speedup

import scppl
from scppl import _native


def median_us(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def solo_step_us(n: int, seed: int = 0) -> float:
    """Median TerrainNavEnv.step in this process (µs), random actions, resets included."""
    rng = np.random.default_rng(seed)
    acts = rng.uniform([-0.5, -1.0], [1.5, 1.0], size=(n, 2)).astype(np.float32)
    env = scppl.TerrainNavEnv(terrain_seed=0, route_seed=seed)
    env.reset(seed=seed)
    it = iter(acts)

    def step():
        _, _, term, trunc, _ = env.step(next(it))
        if term or trunc:
            env.reset()

    return median_us(step, n)


def python_layer(actions: np.ndarray, block: int = 25) -> tuple[float, float]:
    """(TerrainNavEnv.step, Sim.step_observe): median µs over the same states.

    Two identical envs take the same actions, so they stay in lockstep and their
    physics costs the same; one steps through gymnasium's API, the other through the
    binding alone, in alternating blocks so both see the same drift of this machine's
    speed. The difference is the Python layer's overhead.
    """
    envs = [scppl.TerrainNavEnv(terrain_seed=0, route_seed=0) for _ in range(2)]
    for env in envs:
        env.reset(seed=0)
    gym_times, raw_times = [], []

    def gym_step(a: np.ndarray) -> bool:
        _, _, term, trunc, _ = envs[0].step(a)
        return term or trunc

    def raw_step(a: np.ndarray) -> bool:
        _, info = envs[1].unwrapped._sim.step_observe(a)
        return info["event"] in ("success", "rollover", "stuck", "timeout")

    sides = [(envs[0], gym_step, gym_times), (envs[1], raw_step, raw_times)]
    for start in range(0, len(actions), block):
        for env, step, times in sides:
            for a in actions[start : start + block]:
                t0 = time.perf_counter()
                ended = step(a)
                times.append(time.perf_counter() - t0)
                if ended:  # the other env ends at the same step of its block
                    env.reset()
    return statistics.median(gym_times) * 1e6, statistics.median(raw_times) * 1e6


def process_ceiling(n: int) -> tuple[float, float]:
    """(one process alone, each of two processes at once): median step time in µs.

    Two independent processes share nothing, so their slowdown against one alone is
    the machine's own limit on running two simulations at once (shared caches, memory
    bandwidth, clock), which no vector env can beat.
    """
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        alone = pool.apply(solo_step_us, (n, 0))
    with ctx.Pool(2) as pool:
        both = pool.starmap(solo_step_us, [(n, 0), (n, 1)])
    return alone, statistics.mean(both)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="timed calls per row")
    args = parser.parse_args()
    n = args.steps
    rng = np.random.default_rng(0)
    actions = rng.uniform([-0.5, -1.0], [1.5, 1.0], size=(n, 2)).astype(np.float32)

    gym_us, raw_us = python_layer(actions)
    rows = [
        ("TerrainNavEnv.step (physics + LiDAR + camera + IMU + info)", gym_us),
        ("Sim.step_observe (binding only, same states and actions)", raw_us),
    ]
    env = scppl.TerrainNavEnv(terrain_seed=0, route_seed=0)
    env.reset(seed=0)
    rows.append(("Sim.observe (LiDAR + camera + IMU)", median_us(env.unwrapped._sim.observe, n)))
    env.reset()
    a = np.array([1.0, 0.2], np.float32)
    rows.append(("TerrainNavEnv.predict(horizon=2)", median_us(lambda: env.predict(a, 2), n // 2)))
    rows.append(("snapshot + restore (Python)", median_us(lambda: env.restore(env.snapshot()), n)))
    t0 = time.perf_counter()
    _native.Terrain.generate(123)
    rows.append(("Terrain.generate (100 m at 0.25 m)", (time.perf_counter() - t0) * 1e6))

    # The vector env against the same k routes stepped one after another through the
    # binding, same actions, in alternating blocks so both see this machine's drift:
    # the speed-up of batching alone (benches/vec_speedup.py).
    speedups = []
    for k in (2, 8):
        x, batch, turn = speedup(k)
        rows.append((f"VecTerrainNavEnv({k}).step, per env step", batch / k))
        rows.append((f"{k} single envs stepped in turn, per env step", turn / k))
        speedups.append((k, x))

    alone, both = process_ceiling(n)
    rows.append(("TerrainNavEnv.step, 1 process alone", alone))
    rows.append(("TerrainNavEnv.step, each of 2 processes at once", both))

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    print("| operation | median (µs) | steps/s |")
    print("|---|---:|---:|")
    for name, us in rows:
        print(f"| {name} | {us:,.0f} | {1e6 / us:,.0f} |")
    print(f"Python layer over the binding: {gym_us - raw_us:.0f} µs a step (target ≤ 50)")
    for k, x in speedups:
        print(f"VecTerrainNavEnv({k}): {x:.2f}x the same {k} envs stepped in turn")
    print(f"two processes at once: {2 * alone / both:.2f}x one alone (the machine's ceiling)")


if __name__ == "__main__":
    main()
