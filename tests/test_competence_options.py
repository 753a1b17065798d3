"""The learner-competence options (issue #32): random-shift augmentation and DART."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fake_env import FAST_TRAIN_ARGS, random_obs
from scppl.algorithms.base import Learner, learner_kwargs
from scppl.augment import random_shift, shift
from scppl.errors import ConfigError
from scppl.policy import MultimodalPolicy, PolicyConfig
from scppl.preprocess import to_tensors
from scppl.train import TrainConfig, Trainer
from scppl.types import ACTION_HIGH, ACTION_LOW


def _image() -> torch.Tensor:
    """One 1-channel 3×3 image with distinct values 0…8 (row-major)."""
    return torch.arange(9, dtype=torch.float32).reshape(1, 1, 3, 3)


def test_shift_by_pad_is_the_identity() -> None:
    x = _image()
    assert torch.equal(shift(x, 2, np.array([2]), np.array([2])), x)


def test_shift_moves_the_image_and_replicates_its_border() -> None:
    x = _image()
    # dx = 0 with pad 1: the crop starts one column left of the image, so the view moves
    # right by one and the first column repeats (replicate padding)
    right = shift(x, 1, np.array([0]), np.array([1]))[0, 0]
    assert right.tolist() == [[0, 0, 1], [3, 3, 4], [6, 6, 7]]
    # dy = 2 with pad 1: one row down in the source, the last row repeats
    up = shift(x, 1, np.array([1]), np.array([2]))[0, 0]
    assert up.tolist() == [[3, 4, 5], [6, 7, 8], [6, 7, 8]]


def test_shift_offsets_are_per_sample() -> None:
    x = torch.cat([_image(), _image() + 10])
    out = shift(x, 1, np.array([1, 2]), np.array([1, 1]))
    assert torch.equal(out[0], x[0])  # no shift
    assert out[1, 0].tolist() == [[11, 12, 12], [14, 15, 15], [17, 18, 18]]


def test_zero_pad_draws_nothing() -> None:
    x, rng = _image(), np.random.default_rng(3)
    before = rng.bit_generator.state
    assert random_shift(x, 0, rng) is x
    assert rng.bit_generator.state == before


def test_learner_inputs_shift_only_the_camera() -> None:
    torch.manual_seed(0)
    batch = random_obs(batch=5, seed=1)
    learner = Learner(MultimodalPolicy(PolicyConfig()), lr=1e-3, device=torch.device("cpu"))
    learner.image_shift = 4
    got = learner.inputs(batch, np.random.default_rng(7))
    plain = to_tensors(batch)
    dx, dy = np.random.default_rng(7).integers(0, 9, size=(2, 5))
    assert torch.equal(got["camera"], shift(plain["camera"], 4, dx, dy))
    assert not torch.equal(got["camera"], plain["camera"])
    for key in ("lidar", "imu", "goal"):
        assert torch.equal(got[key], plain[key])


@pytest.mark.parametrize(
    ("field", "value"), [("image_shift", -1), ("image_shift", 17), ("dart_noise", -0.1)]
)
def test_out_of_range_options_are_refused_by_name(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        TrainConfig(method="bc", **{field: value})


def _bc_steps(tmp_path, dart_noise: float, steps: int = 200):
    """Run BC on the fake env; return (executed actions, expert actions, stored labels)."""
    cfg = TrainConfig(
        method="bc",
        steps=steps,
        out=str(tmp_path / f"bc-{dart_noise}"),
        dart_noise=dart_noise,
        **FAST_TRAIN_ARGS,
    )
    trainer = Trainer(cfg)
    algo, executed, expert = trainer.algo, [], []
    real_act = algo.act

    def act(ctx):
        decision = real_act(ctx)
        executed.append(np.array(decision.action))
        expert.append(np.array(ctx.expert_action))
        return decision

    algo.act = act
    for _ in range(steps):
        trainer.train_step()
    labels = algo.demos.data["action"][: len(algo.demos)]
    return np.array(executed), np.array(expert), labels


def test_dart_drives_noisily_but_labels_the_clean_expert_action(tmp_path) -> None:
    executed, expert, labels = _bc_steps(tmp_path, dart_noise=0.3)
    np.testing.assert_array_equal(labels, expert)  # the label is the expert's own action
    noise = executed - expert
    inside = np.all((executed > ACTION_LOW + 1e-6) & (executed < ACTION_HIGH - 1e-6), axis=1)
    assert inside.mean() > 0.9
    n = noise[inside]
    # 2 × ~190 draws of N(0, 0.3²): the sample std lies within ±15 % of 0.3 (≈ 4 sigma)
    assert np.all(np.abs(n.std(axis=0) - 0.3) < 0.045)
    assert np.all(np.abs(n.mean(axis=0)) < 0.3 * 4 / np.sqrt(len(n)))


def test_plain_bc_executes_the_expert_action(tmp_path) -> None:
    executed, expert, labels = _bc_steps(tmp_path, dart_noise=0.0, steps=60)
    np.testing.assert_array_equal(executed, expert)
    np.testing.assert_array_equal(labels, expert)


def test_an_odometry_only_policy_ignores_the_previous_action() -> None:
    torch.manual_seed(4)
    net = MultimodalPolicy(PolicyConfig(proprio_features=32, proprio_inputs=2)).eval()
    obs = random_obs(6, seed=1)
    action_only = {**obs, "proprio": obs["proprio"] * np.array([1, 1, -1, -1], np.float32)}
    odometry = {**obs, "proprio": obs["proprio"] * np.array([-1, -1, 1, 1], np.float32)}
    with torch.no_grad():
        a, b, c = (net(to_tensors(o)) for o in (obs, action_only, odometry))
    torch.testing.assert_close(a, b, rtol=0, atol=0)  # the previous action is not read
    assert (a - c).abs().max() > 1e-4  # the odometry is
    with pytest.raises(ValueError, match="proprio_inputs"):
        MultimodalPolicy(PolicyConfig(proprio_features=32, proprio_inputs=3))


def test_no_previous_action_reaches_the_policy_and_needs_proprioception() -> None:
    config = TrainConfig(method="bc", proprioception=True, previous_action=False)
    policy = learner_kwargs(config, np.random.default_rng(0))["policy_config"]
    assert (policy.proprio_features, policy.proprio_inputs) == (32, 2)
    with pytest.raises(ConfigError, match="previous_action"):
        TrainConfig(method="bc", previous_action=False)
