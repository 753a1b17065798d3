"""Training loop: determinism, resume, checkpoint safety, CLI smoke tests, real-env smoke."""

from __future__ import annotations

import argparse
import csv
import json
import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from fake_env import FAST_TRAIN_ARGS, random_obs, real_env_available
from scppl import checkpoint
from scppl.algorithms import METHODS
from scppl.train import TrainConfig, Trainer, add_train_arguments, config_from_args, train

TESTS_DIR = Path(__file__).resolve().parent
REPO = TESTS_DIR.parent


def cfg(tmp_path: Path, name: str, **kw) -> TrainConfig:
    return TrainConfig(out=str(tmp_path / name), **{**FAST_TRAIN_ARGS, **kw})


def weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return checkpoint.load(run_dir, "policy")[0]


def run_steps(config: TrainConfig, steps: int) -> tuple[list[np.ndarray], list[dict]]:
    """Step a Trainer by hand, collecting executed actions and update losses."""
    trainer = Trainer(config)
    actions, losses = [], []
    real_update = trainer.algo.update
    trainer.algo.update = lambda: losses.append(real_update()) or losses[-1]
    for _ in range(steps):
        trainer.train_step()
        actions.append(trainer.episode_actions[-1] if trainer.episode_actions else None)
    return actions, losses


# -- determinism ------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["ensemble-dagger", "sc-ppl"])
def test_same_seed_gives_identical_actions_and_losses(method: str, tmp_path: Path) -> None:
    a1, l1 = run_steps(cfg(tmp_path, "a", method=method, seed=3), 120)
    a2, l2 = run_steps(cfg(tmp_path, "b", method=method, seed=3), 120)
    a3, l3 = run_steps(cfg(tmp_path, "c", method=method, seed=4), 120)
    assert len(l1) == 4 and all(l1)
    assert l1 == l2  # exact float equality
    for x, y in zip(a1, a2, strict=True):
        np.testing.assert_array_equal(x, y)
    assert l1 != l3  # a different seed really changes the run


# -- resume -----------------------------------------------------------------------------------


def _metrics(run_dir: Path) -> list[dict[str, str]]:
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    return [{k: v for k, v in r.items() if k not in ("wall_time_s", "steps_per_s")} for r in rows]


def _assert_same_run(a: Path, b: Path) -> None:
    wa, wb = weights(a), weights(b)
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    ta, ma = checkpoint.load(a, "checkpoint")
    tb, mb = checkpoint.load(b, "checkpoint")
    assert ta.keys() == tb.keys()
    for k in ta:  # optimiser moments, every buffer column, RNG states
        assert torch.equal(ta[k], tb[k]), k
    for key in ("step", "episode", "counters", "numpy_rng", "last_losses", "algo"):
        assert ma[key] == mb[key], key
    assert _metrics(a) == _metrics(b)
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert sa["machine"]["cpu"] and "torch" in sa["machine"]  # which CPU and torch trained it
    for key in (
        "total_steps",
        "expert_data_percentage",
        "interventions",
        "outcomes",
        "final_losses",
        "buffer_sizes",
        "label_error_by_horizon",
    ):
        assert sa.get(key) == sb.get(key), key


@pytest.mark.parametrize(
    ("method", "extra"),
    [
        ("ppl", {}),
        ("moe", {}),
        # a frozen reference policy, and a reference-cadence decision held across the crash
        ("sc-ppl", {"pref_objective": "dpo", "decide_every": 7}),
        ("sc-ppl", {"takeover": "lookahead", "pairs": "study", "pref_objective": "ipo"}),
    ],
)
def test_killed_run_resumed_equals_straight_run(
    method: str, extra: dict, tmp_path: Path, monkeypatch
) -> None:
    straight = train(cfg(tmp_path, "straight", method=method, steps=300, **extra))
    assert straight["completed"]
    # Crash (as a SIGKILL would) at step 250: only the step-200 checkpoint survives.
    broken = cfg(tmp_path, "resumed", method=method, steps=300, **extra)
    real_on_step = Trainer.on_step

    def on_step(self, ep, step):  # the Trainer observes every step of its episode loop
        if self.step == 250:
            raise RuntimeError("simulated crash")
        real_on_step(self, ep, step)

    monkeypatch.setattr(Trainer, "on_step", on_step)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(broken)
    monkeypatch.undo()
    assert json.loads((tmp_path / "resumed" / "checkpoint.json").read_text())["step"] == 200
    with pytest.raises(FileExistsError):
        train(broken)  # never overwrites a run silently
    resumed = train(broken, resume=True)
    assert resumed["completed"] and resumed["total_steps"] == 300
    _assert_same_run(tmp_path / "straight", tmp_path / "resumed")


def test_sigint_checkpoints_and_resume_matches(tmp_path: Path, monkeypatch) -> None:
    """Ctrl-C mid-episode stops at the step boundary; resume replays the episode exactly."""
    train(cfg(tmp_path, "straight", method="sc-ppl", steps=260))
    config = cfg(tmp_path, "interrupted", method="sc-ppl", steps=260)
    real_on_step = Trainer.on_step

    def on_step(self, ep, step):
        real_on_step(self, ep, step)
        if self.step == 170:  # mid-episode (episodes last up to 120 steps)
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(Trainer, "on_step", on_step)
    summary = train(config)
    monkeypatch.undo()
    assert summary["interrupted"] and summary["total_steps"] == 170
    assert not (tmp_path / "interrupted" / "summary.json").exists()  # "finished" marker
    meta = checkpoint.load(tmp_path / "interrupted", "checkpoint")[1]
    assert meta["step"] == 170 and meta["episode_active"]
    assert train(config, resume=True)["completed"]
    _assert_same_run(tmp_path / "straight", tmp_path / "interrupted")
    again = train(config, resume=True)  # a finished run: nothing to do
    assert again["total_steps"] == 260


def test_resume_refuses_a_changed_config(tmp_path: Path) -> None:
    train(cfg(tmp_path, "r", method="bc", steps=50))
    with pytest.raises(ValueError, match="lr"):
        train(cfg(tmp_path, "r", method="bc", steps=60, lr=1e-2), resume=True)
    assert train(cfg(tmp_path, "r", method="bc", steps=60), resume=True)["total_steps"] == 60


# -- checkpoint safety ------------------------------------------------------------------------


class _Payload:
    def __reduce__(self):
        return (os.system, (f"touch {_Payload.marker}",))


def test_loading_refuses_pickled_code(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(cfg(tmp_path, "run", method="bc", steps=30))
    marker = tmp_path / "pwned"
    _Payload.marker = str(marker)
    evil = pickle.dumps({"weights": _Payload()})
    pickle.loads(evil)  # positive control: unpickling this file does run code
    assert marker.exists()
    marker.unlink()
    for name in ("policy", "checkpoint"):
        (run / f"{name}.safetensors").write_bytes(evil)
        with pytest.raises(checkpoint.CheckpointError, match="safetensors"):
            checkpoint.load(run, name)
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.load_policy(run)
    with pytest.raises(checkpoint.CheckpointError):
        train(cfg(tmp_path, "run", method="bc", steps=40), resume=True)
    torch.save({"w": torch.zeros(2), "code": _Payload()}, run / "policy.safetensors")  # torch zip
    with pytest.raises(checkpoint.CheckpointError, match="safetensors"):
        checkpoint.load_policy(run)
    assert not marker.exists()


def test_loading_rejects_bad_metadata(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(cfg(tmp_path, "run", method="bc", steps=30))
    (run / "policy.json").write_text("not json")
    with pytest.raises(checkpoint.CheckpointError, match="JSON"):
        checkpoint.load_policy(run)
    (run / "policy.json").write_text(json.dumps({"format_version": 99}))
    with pytest.raises(checkpoint.CheckpointError, match="format_version"):
        checkpoint.load_policy(run)
    (run / "policy.json").write_text(
        json.dumps({"format_version": 1, "spec": {"kind": "single", "config": {"num_heads": 3}}})
    )  # weights of another architecture
    with pytest.raises(checkpoint.CheckpointError, match="spec"):
        checkpoint.load_policy(run)


def test_load_policy_acts_on_single_and_batched_obs(tmp_path: Path) -> None:
    train(cfg(tmp_path, "run", method="moe", steps=60))
    policy = checkpoint.load_policy(tmp_path / "run")
    one, batch = policy.act(random_obs()), policy.act(random_obs(4))
    assert one.shape == (2,) and batch.shape == (4, 2) and batch.dtype == np.float32
    assert np.all(np.abs(batch) <= 2.0)
    np.testing.assert_allclose(policy.act(random_obs(1))[0], one, atol=1e-6)
    assert policy.meta["method"] == "moe" and policy.meta["step"] == 60


@pytest.mark.parametrize("method", METHODS)
def test_proprioception_gives_every_learner_a_proprio_encoder(method: str, tmp_path: Path) -> None:
    from scppl.policy import PROPRIO_FEATURES, MultimodalEncoder

    for on in (False, True):
        trainer = Trainer(cfg(tmp_path, f"{method}-{on}", method=method, proprioception=on))
        encoders = [
            m for m in trainer.algo.learner.module.modules() if isinstance(m, MultimodalEncoder)
        ]
        assert encoders, method
        for e in encoders:
            assert (e.proprio is not None) is on, method
            if on:
                assert e.proprio[0].out_features == PROPRIO_FEATURES


def test_a_proprioception_run_trains_saves_and_loads_its_encoder(tmp_path: Path) -> None:
    train(cfg(tmp_path, "run", method="bc", steps=60, proprioception=True))
    spec = json.loads((tmp_path / "run" / "policy.json").read_text())["spec"]
    assert spec["config"]["proprio_features"] == 32
    assert json.loads((tmp_path / "run" / "config.json").read_text())["proprioception"] is True
    policy = checkpoint.load_policy(tmp_path / "run")
    assert policy.module.encoder.proprio is not None
    obs = random_obs(3)
    moved = {**obs, "proprio": obs["proprio"] + 1.0}
    assert not np.array_equal(policy.act(obs), policy.act(moved))


# -- CLI ----------------------------------------------------------------------------------------


def test_arguments_round_trip_to_config() -> None:
    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    ns = parser.parse_args(
        [
            "--method",
            "ppl",
            "--steps",
            "7",
            "--L",
            "3",
            "--beta",
            "0.5",
            "--train-terrain-seeds",
            "4",
            "5",
            "--no-progress",
            "--resume",
            "--proprioception",
        ]
    )
    c = config_from_args(ns)
    assert c.proprioception is True and TrainConfig().proprioception is False
    assert (c.method, c.steps, c.L, c.beta, c.progress) == ("ppl", 7, 3, 0.5, False)
    assert c.train_terrain_seeds == (4, 5) and ns.resume
    assert config_from_args(parser.parse_args([])) == TrainConfig()
    assert parser.parse_args(["--pref-horizon", "4"]).L == 4
    c = config_from_args(
        parser.parse_args(
            ["--pref-objective", "dpo", "--pairs", "study", "--takeover", "lookahead"]
            + ["--predict-steps", "12", "--decide-every", "4", "--pref-bias", "0.25"]
        )
    )
    assert (c.pref_objective, c.pairs, c.takeover) == ("dpo", "study", "lookahead")
    assert (c.predict_steps, c.decide_every, c.pref_bias) == (12, 4, 0.25)
    for bad in (["--pref-objective", "kto"], ["--pairs", "both"], ["--takeover", "never"]):
        with pytest.raises(SystemExit):
            parser.parse_args(bad)
    with pytest.raises(SystemExit):
        parser.parse_args(["--method", "dqn"])


def _cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS_DIR), env.get("PYTHONPATH", "")])
    return env


@pytest.mark.parametrize("method", METHODS)
def test_cli_smoke_300_steps(method: str, tmp_path: Path) -> None:
    out = tmp_path / method
    flags = (
        f"--method {method} --steps 300 --seed 1 --batch-size 32 --grad-steps 4 "
        "--update-every 50 --log-every 50 --num-threads 1 --no-progress "
        f"--env-entry-point {FAST_TRAIN_ARGS['env_entry_point']} "
        f"--expert-entry-point {FAST_TRAIN_ARGS['expert_entry_point']}"
    )
    # Through the real ``scppl train`` entry point (scppl.cli), in a fresh interpreter.
    args = [sys.executable, "-m", "scppl.cli", "train", *flags.split(), "--out", str(out)]
    proc = subprocess.run(
        args, cwd=REPO, env=_cli_env(), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "method",
        "seed",
        "total_steps",
        "expert_data_percentage",
        "interventions",
        "wall_time_s",
    ):
        assert key in summary
    assert summary["method"] == method and summary["total_steps"] == 300
    assert (summary["expert_data_percentage"] == 100.0) is (method == "bc")
    if method in ("ppl", "sc-ppl"):
        assert len(summary["label_error_by_horizon"]) == 2
    losses = [float(r["loss"]) for r in csv.DictReader((out / "metrics.csv").open()) if r["loss"]]
    assert len(losses) == 6 and losses[-1] < losses[0], losses
    assert checkpoint.load_policy(out).act(random_obs()).shape == (2,)


# -- the real simulator (once it exists) --------------------------------------------------------


@pytest.mark.skipif(not real_env_available(), reason="scppl.TerrainNavEnv / Expert not built yet")
@pytest.mark.parametrize("method", ["sc-ppl", "ensemble-dagger"])
def test_real_env_smoke(method: str, tmp_path: Path) -> None:
    config = TrainConfig(
        method=method,
        steps=40,
        out=str(tmp_path / method),
        batch_size=8,
        grad_steps=1,
        update_every=20,
        log_every=20,
        checkpoint_every=20,
        progress=False,
        num_threads=1,
    )
    summary = train(config)
    assert summary["total_steps"] == 40 and summary["completed"]
    assert checkpoint.load_policy(tmp_path / method).act(random_obs()).shape == (2,)
