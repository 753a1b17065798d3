"""The optional baselines: HG-DAgger, ThriftyDAgger and PVP (constructed cases, fake-env runs)."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

import scppl
import test_train
from fake_env import FAST_TRAIN_ARGS, FakeExpert, FakeTerrainNavEnv, random_obs
from scppl import reproduce
from scppl.algorithms import StepContext, TakeoverConfig, registry
from scppl.algorithms.hg_dagger import HGDAgger
from scppl.algorithms.pvp import ProxyValuePropagation
from scppl.algorithms.thrifty_dagger import Thresholds, ThriftyDAgger, switch_thresholds
from scppl.policy import EnsemblePolicy, MultimodalPolicy, PolicyConfig
from scppl.preprocess import normalize_action, stack, to_tensors
from scppl.studies.runs import ALL_METHODS, METHODS, RunSpec, build_config
from scppl.train import TrainConfig, Trainer, train

BASELINES = ("hg-dagger", "thrifty-dagger", "pvp")
CLASSES = {"hg-dagger": HGDAgger, "thrifty-dagger": ThriftyDAgger, "pvp": ProxyValuePropagation}


def _trainer(tmp_path: Path, method: str, **kw: Any) -> Trainer:
    out = str(tmp_path / f"{method}-{len(list(tmp_path.iterdir()))}")
    return Trainer(TrainConfig(method=method, out=out, **{**FAST_TRAIN_ARGS, **kw}))


# -- registry and reproduce ---------------------------------------------------------------------


def test_baselines_are_registered_as_optional() -> None:
    for name in BASELINES:
        spec = registry.get(name)
        assert spec.optional and spec.human_in_the_loop
    assert METHODS == ("bc", "ensemble-dagger", "moe", "ppl", "sc-ppl")
    assert ALL_METHODS == (*METHODS, *BASELINES)
    assert not any(registry.get(m).optional for m in METHODS)
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    assert parser.parse_args([]).methods == list(METHODS)
    ns = parser.parse_args(["--methods", *BASELINES])
    assert reproduce.setting_from_args(ns).methods == BASELINES
    for name in BASELINES:  # a run directory for each, through scppl train's own parser
        config, run_dir, _ = build_config(RunSpec(name, 0, 100), Path("r"))
        assert config.method == name and run_dir.name.startswith(f"{name}-s0-")


def test_every_method_has_a_colour_of_its_own_in_the_figures() -> None:
    from scppl.figures import PALETTE

    displays = [registry.get(n).display for n in registry.method_names()]
    assert all(d in PALETTE for d in displays), [d for d in displays if d not in PALETTE]
    colours = [PALETTE[d] for d in displays]
    assert len(set(colours)) == len(colours)


# -- HG-DAgger ----------------------------------------------------------------------------------


def _run_capturing_decisions(trainer: Trainer, steps: int) -> list[dict[str, Any]]:
    captured: list[dict[str, Any]] = []
    real_act = trainer.algo.act

    def act(ctx: StepContext):
        decision = real_act(ctx)
        captured.append({"obs": ctx.obs, "a_h": ctx.expert_action.copy(), "decision": decision})
        return decision

    trainer.algo.act = act
    for _ in range(steps):
        trainer.train_step()
    return captured


def test_hg_dagger_stores_exactly_the_expert_driven_steps(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, "hg-dagger", steps=150)
    captured = _run_capturing_decisions(trainer, 150)
    driven = [c for c in captured if c["decision"].expert_in_control]
    assert 0 < len(driven) < len(captured)  # both the novice and the expert drove
    demos = trainer.algo.demos
    assert len(demos) == len(driven) == trainer.c["expert_steps"]
    for row, c in enumerate(driven):
        np.testing.assert_array_equal(demos.data["action"][row], c["a_h"])
        np.testing.assert_array_equal(c["decision"].action, c["a_h"])  # the expert drove
        for key in ("camera", "lidar", "imu", "goal"):
            np.testing.assert_array_equal(demos.data[key][row], c["obs"][key])
    assert trainer.algo.stats()["buffer_sizes"] == {"D_h": len(driven)}


def test_hg_dagger_without_takeovers_has_no_data(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, "hg-dagger", steps=60)
    trainer.algo.takeover.decide = lambda *args, **kwargs: ""  # the novice never fails
    captured = _run_capturing_decisions(trainer, 60)
    assert not any(c["decision"].expert_in_control for c in captured)
    assert len(trainer.algo.demos) == 0 and trainer.algo.update() == {}
    assert trainer.c["grad_updates"] == 0 and trainer.c["expert_steps"] == 0


# -- ThriftyDAgger ------------------------------------------------------------------------------


def _stream(rng: np.random.Generator, n: int, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Log-normal novelty and a risk in (0, 1) sharing a Gaussian factor with weight ρ."""
    z = rng.standard_normal(n)
    novelty = np.exp(-6.0 + 0.8 * (rho * z + np.sqrt(1 - rho**2) * rng.standard_normal(n)))
    risk = 1.0 / (1.0 + np.exp(-(z + 0.5 * rng.standard_normal(n))))
    return novelty, risk


def _rate(novelty: np.ndarray, risk: np.ndarray, d_h: float, b_h: float) -> float:
    return float(np.mean((novelty > d_h) | (risk > b_h)))


@pytest.mark.parametrize("alpha", [0.01, 0.05, 0.1, 0.2])
@pytest.mark.parametrize("rho", [0.0, 0.6, 0.95])
def test_thrifty_thresholds_land_at_the_target_rate(alpha: float, rho: float) -> None:
    rng = np.random.default_rng(7)
    nov, risk = _stream(rng, 10_000, rho)
    d_h, b_h, b_r = switch_thresholds(nov, risk, alpha)
    assert abs(_rate(nov, risk, d_h, b_h) - alpha) <= 0.002  # in sample: to a few ties
    fresh = _stream(rng, 10_000, rho)  # new draws from the same distribution
    assert abs(_rate(*fresh, d_h, b_h) - alpha) <= 0.02
    assert b_r == pytest.approx(np.median(risk))
    if rho == 0.0 and alpha >= 0.05:  # each threshold at its own (1 − α) quantile overshoots
        naive = _rate(nov, risk, np.quantile(nov, 1 - alpha), np.quantile(risk, 1 - alpha))
        assert naive > alpha + 0.02


def test_thrifty_threshold_function_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        switch_thresholds([], [], 0.1)
    with pytest.raises(ValueError):
        switch_thresholds([1.0, 2.0], [0.5], 0.1)
    with pytest.raises(ValueError):
        switch_thresholds([1.0], [0.5], 0.0)


def _thrifty() -> ThriftyDAgger:
    return ThriftyDAgger(
        policy_config=PolicyConfig(),
        members=3,
        capacity=8,
        batch_size=2,
        grad_steps=1,
        lr=1e-3,
        rng=np.random.default_rng(0),
        device=torch.device("cpu"),
    )


def _ctx(expert_action: np.ndarray) -> StepContext:
    env = FakeTerrainNavEnv()
    obs, _ = env.reset(seed=0)
    return StepContext(obs, env.state(), expert_action, env, FakeExpert(env))


def test_thrifty_switches_on_novelty_or_risk_and_hands_back_when_familiar_and_safe() -> None:
    algo = _thrifty()
    a_h = np.array([1.0, 0.0], np.float32)
    ctx = _ctx(a_h)
    assert algo.act(ctx).reason == "untrained"  # no thresholds before the first update
    algo.reset_episode()
    algo.thresholds = Thresholds(novelty=0.1, risk=0.5, discrepancy=0.01, risk_back=0.3)
    near = normalize_action(a_h) + 0.05  # ‖a_n − a_h‖² = 0.005 < δ_r
    far = normalize_action(a_h) + 0.5
    script = iter(
        [
            (near, 0.05, 0.2),  # familiar, safe: the novice drives
            (near, 0.2, 0.4),  # novel: switch; no hand-back yet (risk 0.4 ≥ β_r)
            (near, 0.0, 0.4),  # held: familiar, but not yet safe enough to hand back
            (far, 0.0, 0.1),  # held: safe, but the novice still disagrees with the expert
            (near, 0.0, 0.1),  # held this step, hand back for the next
            (near, 0.0, 0.6),  # risky: switch
        ]
    )
    algo.assess = lambda obs: next(script)
    algo.stream.clear()
    decisions = [algo.act(ctx) for _ in range(6)]
    assert [d.reason for d in decisions] == ["", "novelty", "held", "held", "held", "risk"]
    assert [d.expert_in_control for d in decisions] == [False, True, True, True, True, True]
    assert algo.hand_backs == 1 and list(algo.stream) == [(0.05, 0.2), (0.2, 0.4), (0.0, 0.6)]


def test_thrifty_records_success_reward_and_done_from_the_executed_step(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, "thrifty-dagger", steps=400, max_episode_steps=200)
    for _ in range(400):
        trainer.train_step()
    data, n = trainer.algo.data.data, len(trainer.algo.data)
    assert n == 400
    episodes = trainer.c["episodes"]
    ends = np.cumsum([e["steps"] for e in episodes]) - 1
    np.testing.assert_array_equal(np.flatnonzero(data["done"][:n]), ends)  # every episode end
    success_rows = ends[[e["event"] == "success" for e in episodes]]
    np.testing.assert_array_equal(np.flatnonzero(data["reward"][:n]), success_rows)
    assert len(success_rows) >= 1  # the expert-heavy start reaches the goal at least once
    expert = data["expert"][:n].astype(bool)
    assert expert.sum() == trainer.c["expert_steps"] == trainer.algo.data.demo_count()
    assert not data["bootstrap"][:n][~expert].any()  # only D_h rows are resampled


def test_thrifty_features_match_the_ensemble_forward() -> None:
    algo = _thrifty()
    batch = to_tensors(random_obs(3))
    with torch.no_grad():
        feats, mus = algo.net.members(batch)
        torch.testing.assert_close(mus.mean(dim=1), algo.net.policy(batch))
    assert feats.shape == (3, 3 * 256) and isinstance(algo.policy, EnsemblePolicy)


# -- PVP ----------------------------------------------------------------------------------------


def test_pvp_proxy_labels_rank_the_expert_first_and_pull_the_actor() -> None:
    """Two actions, proxy labels only (every row starts an intervention: no TD)."""
    torch.manual_seed(0)
    algo = ProxyValuePropagation(
        policy_config=PolicyConfig(),
        takeover=TakeoverConfig(),
        capacity=16,
        batch_size=8,
        grad_steps=60,
        lr=1e-3,
        rng=np.random.default_rng(0),
        device=torch.device("cpu"),
    )
    a_h, a_n = np.array([1.5, 1.0], np.float32), np.array([-1.0, -1.5], np.float32)
    states = [random_obs(seed=s) for s in range(8)]
    for obs in states:
        algo.data.add_step(obs, a_h, a_n, intervention=True, start=True, done=True, next_obs=None)
    batch = to_tensors(stack(states))
    target = torch.from_numpy(normalize_action(a_h))

    def measure() -> tuple[torch.Tensor, torch.Tensor, float]:
        with torch.no_grad():
            f = algo.net.policy.encoder(batch)
            acts = [torch.from_numpy(normalize_action(a)).expand(8, 2) for a in (a_h, a_n)]
            q_h, q_n = (torch.stack(algo.net.critic(f, a)) for a in acts)
            gap = float(torch.linalg.norm(algo.net.policy(batch) - target, dim=1).mean())
        return q_h, q_n, gap

    _, _, gap0 = measure()
    losses = algo.update()
    q_h, q_n, gap = measure()
    assert losses["td_loss"] == 0.0 and losses["proxy_loss"] > 0
    assert bool((q_h > q_n).all())  # both critics, every state
    assert float(q_h.mean()) > 0.5 and float(q_n.mean()) < -0.5
    assert gap < gap0 - 0.1, (gap0, gap)  # the actor moved towards the expert's action
    assert algo.learner.grad_steps == 60 and algo.critic_steps == 60


def test_pvp_marks_intervention_starts_and_timeouts(tmp_path: Path) -> None:
    trainer = _trainer(tmp_path, "pvp", steps=300, max_episode_steps=60)
    for _ in range(300):
        trainer.train_step()
    data, n = trainer.algo.data.data, len(trainer.algo.data)
    inter = data["intervention"][:n].astype(bool)
    assert inter.sum() == trainer.c["expert_steps"] and 0 < inter.sum() < n
    starts = np.flatnonzero(data["start"][:n])
    assert len(starts) == trainer.c["interventions"]
    assert inter[starts].all()
    ends = np.cumsum([e["steps"] for e in trainer.c["episodes"]]) - 1
    timeouts = np.flatnonzero(data["timeout"][:n])
    events = [e["event"] for e in trainer.c["episodes"]]
    np.testing.assert_array_equal(timeouts, ends[[e == "timeout" for e in events]])
    assert len(trainer.algo.data.tails) == len(timeouts) > 0
    np.testing.assert_array_equal(data["tail"][timeouts], np.arange(len(timeouts)))
    novice = ~inter
    np.testing.assert_array_equal(data["a_behavior"][:n][novice], data["a_novice"][:n][novice])
    assert isinstance(trainer.algo.policy, MultimodalPolicy)


# -- every baseline: a short run, resume, load ---------------------------------------------------


@pytest.fixture(scope="module")
def bc_summary_keys(tmp_path_factory) -> set[str]:
    out = tmp_path_factory.mktemp("bc")
    return set(train(TrainConfig(method="bc", steps=50, out=str(out), **FAST_TRAIN_ARGS)))


@pytest.mark.parametrize("method", BASELINES)
def test_baseline_runs_resumes_bit_identically_and_loads(
    method: str, tmp_path: Path, monkeypatch, bc_summary_keys: set[str]
) -> None:
    # 300 steps straight; the same run crashed at step 250 and resumed from step 200.
    test_train.test_killed_run_resumed_equals_straight_run(method, {}, tmp_path, monkeypatch)
    run = tmp_path / "straight"
    summary = json.loads((run / "summary.json").read_text())
    assert bc_summary_keys - {"interrupted"} <= set(summary)
    assert (summary["method"], summary["seed"], summary["total_steps"]) == (method, 0, 300)
    assert 0 < summary["expert_data_percentage"] < 100 and summary["interventions"] > 0
    loss_keys = CLASSES[method].loss_keys
    assert summary["final_losses"] and set(summary["final_losses"]) <= set(loss_keys)
    assert summary["buffer_sizes"]["D_h"] == summary["expert_steps"]
    with (run / "metrics.csv").open() as fh:
        assert set(loss_keys) <= set(next(csv.reader(fh)))
    policy = scppl.load_policy(run)
    action = policy.act(random_obs())
    assert action.shape == (2,) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 2)
    assert policy.meta["method"] == method and policy.meta["step"] == 300
