"""Preallocated buffers: dtypes, batched sampling, bootstrap resamples, state round trip."""

from __future__ import annotations

import numpy as np
import pytest

from fake_env import random_obs
from scppl.buffers import DemoBuffer, PreferenceBuffer


def filled_demo(n: int, **kw) -> DemoBuffer:
    buf = DemoBuffer(capacity=n, **kw)
    rng = np.random.default_rng(0)
    for i in range(n):
        buf.add_demo(random_obs(seed=i), np.array([i, -i], np.float32) / n, rng)
    return buf


def test_storage_is_preallocated_and_raw() -> None:
    buf = DemoBuffer(capacity=10)
    assert buf.data["camera"].shape == (10, 3, 64, 64) and buf.data["camera"].dtype == np.uint8
    obs = random_obs(seed=5)
    assert buf.add_demo(obs, np.array([0.5, -1.0])) == 0
    np.testing.assert_array_equal(buf.data["camera"][0], obs["camera"])
    assert len(buf) == 1


def test_full_buffer_raises() -> None:
    buf = filled_demo(3)
    with pytest.raises(OverflowError):
        buf.add_demo(random_obs(), np.zeros(2))


def test_batched_sampling_is_seeded() -> None:
    buf = filled_demo(20)
    a = buf.sample(8, np.random.default_rng(1))
    b = buf.sample(8, np.random.default_rng(1))
    assert a["camera"].shape == (8, 3, 64, 64) and a["camera"].dtype == np.uint8
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    with pytest.raises(ValueError):
        DemoBuffer(capacity=2).sample(1, np.random.default_rng())


def test_bootstrap_member_sees_only_its_resample() -> None:
    buf = filled_demo(30, bootstrap_members=3)
    w = buf.data["bootstrap"][:30]
    assert w.shape == (30, 3) and (w == 0).any() and (w > 1).any()  # Poisson(1) multiplicities
    rng = np.random.default_rng(2)
    for k in range(3):
        acts = buf.sample_member(k, 400, rng)["action"][:, 0]
        idx = np.rint(acts * 30).astype(int)
        assert set(idx) <= set(np.flatnonzero(w[:, k]))


def test_state_round_trip() -> None:
    buf = filled_demo(6, bootstrap_members=2)
    clone = DemoBuffer(capacity=10, bootstrap_members=2)
    clone.load_state_dict(buf.state_dict("D."), "D.")
    assert len(clone) == 6
    for k in buf.data:
        np.testing.assert_array_equal(clone.data[k][:6], buf.data[k][:6])
    with pytest.raises(ValueError, match="capacity"):
        DemoBuffer(capacity=4, bootstrap_members=2).load_state_dict(buf.state_dict("D."), "D.")


def test_a_checkpoint_from_before_proprio_loads_it_as_zeros() -> None:
    buf = filled_demo(5)
    assert buf.data["proprio"].shape == (5, 4) and buf.data["proprio"].any()
    old = {k: v for k, v in buf.state_dict("D_h.").items() if k != "D_h.proprio"}
    clone = DemoBuffer(capacity=8)
    clone.data["proprio"][:] = 7.0
    clone.load_state_dict(old, "D_h.")
    assert len(clone) == 5
    np.testing.assert_array_equal(clone.data["proprio"][:5], np.zeros((5, 4)))
    for k in buf.data:
        if k != "proprio":
            np.testing.assert_array_equal(clone.data[k][:5], buf.data[k][:5])
    with pytest.raises(KeyError, match="imu"):  # any other missing column is still an error
        DemoBuffer(capacity=8).load_state_dict(
            {k: v for k, v in old.items() if k != "D_h.imu"}, "D_h."
        )


def test_preference_buffer_keeps_horizon_index() -> None:
    buf = PreferenceBuffer(capacity=4)
    for i in (1, 2):
        buf.add_pair(
            random_obs(seed=i), np.ones(2), -np.ones(2), horizon=i, anchor=7, label_error=0.25 * i
        )
    batch = buf.get(np.arange(2))
    np.testing.assert_array_equal(batch["horizon"], [1, 2])
    np.testing.assert_array_equal(batch["anchor"], [7, 7])
    np.testing.assert_allclose(batch["label_error"], [0.25, 0.5])
