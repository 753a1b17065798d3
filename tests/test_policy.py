"""Policy architecture, log-probability and preprocessing."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fake_env import random_obs
from scppl.policy import (
    EnsemblePolicy,
    MultimodalEncoder,
    MultimodalPolicy,
    PolicyActor,
    PolicyConfig,
    build_policy,
    log_prob,
    parameter_count,
    policy_spec,
)
from scppl.preprocess import as_batch, denormalize_action, normalize_action, to_tensors
from scppl.types import ACTION_HIGH, ACTION_LOW


@pytest.mark.parametrize("lidar", ["conv", "mlp"])
def test_policy_mean_is_bounded_and_batched(lidar: str) -> None:
    torch.manual_seed(0)
    net = MultimodalPolicy(PolicyConfig(lidar_encoder=lidar))
    mu = net(to_tensors(random_obs(5)))
    assert mu.shape == (5, 2) and mu.abs().max() <= 1.0
    assert 50_000 < parameter_count(net) < 1_000_000


def test_log_prob_is_negative_squared_distance() -> None:
    mu = torch.tensor([[0.1, -0.2], [0.5, 0.5]])
    a = torch.tensor([[0.4, 0.2], [0.5, -0.5]])
    expected = torch.tensor([-(0.3**2 + 0.4**2), -(1.0**2)])
    torch.testing.assert_close(log_prob(mu, a), expected)


def test_moe_gate_weights_sum_to_one_and_mix_heads() -> None:
    torch.manual_seed(1)
    net = MultimodalPolicy(PolicyConfig(num_heads=3))
    obs = to_tensors(random_obs(7))
    mus, w = net.heads(obs)
    assert mus.shape == (7, 3, 2) and w.shape == (7, 3)
    torch.testing.assert_close(w.sum(dim=1), torch.ones(7))
    assert (w > 0).all()
    torch.testing.assert_close(net(obs), (w.unsqueeze(-1) * mus).sum(1))


def test_ensemble_action_is_member_mean() -> None:
    torch.manual_seed(2)
    ens = EnsemblePolicy(PolicyConfig(), members=3)
    obs = to_tensors(random_obs(4))
    members = torch.stack([m(obs) for m in ens.members], dim=1)
    torch.testing.assert_close(ens(obs), members.mean(1))
    assert not torch.allclose(members[:, 0], members[:, 1])  # independent initialisations


def test_spec_round_trip_rebuilds_the_same_architecture() -> None:
    for net in (MultimodalPolicy(PolicyConfig(num_heads=3)), EnsemblePolicy(PolicyConfig(), 3)):
        rebuilt = build_policy(policy_spec(net))
        rebuilt.load_state_dict(net.state_dict())
        obs = to_tensors(random_obs(2))
        torch.testing.assert_close(rebuilt(obs), net(obs))


def test_actor_single_and_batched_agree_and_respect_bounds() -> None:
    torch.manual_seed(3)
    actor = PolicyActor(MultimodalPolicy(PolicyConfig()))
    batch = random_obs(3)
    acts = actor.act(batch)
    assert acts.shape == (3, 2) and acts.dtype == np.float32
    assert np.all(acts >= ACTION_LOW) and np.all(acts <= ACTION_HIGH)
    one = actor.act({k: v[1] for k, v in batch.items()})
    assert one.shape == (2,)
    np.testing.assert_allclose(one, acts[1], atol=1e-6)


def _camera_grads(net: MultimodalPolicy, obs: dict, nhwc: bool) -> tuple[torch.Tensor, list]:
    MultimodalEncoder.nhwc_training = nhwc
    try:
        net.zero_grad()
        mu = net(obs)
        mu.square().sum().backward()
    finally:
        MultimodalEncoder.nhwc_training = True
    return mu.detach(), [p.grad.clone() for p in net.encoder.camera.parameters()]


def test_channels_last_training_matches_nchw_and_leaves_inference_alone() -> None:
    torch.manual_seed(5)
    net = MultimodalPolicy(PolicyConfig())
    obs = to_tensors(random_obs(4, seed=2))
    mu_a, grads_a = _camera_grads(net, obs, nhwc=False)
    mu_b, grads_b = _camera_grads(net, obs, nhwc=True)
    torch.testing.assert_close(mu_b, mu_a, rtol=1e-5, atol=1e-6)
    for ga, gb in zip(grads_a, grads_b, strict=True):
        assert ga.abs().sum() > 0  # the comparison below is not of zeros
        torch.testing.assert_close(gb, ga, rtol=1e-4, atol=1e-6)
    # Acting never records a graph: the switch must not change a single bit of its output.
    outs = []
    for nhwc in (False, True):
        MultimodalEncoder.nhwc_training = nhwc
        try:
            with torch.inference_mode():
                outs.append(net(obs))
        finally:
            MultimodalEncoder.nhwc_training = True
    assert torch.equal(outs[0], outs[1])


def test_action_normalisation_round_trip() -> None:
    a = np.array([[-2.0, 2.0], [0.0, 0.0], [1.0, -0.5]], np.float32)
    n = normalize_action(a)
    np.testing.assert_allclose(n, [[-1, 1], [0, 0], [0.5, -0.25]])
    np.testing.assert_allclose(denormalize_action(n), a)
    np.testing.assert_allclose(denormalize_action(np.array([3.0, -3.0])), [2.0, -2.0])


def test_preprocessing_scales_inputs() -> None:
    obs = random_obs()
    obs["camera"][:] = 255
    obs["goal"][:] = [40.0, np.pi / 2]
    t = to_tensors(obs)
    assert t["camera"].shape == (1, 3, 64, 64) and torch.all(t["camera"] == 0.5)
    torch.testing.assert_close(t["goal"][0], torch.tensor([2.0, 1.0, 0.0]), atol=1e-6, rtol=0)
    ro = {k: v.copy() for k, v in obs.items()}
    for v in ro.values():
        v.setflags(write=False)
    torch.testing.assert_close(to_tensors(ro)["lidar"], t["lidar"])  # read-only input is fine


def test_preprocessing_rejects_bad_shapes() -> None:
    obs = random_obs()
    obs["lidar"] = obs["lidar"][:100]
    with pytest.raises(ValueError, match="lidar"):
        as_batch(obs)
    with pytest.raises(KeyError, match="goal"):
        as_batch({k: v for k, v in random_obs().items() if k != "goal"})
