"""Learners on constructed cases and short runs on the fake env."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
import torch

from fake_env import (
    FAST_TRAIN_ARGS,
    FakeExpert,
    FakeTerrainNavEnv,
    random_obs,
    real_env_available,
)
from scppl.algorithms import EnsembleDAgger, MixtureOfExperts, StepContext, TakeoverConfig
from scppl.algorithms.base import bc_loss, gate, preference_loss
from scppl.algorithms.intervention import PredictiveTakeover, path_progress, violation
from scppl.policy import PolicyConfig
from scppl.preprocess import denormalize_action
from scppl.train import TrainConfig, Trainer
from scppl.types import RobotState

# -- losses -----------------------------------------------------------------------------------


def test_bc_loss_matches_hand_computation() -> None:
    mu = torch.tensor([[0.1, -0.2], [0.5, 0.5]])
    a = torch.tensor([[0.4, 0.2], [0.5, -0.5]])
    # ‖μ − a‖² = 0.3² + 0.4² = 0.25 and 0² + 1² = 1  →  mean 0.625
    assert bc_loss(mu, a).item() == pytest.approx(0.625, abs=1e-7)


def test_preference_loss_matches_hand_computation() -> None:
    mu = torch.tensor([[0.0, 0.0], [0.2, 0.2]])
    a_pos = torch.tensor([[0.5, 0.0], [1.0, 1.0]])
    a_neg = torch.tensor([[1.0, 0.0], [0.2, 0.2]])
    # sample 1: log π⁺ = −0.25, log π⁻ = −1    → −log σ(0.1 · 0.75)  = log(1 + e^−0.075) = 0.656351
    # sample 2: log π⁺ = −1.28, log π⁻ = 0     → −log σ(0.1 · −1.28) = log(1 + e^0.128)  = 0.759191
    expected = (math.log1p(math.exp(-0.075)) + math.log1p(math.exp(0.128))) / 2
    assert expected == pytest.approx(0.707771, abs=1e-6)
    assert preference_loss(mu, a_pos, a_neg, beta=0.1).item() == pytest.approx(expected, abs=1e-6)


# -- Ensemble DAgger / MoE gating -------------------------------------------------------------

E = np.array([0.5, 0.0])  # the expert's action, normalised (env: v = 1 m/s, ω = 0)


@pytest.mark.parametrize(
    ("offsets", "weights", "ok"),
    [
        ([[0.1, 0]] * 3, [1 / 3] * 3, True),
        ([[0.2 - 1e-4, 0]] * 3, [1 / 3] * 3, True),  # just inside τ
        ([[0.2 + 1e-4, 0]] * 3, [1 / 3] * 3, False),  # just beyond τ
        ([[-0.06, 0], [0, 0], [0.06, 0]], [1 / 3] * 3, True),  # spread 0.049 ≤ χ
        ([[-0.062, 0], [0, 0], [0.062, 0]], [1 / 3] * 3, False),  # spread 0.0506 > χ
        ([[0.3, 0], [0, 0], [0, 0]], [0.02, 0.49, 0.49], True),  # a low gate weight mutes a head
        ([[0.3, 0], [0, 0], [0, 0]], [0.8, 0.1, 0.1], False),
    ],
)
def test_gate_rule_on_constructed_heads(offsets, weights, ok) -> None:
    heads = E + np.array(offsets)
    assert gate(heads, np.array(weights), E, tau=0.2, chi=0.05)[0] is ok


def _ctx(expert_action: np.ndarray) -> StepContext:
    env = FakeTerrainNavEnv()
    obs, _ = env.reset(seed=0)
    return StepContext(obs, env.state(), expert_action, env, FakeExpert(env))


@pytest.mark.parametrize("cls", [EnsembleDAgger, MixtureOfExperts])
@pytest.mark.parametrize(
    ("offsets", "reason"),
    [
        ([[0.1, 0.0]] * 3, ""),
        ([[0.3, 0.0]] * 3, "tau"),
        ([[-0.1, 0], [0, 0], [0.1, 0]], "chi"),
        ([[0.2, 0], [0.3, 0], [0.4, 0]], "tau+chi"),
    ],
)
def test_gated_learners_hand_over_exactly_when_bounds_are_exceeded(cls, offsets, reason) -> None:
    kw = {"members": 3} if cls is EnsembleDAgger else {"heads": 3}
    algo = cls(
        policy_config=PolicyConfig(),
        tau=0.2,
        chi=0.05,
        capacity=4,
        batch_size=2,
        grad_steps=1,
        lr=1e-3,
        rng=np.random.default_rng(0),
        device=torch.device("cpu"),
        **kw,
    )
    heads = torch.tensor(E + np.array(offsets), dtype=torch.float32)[None]
    weights = torch.full((1, 3), 1 / 3)
    algo.learner.module.heads = lambda obs: (heads, weights)
    decision = algo.act(_ctx(denormalize_action(E)))
    assert decision.expert_in_control is bool(reason)
    assert decision.reason == reason
    novice = denormalize_action(E + np.mean(offsets, axis=0))
    np.testing.assert_allclose(decision.novice_action, novice, atol=1e-6)
    np.testing.assert_allclose(
        decision.action, denormalize_action(E) if reason else novice, atol=1e-6
    )


# -- the predictive takeover rule -------------------------------------------------------------


def _state(roll: float = 0.0, pitch: float = 0.0) -> RobotState:
    z = np.zeros(3)
    return RobotState(
        z, np.array([0, 0, 0, 1.0]), np.array([roll, pitch, 0.0]), z, z, np.zeros(4), 0, 0
    )


class _Corridor:
    """Expert stub whose cross-track error is the distance from the origin."""

    path = np.zeros((1, 3))

    def cross_track_error(self, xyz: np.ndarray) -> float:
        return float(np.linalg.norm(np.asarray(xyz)[:2]))


def test_violation_reasons() -> None:
    cfg = TakeoverConfig(max_tilt_deg=30.0, corridor_m=1.0)
    ok = _Corridor()
    assert violation(_state(), "running", ok, cfg) == ""
    assert violation(_state(roll=math.radians(31)), "running", ok, cfg) == "tilt"
    assert violation(_state(pitch=-math.radians(31)), "running", ok, cfg) == "tilt"
    assert violation(_state(roll=math.radians(29)), "running", ok, cfg) == ""
    assert violation(_state(), "rollover", ok, cfg) == "rollover"
    assert violation(_state(), "stuck", ok, cfg) == "stuck"
    far = RobotState(np.array([1.5, 0, 0]), *list(vars(_state()).values())[1:])
    assert violation(far, "running", ok, cfg) == "corridor"


def test_takeover_predicts_drift_and_leaves_the_world_unchanged() -> None:
    env, twin = FakeTerrainNavEnv(), FakeTerrainNavEnv()
    env.reset(seed=3)
    twin.reset(seed=3)
    cfg = TakeoverConfig(lookahead=5, corridor_m=0.3, latch_steps=3, min_progress_mps=0.0)
    rule = PredictiveTakeover(cfg)
    before = env.state()
    fast = np.array([2.0, 0.0], np.float32)
    assert rule.predict_failure(env, _Corridor(), fast, lambda obs: fast) == "corridor"
    assert 1 <= env.step_calls < 5  # stops at the first violation
    n = env.step_calls
    still = np.zeros(2, np.float32)
    assert rule.predict_failure(env, _Corridor(), still, lambda obs: still) == ""
    assert env.step_calls - n == 5  # the novice really was rolled forward H steps
    np.testing.assert_array_equal(env.state().position, before.position)
    a, b = env.step(fast), twin.step(fast)  # stepping after the look-ahead replays exactly
    for k in a[0]:
        np.testing.assert_array_equal(a[0][k], b[0][k])


def test_takeover_flags_a_stalled_novice() -> None:
    env = FakeTerrainNavEnv()
    env.reset(seed=0)
    expert = FakeExpert(env)
    rule = PredictiveTakeover(TakeoverConfig(lookahead=5, min_progress_mps=0.1))
    still = np.zeros(2, np.float32)
    assert rule.predict_failure(env, expert, still, lambda obs: still) == "stall"
    assert rule.predict_failure(env, expert, -still - 1, lambda obs: -still - 1) != ""  # reversing
    follow = lambda obs: expert.act(env.state())  # noqa: E731 - the expert itself progresses
    assert rule.predict_failure(env, expert, follow(None), follow) == ""


def test_path_progress_is_arc_length_along_the_path() -> None:
    path = np.array([[0.0, 0, 0], [2, 0, 0], [2, 2, 0]])
    assert path_progress(path, np.array([0.5, 0.3, 0]), np.array([1.5, -0.2, 0])) == 1.0
    assert path_progress(path, np.array([1.5, 0, 0]), np.array([2.1, 1.0, 0])) == 1.5
    assert path_progress(path, np.array([2.0, 1.0, 0]), np.array([1.0, 0.0, 0])) == -2.0


def test_takeover_latches_then_rechecks() -> None:
    env = FakeTerrainNavEnv()
    env.reset(seed=0)
    rule = PredictiveTakeover(TakeoverConfig(lookahead=3, corridor_m=0.1, latch_steps=3))
    fast = np.array([2.0, 0.0], np.float32)
    reasons = [rule.decide(env, _Corridor(), fast, lambda obs: fast) for _ in range(4)]
    assert reasons == ["corridor", "latched", "latched", "corridor"]
    rule.reset()
    assert rule.latch_left == 0


# -- PPL / SC-PPL labels on a short run ---------------------------------------------------------


def run_capturing(
    method: str, tmp_path, steps: int = 150, **kw: Any
) -> tuple[Trainer, list[dict[str, Any]]]:
    """Run ``method`` on the fake env, capturing every record() call and its predictions."""
    out = str(tmp_path / f"{method}-{len(list(tmp_path.iterdir()))}")
    cfg = TrainConfig(method=method, steps=steps, out=out, **{**FAST_TRAIN_ARGS, **kw})
    trainer = Trainer(cfg)
    algo, captured = trainer.algo, []
    real_record = algo.record

    def record(ctx: StepContext, decision) -> None:
        preds: list = []
        real_predict = ctx.sim.predict
        ctx.sim.predict = lambda a, h: (
            preds.append((np.array(a), real_predict(a, h))) or preds[-1][1]
        )
        n0 = len(algo.prefs)
        try:
            real_record(ctx, decision)
        finally:
            del ctx.sim.predict
        novice_now = denormalize_action(algo.learner.mean_action(ctx.obs))
        captured.append(
            {
                "a_h": ctx.expert_action.copy(),
                "decision": decision,
                "preds": preds,
                "rows": range(n0, len(algo.prefs)),
                "novice_now": novice_now,
                "expert": ctx.expert,
                "obs": ctx.obs,
                "state": ctx.state,
            }
        )

    algo.record = record
    for _ in range(steps):
        trainer.train_step()
    return trainer, captured


@pytest.mark.parametrize("method", ["ppl", "sc-ppl"])
def test_study_pairs_carry_the_right_labels(method: str, tmp_path) -> None:
    trainer, captured = run_capturing(method, tmp_path, pairs="study")
    algo = trainer.algo
    takeovers = [c for c in captured if c["decision"].expert_in_control]
    assert len(takeovers) >= 5 and len(algo.prefs) == 2 * len(takeovers)
    assert len(algo.demos) == len(takeovers)
    data = algo.prefs.data
    for c in captured:
        if not c["decision"].expert_in_control:
            assert not c["rows"] and not c["preds"]
            continue
        a_n = c["decision"].novice_action
        np.testing.assert_array_equal(a_n, c["novice_now"])  # a_n is the novice's action at s
        [(predicted_with, future)] = c["preds"]
        np.testing.assert_array_equal(predicted_with, a_n)  # predicted holding a_n
        assert len(c["rows"]) == len(future) == 2
        for i, (row, (obs_i, state_i)) in enumerate(zip(c["rows"], future, strict=True), start=1):
            assert data["horizon"][row] == i
            np.testing.assert_array_equal(data["a_neg"][row], a_n)
            np.testing.assert_array_equal(data["camera"][row], obs_i["camera"])
            expected = c["a_h"] if method == "ppl" else c["expert"].act(state_i)
            np.testing.assert_array_equal(data["a_pos"][row], expected)
            np.testing.assert_array_equal(algo.demos.data["action"][data["anchor"][row]], c["a_h"])


@pytest.mark.parametrize("method", ["ppl", "sc-ppl"])
def test_reference_pairs_put_the_negative_one_predicted_step_later(method: str, tmp_path) -> None:
    trainer, captured = run_capturing(method, tmp_path, pairs="reference")
    algo = trainer.algo
    takeovers = [c for c in captured if c["decision"].expert_in_control]
    assert len(takeovers) >= 5 and len(algo.prefs) == 2 * len(takeovers)
    data = algo.prefs.data
    for c in takeovers:
        a_n = c["decision"].novice_action
        [(predicted_with, future)] = c["preds"]
        np.testing.assert_array_equal(predicted_with, a_n)
        states = [(c["obs"], c["state"]), *future]  # s̃_0 = s, s̃_1, s̃_2
        assert len(c["rows"]) == 2
        for k, row in enumerate(c["rows"]):
            pos_obs, pos_state = states[k]
            neg_obs = states[k + 1][0]
            assert data["horizon"][row] == k + 1
            for key in ("camera", "lidar", "goal"):  # positive at s̃_k, negative at s̃_k+1
                np.testing.assert_array_equal(data[key][row], pos_obs[key])
                np.testing.assert_array_equal(data["neg_" + key][row], neg_obs[key])
            np.testing.assert_array_equal(data["a_neg"][row], a_n)
            if k == 0 or method == "ppl":  # the first positive is the current state with a_h
                np.testing.assert_array_equal(data["a_pos"][row], c["a_h"])
            else:  # SC-PPL: π_h at the positive's own predicted state
                np.testing.assert_array_equal(data["a_pos"][row], c["expert"].act(pos_state))


def test_label_error_is_zero_for_sc_ppl_and_positive_for_ppl(tmp_path) -> None:
    sc = run_capturing("sc-ppl", tmp_path, pairs="study")[0].algo.label_error_by_horizon()
    ppl = run_capturing("ppl", tmp_path, pairs="study")[0].algo.label_error_by_horizon()
    assert sc == [0.0, 0.0]
    assert all(e is not None and e > 1e-3 for e in ppl)
    assert ppl[1] > ppl[0]  # labels degrade with the horizon index
    # reference pairs: the first positive is the takeover state itself, labelled exactly
    ref = run_capturing("ppl", tmp_path, pairs="reference")[0].algo.label_error_by_horizon()
    assert ref[0] == 0.0 and ref[1] is not None and ref[1] > 1e-3


def test_ensemble_dagger_expert_labels_every_state(tmp_path) -> None:
    trainer, _ = run_capturing_plain("ensemble-dagger", tmp_path, steps=60)
    assert len(trainer.algo.data) == 60  # one label per visited state ...
    assert trainer.c["expert_steps"] < 60  # ... including those the novice drove


def run_capturing_plain(method: str, tmp_path, steps: int) -> tuple[Trainer, None]:
    cfg = TrainConfig(method=method, steps=steps, out=str(tmp_path / method), **FAST_TRAIN_ARGS)
    trainer = Trainer(cfg)
    for _ in range(steps):
        trainer.train_step()
    return trainer, None


def test_random_obs_fixture_matches_env_shapes() -> None:
    env = FakeTerrainNavEnv()
    obs, _ = env.reset(seed=0)
    assert all(obs[k].shape == v.shape and obs[k].dtype == v.dtype for k, v in random_obs().items())


# -- forecast reuse is an exact optimisation ----------------------------------------------------


def _decisions(config: TrainConfig, steps: int, reuse: bool) -> tuple[Trainer, list[str]]:
    trainer = Trainer(config)
    rule = trainer.algo.takeover
    rule.config = dataclasses.replace(rule.config, reuse_forecast=reuse)
    reasons: list[str] = []
    real_act = trainer.algo.act
    trainer.algo.act = lambda ctx: reasons.append((d := real_act(ctx)).reason) or d
    for _ in range(steps):
        trainer.train_step()
    return trainer, reasons


@pytest.mark.parametrize("real", [False, True])
def test_reusing_the_forecast_changes_no_decision(real: bool, tmp_path) -> None:
    if real and not real_env_available():
        pytest.skip("scppl.TerrainNavEnv / Expert not built yet")
    kw = dict(FAST_TRAIN_ARGS) if not real else {"progress": False, "num_threads": 1}
    kw.update(batch_size=8, grad_steps=1, update_every=40, takeover="lookahead")
    steps = 120 if real else 240
    runs = {}
    for reuse in (True, False):
        cfg = TrainConfig(method="sc-ppl", steps=steps, out=str(tmp_path / str(reuse)), **kw)
        runs[reuse] = _decisions(cfg, steps, reuse)
    (fast, fast_reasons), (slow, slow_reasons) = runs[True], runs[False]
    assert fast_reasons == slow_reasons
    assert "" in fast_reasons and any(fast_reasons)  # both novice and expert steps occurred
    assert fast.algo.takeover.rollouts["slid"] > 0 and slow.algo.takeover.rollouts["slid"] == 0
    for k, v in fast.algo.prefs.data.items():
        np.testing.assert_array_equal(
            v[: len(fast.algo.prefs)], slow.algo.prefs.data[k][: len(slow.algo.prefs)]
        )
    for a, b in zip(fast.algo.policy.parameters(), slow.algo.policy.parameters(), strict=True):
        assert torch.equal(a, b)


# -- the reference takeover cadence -------------------------------------------------------------


def test_reference_rule_decides_every_k_steps_and_holds_the_decision() -> None:
    env = FakeTerrainNavEnv()
    env.reset(seed=0)
    cfg = TakeoverConfig(rule="reference", predict_steps=20, decide_every=10)
    rule = PredictiveTakeover(cfg)
    outcomes = iter(["", "stall", "", "corridor"])
    calls: list[int] = []
    reasons: list[str] = []

    def scripted(*args, **kwargs) -> str:
        calls.append(len(reasons))  # the episode step being decided
        return next(outcomes)

    rule.predict_failure = scripted
    still = np.zeros(2, np.float32)
    for _ in range(40):
        reasons.append(rule.decide(env, FakeExpert(env), still, lambda obs: still))
    assert calls == [0, 10, 20, 30]  # predictions only at multiples of decide_every
    assert reasons[:10] == [""] * 10  # a novice decision is held too
    assert reasons[10:20] == ["stall"] + ["latched"] * 9
    assert reasons[20:30] == [""] * 10
    assert reasons[30:40] == ["corridor"] + ["latched"] * 9
    rule.reset()
    assert rule.latch_left == rule.hold_left == 0


class _FailsAtCall:
    """Expert stub: the ``n``-th cross-track query (the n-th predicted step) is off the path."""

    path = np.array([[x, 0.0, 0.0] for x in range(-50, 51)], np.float64)

    def __init__(self, n: int) -> None:
        self.n, self.calls = n, 0

    def cross_track_error(self, xyz: np.ndarray) -> float:
        self.calls += 1
        return 10.0 if self.calls == self.n else 0.0


@pytest.mark.parametrize(("predict_steps", "fires"), [(20, True), (15, True), (14, False)])
def test_reference_rule_sees_a_failure_at_step_15_of_20(predict_steps: int, fires: bool) -> None:
    env = FakeTerrainNavEnv()
    env.reset(seed=0)
    cfg = TakeoverConfig(
        rule="reference", predict_steps=predict_steps, decide_every=10, min_progress_mps=0.0
    )
    rule = PredictiveTakeover(cfg)
    slow = np.array([0.3, 0.0], np.float32)
    reason = rule.decide(env, _FailsAtCall(15), slow, lambda obs: slow)
    assert reason == ("corridor" if fires else "")
    assert env.state().step == 0  # the world is where it was


def test_stall_floor_scales_with_the_prediction_length() -> None:
    env = FakeTerrainNavEnv()
    env.reset(seed=0)
    expert = FakeExpert(env)
    crawl = np.array([0.06, 0.0], np.float32)  # ≈ 0.05 m/s, under the 0.1 m/s floor
    for rule in ("lookahead", "reference"):
        cfg = TakeoverConfig(rule=rule, lookahead=5, predict_steps=20, min_progress_mps=0.1)
        assert PredictiveTakeover(cfg).predict_failure(env, expert, crawl, lambda o: crawl) == (
            "stall"
        )
        cfg = dataclasses.replace(cfg, min_progress_mps=0.01)
        assert PredictiveTakeover(cfg).predict_failure(env, expert, crawl, lambda o: crawl) == ""
