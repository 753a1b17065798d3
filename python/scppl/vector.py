"""``VecTerrainNavEnv``: n simulations stepped by the Rust core in one call, in parallel.

A gymnasium 1.x :class:`gymnasium.vector.VectorEnv` with ``AutoresetMode.NEXT_STEP``:
the step after a sub-environment ends resets it (its action is ignored) and returns its
first observation. A reset sub-environment starts its route again from the start pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from scppl import _native
from scppl.config import EnvConfig
from scppl.env import TerrainNavEnv
from scppl.errors import ConfigError
from scppl.types import Route


def native_vec_sim(native: Any, envs: list[TerrainNavEnv], spin_us: int = 200) -> Any:
    """An empty ``native.VecSim`` for ``envs`` (sensor settings of the first one's config).

    ``native`` is the ``scppl._native`` module, or another build of it (tools/vec_ab.py).
    Each simulation gets its own sensor seed and step limit in ``VecSim.set``.
    """
    cfg = envs[0].config
    config = cfg.sim_config(
        sensor_seed=cfg.sensor_seed,
        reach_radius=cfg.reach_radius,
        max_steps=max(env.max_steps for env in envs),
        native=native,
    )
    return native.VecSim(len(envs), config, spin_us=spin_us)


def route_args(route: Route) -> tuple[tuple[float, ...], list[tuple[float, ...]]]:
    """``(start_pose, goalpoints)`` of a route as ``VecSim.set`` takes them."""
    start = tuple(float(v) for v in route.start_pose)
    return start, [tuple(float(v) for v in g) for g in route.goalpoints]


class VecTerrainNavEnv(VectorEnv):
    """n :class:`TerrainNavEnv` episodes stepped together in Rust (rayon across cores).

    Args:
        num_envs: number of sub-environments.
        config: base :class:`EnvConfig` (``overrides`` replace fields by name).
        route_seeds: one route seed per sub-environment (default ``route_seed + i``).
        terrain_seeds: one terrain seed per sub-environment (default all ``terrain_seed``).
        spin_us: after each step, the worker threads stay awake (spinning) for up to this
            many microseconds waiting for the next one, in [0, 100000]. Waking a
            sleeping virtual CPU costs about 100 µs, so a loop that steps again within
            the window runs faster; 0 never spins. At most one core less than the
            machine has spins, and only for the window. On the development VM a worker
            that has slept also runs slower for a long while after, so a loop whose
            other work leaves the cores idle for longer (a single-threaded policy, say)
            may gain from a window longer than that work (see the README's figures).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        config: EnvConfig | None = None,
        *,
        route_seeds: list[int] | None = None,
        terrain_seeds: list[int] | None = None,
        spin_us: int = 200,
        **overrides: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or not 1 <= num_envs <= 4096:
            raise ConfigError(f"num_envs must be an integer in [1, 4096], got {num_envs!r}")
        if isinstance(spin_us, bool) or not isinstance(spin_us, int) or not 0 <= spin_us <= 100_000:
            raise ConfigError(f"spin_us must be an integer in [0, 100000], got {spin_us!r}")
        base = EnvConfig.from_overrides(config, **overrides)
        route_seeds = (
            list(route_seeds)
            if route_seeds is not None
            else [base.route_seed + i for i in range(num_envs)]
        )
        terrain_seeds = (
            list(terrain_seeds) if terrain_seeds is not None else [base.terrain_seed] * num_envs
        )
        if len(route_seeds) != num_envs or len(terrain_seeds) != num_envs:
            raise ConfigError(f"route_seeds and terrain_seeds need {num_envs} entries each")
        self.envs = [
            TerrainNavEnv(base, terrain_seed=t, route_seed=r)
            for t, r in zip(terrain_seeds, route_seeds, strict=True)
        ]
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._vec = native_vec_sim(_native, self.envs, spin_us)
        self._sensor_seeds = [base.sensor_seed + i for i in range(num_envs)]

    def _set(self, i: int) -> None:
        env = self.envs[i]
        self._vec.set(
            i,
            env.terrain,
            *route_args(env.route),
            self._sensor_seeds[i],
            env.max_steps,
        )

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Resets every sub-environment; ``seed`` (int or list) reseeds the sensor noise."""
        if options:
            raise ConfigError(f"VecTerrainNavEnv.reset takes no options, got {sorted(options)}")
        if seed is not None:
            seeds = (
                [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed)
            )
            if len(seeds) != self.num_envs:
                raise ConfigError(f"seed list needs {self.num_envs} entries, got {len(seeds)}")
            self._sensor_seeds = [int(s) for s in seeds]
        for i in range(self.num_envs):
            self._set(i)
        obs = self._vec.observe()
        return obs, self._infos(["running"] * self.num_envs)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        # Everything (autoreset, flags, infos) happens in one native call: Python code
        # right after a step runs on caches the step has just flushed, so each line costs.
        # The core converts the actions and checks them (ActionError, nothing stepped).
        return self._vec.step(actions)

    def _infos(self, events: list[str]) -> dict[str, Any]:
        infos = self._vec.infos()
        infos["event"] = np.array(events, dtype=object)
        return infos

    def close_extras(self, **kwargs: Any) -> None:
        self.envs = []
