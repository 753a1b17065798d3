"""Two builds of the native module, compared in one process: the vector env's speed-up.

    .venv/bin/python tools/vec_ab.py BASE.so NEW.so [--envs 2] [--blocks 40]

Each ``.so`` is a build of ``scppl._native`` (``target/release/lib_native.so`` of a
``cargo build --release -p scppl_py`` in a worktree of the other commit, or a copy of
``python/scppl/_native.abi3.so``; both of commits that take a ``SimConfig`` object, from
the vec_sim crate on). Both are loaded side by side; their ``VecSim(k)``,
built on the same routes, take turns in blocks of 25 steps with rounds of the same k
routes stepped in turn through the installed build, so all three see the same drift of
the machine's speed and the same process (memory layout, thread placement). Separate
processes vary by 5–10 % between runs on this VM; in one process the order of two
builds holds from run to run. Prints each build's speed-up (median in-turn round over
its median batch) and medians in µs.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import statistics
import time
from types import ModuleType

import numpy as np

import scppl
from scppl.vector import native_vec_sim, route_args


def load_build(path: str) -> ModuleType:
    """Loads one build of ``scppl._native`` from ``path``, apart from the installed one."""
    loader = importlib.machinery.ExtensionFileLoader("scppl._native", path)
    spec = importlib.util.spec_from_file_location("scppl._native", path, loader=loader)
    if spec is None:
        raise FileNotFoundError(path)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def vec_sim(native: ModuleType, envs: list[scppl.TerrainNavEnv]):
    """``native.VecSim`` over the routes of ``envs``, as ``VecTerrainNavEnv`` builds it."""
    cfg = envs[0].config
    vec = native_vec_sim(native, envs)
    # Each build checks that the terrain is its own class, so each generates its own.
    terrain = native.Terrain.generate(
        cfg.terrain_seed,
        size=float(cfg.terrain_size),
        cell_size=float(cfg.cell_size),
        difficulty=float(cfg.difficulty),
    )
    for i, env in enumerate(envs):
        vec.set(i, terrain, *route_args(env.route), cfg.sensor_seed + i, env.max_steps)
    return vec


def compare(paths: list[str], k: int, blocks: int) -> dict[str, tuple[float, float]]:
    """{path: (speed-up, median batch µs)} and the median in-turn round under key "turn"."""
    singles = [scppl.TerrainNavEnv(terrain_seed=0, route_seed=i) for i in range(k)]
    for env in singles:
        env.reset(seed=0)
    vecs = {path: vec_sim(load_build(path), singles) for path in paths}
    actions = np.tile(np.array([1.0, 0.2], np.float32), (k, 1))
    batch_times: dict[str, list[float]] = {path: [] for path in paths}
    turn_times: list[float] = []
    for _ in range(blocks):
        for path, vec in vecs.items():
            for _ in range(25):
                t0 = time.perf_counter()
                vec.step(actions)
                batch_times[path].append(time.perf_counter() - t0)
            for _ in range(13):
                t0 = time.perf_counter()
                for env in singles:
                    env.unwrapped._sim.step_observe(actions[0])
                turn_times.append(time.perf_counter() - t0)
    turn = statistics.median(turn_times)
    out = {
        p: (turn / statistics.median(t), statistics.median(t) * 1e6) for p, t in batch_times.items()
    }
    out["turn"] = (1.0, turn * 1e6)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("builds", nargs=2, help="two builds of scppl._native (.so)")
    parser.add_argument("--envs", type=int, default=2, help="sub-environments k")
    parser.add_argument("--blocks", type=int, default=40, help="rounds of 25 steps per build")
    args = parser.parse_args()
    result = compare(args.builds, args.envs, args.blocks)
    for path in args.builds:
        x, batch = result[path]
        print(f"{path}: {x:.3f}x (batch {batch:.0f} µs)")
    print(f"in turn: {result['turn'][1]:.0f} µs")


if __name__ == "__main__":
    main()
