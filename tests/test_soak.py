"""Soaks (``make test-slow``): long random-action runs that must stay finite and flat in memory.

Marked ``slow``: ``make test`` skips them, ``make test-slow`` runs them (a few minutes).
Each fails on a NaN observation or on resident memory growing more than 32 MiB between the
first and the last tenth of the run.
"""

from __future__ import annotations

import resource

import numpy as np
import pytest

scppl = pytest.importorskip("scppl")
pytestmark = pytest.mark.slow

GROWTH_MIB = 32.0


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def _finite(obs: dict) -> bool:
    return all(np.all(np.isfinite(v)) for v in obs.values())


def test_single_env_soak_and_snapshot_cycles(steps: int = 100_000, cycles: int = 100_000) -> None:
    rng = np.random.default_rng(0)
    envs = [scppl.TerrainNavEnv(terrain_seed=s, route_seed=s, difficulty=1.0) for s in range(4)]
    env, episodes, rss = envs[0], 0, []
    env.reset(seed=0)
    for i in range(steps):
        obs, _, term, trunc, _ = env.step(rng.uniform(-2, 2, 2).astype(np.float32))
        assert _finite(obs), f"NaN in the observation at step {i}"
        if term or trunc or i % 500 == 499:
            episodes += 1
            env = envs[episodes % len(envs)]
            env.reset(seed=episodes)
        if i % (steps // 10) == 0:
            rss.append(rss_mib())
    assert rss[-1] - rss[1] < GROWTH_MIB, rss
    snap, before = env.snapshot(), rss_mib()
    for _ in range(cycles):
        env.restore(env.snapshot())
    env.restore(snap)
    assert rss_mib() - before < GROWTH_MIB


def test_vector_env_soak_with_autoresets(n: int = 16, steps: int = 100_000) -> None:
    rng = np.random.default_rng(0)
    # Short episodes (30 s), so the autoreset runs often.
    env = scppl.VecTerrainNavEnv(n, difficulty=1.0, max_steps=300, route_seeds=list(range(n)))
    env.reset(seed=0)
    batches, ended, rss = steps // n, 0, []
    for i in range(batches):
        obs, _, term, trunc, _ = env.step(rng.uniform(-2, 2, (n, 2)).astype(np.float32))
        assert _finite(obs), f"NaN in the observation at batch {i}"
        ended += int(np.count_nonzero(term | trunc))
        if i % (batches // 10) == 0:
            rss.append(rss_mib())
    assert ended > n  # the autoreset really ran
    assert rss[-1] - rss[1] < GROWTH_MIB, rss
