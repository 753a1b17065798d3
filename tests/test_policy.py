"""Policy architecture, log-probability and preprocessing."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from fake_env import random_obs
from scppl.policy import (
    PROPRIO_FEATURES,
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
from scppl.preprocess import (
    PROPRIO_SCALE,
    as_batch,
    denormalize_action,
    normalize_action,
    to_tensors,
)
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


DEFAULT_KEYS = [
    *(f"encoder.camera.{i}.{p}" for i in (0, 2, 4, 6, 9) for p in ("weight", "bias")),
    *(f"encoder.lidar.0.{i}.{p}" for i in (1, 3, 5) for p in ("weight", "bias")),
    "encoder.lidar.1.weight",
    "encoder.lidar.1.bias",
    *(f"encoder.{m}.0.{p}" for m in ("imu", "goal") for p in ("weight", "bias")),
    *(f"encoder.trunk.{i}.{p}" for i in (0, 2) for p in ("weight", "bias")),
    "head.weight",
    "head.bias",
]
"""The state-dict keys of the default policy as built before proprioception existed."""
DEFAULT_PARAMETERS = 233_274
DEFAULT_WEIGHTS_SHA256 = "2773f241bde849eb"
"""First 16 hex digits of the SHA-256 of the default policy's state dict (key, then raw
float32 bytes, in order) after ``torch.manual_seed(0)``, computed with the code of the commit
before proprioception (ac238e0, torch 2.15.0): the same weights bit for bit."""


def _weights_sha256(module: torch.nn.Module) -> str:
    h = hashlib.sha256()
    for k, v in module.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def test_proprio_off_builds_the_policy_exactly_as_before() -> None:
    for cfg in (PolicyConfig(), PolicyConfig(proprio_features=0)):
        torch.manual_seed(0)
        net = MultimodalPolicy(cfg)
        assert net.encoder.proprio is None
        assert list(net.state_dict()) == DEFAULT_KEYS
        assert parameter_count(net) == DEFAULT_PARAMETERS
        assert _weights_sha256(net) == DEFAULT_WEIGHTS_SHA256
    assert not any("proprio" in name for name, _ in net.named_modules())


def test_a_spec_without_proprio_features_is_a_policy_without_proprioception() -> None:
    spec = policy_spec(MultimodalPolicy(PolicyConfig()))
    assert spec["config"]["proprio_features"] == 0
    del spec["config"]["proprio_features"]  # as in every policy.json written before it existed
    assert PolicyConfig.from_dict(spec["config"]) == PolicyConfig()
    assert build_policy(spec).encoder.proprio is None


def test_a_committed_checkpoint_still_loads_strictly() -> None:
    run = Path(__file__).resolve().parents[1] / "results/full/runs/bc-s2-n2500-ea9c206d07"
    if not (run / "policy.safetensors").is_file():
        pytest.skip("no committed run")
    from scppl.checkpoint import load_policy

    spec = json.loads((run / "policy.json").read_text())["spec"]
    assert "proprio_features" not in spec["config"]
    actor = load_policy(run)
    assert actor.module.encoder.proprio is None
    assert parameter_count(actor.module) == DEFAULT_PARAMETERS


def test_proprio_encoder_is_fused_into_the_trunk_when_on() -> None:
    torch.manual_seed(0)
    net = MultimodalPolicy(PolicyConfig(proprio_features=PROPRIO_FEATURES))
    assert PROPRIO_FEATURES == 32
    assert net.encoder.proprio is not None
    assert net.encoder.proprio[0].weight.shape == (32, 4)
    fused = 128 + 64 + 32 + 32 + 32
    assert net.encoder.trunk[0].weight.shape == (256, fused)
    # the extra parameters: the 4 → 32 layer and 32 more trunk inputs
    assert parameter_count(net) == DEFAULT_PARAMETERS + 4 * 32 + 32 + 32 * 256
    rebuilt = build_policy(json.loads(json.dumps(policy_spec(net))))
    rebuilt.load_state_dict(net.state_dict())
    with pytest.raises(ValueError, match="proprio_features"):
        MultimodalPolicy(PolicyConfig(proprio_features=-1))


@pytest.mark.parametrize("features", [0, PROPRIO_FEATURES])
def test_the_action_depends_on_proprio_exactly_when_the_encoder_is_on(features: int) -> None:
    torch.manual_seed(4)
    net = MultimodalPolicy(PolicyConfig(proprio_features=features)).eval()
    obs = random_obs(6, seed=1)
    other = {**obs, "proprio": -obs["proprio"]}
    with torch.no_grad():
        a, b = net(to_tensors(obs)), net(to_tensors(other))
    if features:
        assert (a - b).abs().max() > 1e-4
    else:
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_proprio_is_scaled_by_the_action_bounds() -> None:
    obs = random_obs()
    obs["proprio"][:] = [1.0, -4.0, 2.0, -2.0]
    np.testing.assert_array_equal(PROPRIO_SCALE, [2, 2, 2, 2])
    torch.testing.assert_close(
        to_tensors(obs)["proprio"][0], torch.tensor([0.5, -2.0, 1.0, -1.0]), rtol=0, atol=0
    )
    with pytest.raises(KeyError, match="proprio"):
        as_batch({k: v for k, v in obs.items() if k != "proprio"})
