"""Batched evaluation (scppl.batched_rollout) against the sequential loop it replaces.

Where the agent's actions do not depend on the batch (the blind rule, a row-wise policy),
every route's episode must be the sequential one bit for bit: same steps, actions, poses,
outcome, metrics. A learned policy's batched forward rounds differently; its difference
from the batch-1 forward is bounded here on real observations.
"""

from __future__ import annotations

import numpy as np
import pytest

from scppl import _native
from scppl.batched_rollout import DEFAULT_BATCH, batch_actor, run_batched
from scppl.evaluate import evaluate_routes
from scppl.heldout import heldout_routes
from scppl.rollout import AgentSpec, Backend, BlindAgent, PolicyAgent, run_episode
from scppl.vector import native_vec_sim, route_args

ROUTES = heldout_routes()[:5]
RUN = "results/full/runs/bc-s0-98320e22a8"
"""A committed BC policy (trained on the earlier benchmark's routes)."""


def _same(a, b) -> None:
    ra, rb = a.row(), b.row()
    ra.pop("wall_time_s"), rb.pop("wall_time_s")
    assert ra == rb
    for key in ("actions", "positions", "rpy", "cte"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.events == b.events


class RowPolicy:
    """A policy that acts on each observation alone, in float64 numpy (batch-invariant)."""

    def act(self, obs):
        goal = np.asarray(obs["goal"], np.float64).reshape(-1, 2)
        lidar = np.asarray(obs["lidar"], np.float64).reshape(len(goal), -1)
        v = 0.4 + 0.1 * np.tanh(lidar.mean(axis=1))
        a = np.stack([v, np.clip(1.5 * goal[:, 1], -2, 2)], axis=1).astype(np.float32)
        return a if np.ndim(obs["goal"]) == 2 else a[0]


class ProprioRowPolicy(RowPolicy):
    """:class:`RowPolicy` that also reads ``proprio``: equal episodes mean the vector sim's
    proprioception (zeros where a slot starts, then odometry and the last action) is the
    single env's."""

    def act(self, obs):
        a = np.asarray(super().act(obs), np.float32)
        p = np.asarray(obs["proprio"], np.float64).reshape(-1, 4)
        slow = (0.2 * np.tanh(p[:, 2] - p[:, 0])).astype(np.float32)  # commanded − odometry
        return a + np.stack([slow, np.zeros_like(slow)], axis=1).reshape(a.shape)


@pytest.mark.parametrize(
    "agent", [BlindAgent(0.8), PolicyAgent(RowPolicy()), PolicyAgent(ProprioRowPolicy())]
)
def test_a_batch_invariant_agent_drives_every_route_exactly_as_sequentially(agent) -> None:
    backend = Backend()
    sequential = [run_episode(agent, r, backend=backend) for r in ROUTES]
    ended: list[int] = []
    # Two slots for five routes: slots are refilled, and the last one waits paused.
    batched = run_batched(
        batch_actor(agent),
        ROUTES,
        backend=backend,
        batch=2,
        on_episode=lambda i, t: ended.append(i),
    )
    assert [t.route for t in batched] == ROUTES
    assert sorted(ended) == list(range(len(ROUTES)))
    for a, b in zip(sequential, batched, strict=True):
        _same(a, b)


def test_evaluate_routes_batched_over_two_workers_keeps_route_order_and_episodes() -> None:
    spec = AgentSpec(kind="blind", speed=0.8)
    one = evaluate_routes(spec, ROUTES, workers=1, batch=1, progress=False)
    two = evaluate_routes(spec, ROUTES, workers=2, batch=2, progress=False)
    for a, b in zip(one, two, strict=True):
        _same(a, b)


def test_agents_that_read_privileged_state_are_not_batched() -> None:
    from scppl.rollout import ExpertAgent, RandomAgent

    assert batch_actor(ExpertAgent()) is None
    assert batch_actor(RandomAgent()) is None  # its stream is per episode

    class Stateful:
        def act(self, obs):
            return np.zeros(2, np.float32)

        def reset(self):
            pass

    assert batch_actor(PolicyAgent(Stateful())) is None
    assert batch_actor(PolicyAgent(RowPolicy())) is not None


def test_a_learned_policy_batched_acts_within_a_bound_of_its_batch_one_actions() -> None:
    import torch

    from scppl.policy import MultimodalPolicy, PolicyActor, PolicyConfig

    torch.manual_seed(0)
    actor = PolicyActor(MultimodalPolicy(PolicyConfig()))
    backend = Backend()
    obs = []
    for r in ROUTES:
        env = backend.make_env(r)
        o, _ = env.reset(seed=r.route_seed)
        for _ in range(3):
            o = env.step(np.array([0.6, 0.2], np.float32))[0]
        obs.append(o)
        env.close()
    batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
    with torch.inference_mode():
        together = actor.act(batch)
        alone = np.stack([actor.act(o) for o in obs])
    # float32 rounding of a different accumulation order: a few ulp of a unit action
    assert np.abs(together - alone).max() <= 1e-5


def test_a_paused_vector_sim_slot_stands_still_and_reads_zeros() -> None:
    backend = Backend()
    envs = [backend.make_env(r) for r in ROUTES[:2]]
    for env, r in zip(envs, ROUTES, strict=False):
        env.reset(seed=r.route_seed)
    vec = native_vec_sim(_native, envs, spin_us=0)
    for i, (env, r) in enumerate(zip(envs, ROUTES, strict=False)):
        vec.set(i, env.terrain, *route_args(env.route), r.route_seed, env.max_steps)
    act = np.array([[0.8, 0.1], [0.8, -0.1]], np.float32)
    vec.step(act)
    vec.pause(1)
    assert vec.is_paused(1) and not vec.is_paused(0)
    before = vec.infos()["pose"].copy()
    obs, _, term, trunc, infos = vec.step(act)
    np.testing.assert_array_equal(infos["pose"][1], before[1])
    assert not np.array_equal(infos["pose"][0], before[0])
    assert not obs["camera"][1].any() and not obs["lidar"][1].any()
    assert infos["event"][1] == "running" and not term[1] and not trunc[1]
    # the running slot is its single env's twin, step for step
    envs[0].step(act[0])
    o0, *_ = envs[0].step(act[0])
    for k in o0:
        np.testing.assert_array_equal(obs[k][0], o0[k])


def test_bad_batch_sizes_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="batch"):
        run_batched(lambda o: o, ROUTES, backend=Backend(), batch=0)
    with pytest.raises(ValueError, match="batch"):
        evaluate_routes(AgentSpec(kind="blind"), ROUTES, batch=True, progress=False)


def test_the_cli_default_batch_is_the_library_default() -> None:
    from scppl.cli import build_parser

    ns = build_parser().parse_args(["evaluate", "--policy", "blind"])
    assert ns.batch == DEFAULT_BATCH


def test_a_learned_policy_batched_episode_does_not_depend_on_its_batch_mates() -> None:
    from scppl.rollout import load_policy

    act = batch_actor(PolicyAgent(load_policy(RUN)))
    assert act is not None
    backend = Backend()
    alone = run_batched(act, [ROUTES[3], ROUTES[0]], backend=backend, batch=4)
    crowd = run_batched(act, ROUTES, backend=backend, batch=4)
    _same(alone[0], crowd[3])
    _same(alone[1], crowd[0])
    spec = AgentSpec(kind="run", run_dir=RUN)
    two = evaluate_routes(spec, ROUTES, workers=2, batch=4, progress=False)
    for a, b in zip(crowd, two, strict=True):
        _same(a, b)


def test_at_a_fixed_batch_size_a_rows_action_depends_on_that_row_alone() -> None:
    import torch

    from scppl.policy import MultimodalPolicy, PolicyActor, PolicyConfig

    torch.manual_seed(1)
    actor = PolicyActor(MultimodalPolicy(PolicyConfig()))
    rng = np.random.default_rng(0)
    from scppl.preprocess import OBS_SHAPES

    def random_obs(n: int) -> dict[str, np.ndarray]:
        obs = {
            k: rng.normal(size=(n, *shape)).astype(np.float32) for k, shape in OBS_SHAPES.items()
        }
        obs["camera"] = rng.integers(0, 256, size=(n, *OBS_SHAPES["camera"]), dtype=np.uint8)
        obs["lidar"] = np.abs(obs["lidar"]) * 5
        return obs

    batch = random_obs(8)
    ref = actor.act(batch)
    for _ in range(3):
        other = random_obs(8)
        perm = rng.permutation(8)
        mixed = {k: other[k].copy() for k in other}
        for k in mixed:
            mixed[k][perm[:4]] = batch[k][:4]
        out = actor.act(mixed)
        np.testing.assert_array_equal(out[perm[:4]], ref[:4])
