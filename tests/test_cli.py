"""The ``scppl`` CLI and ``scppl reproduce`` at smoke size.

``test_reproduce_smoke_with_stand_ins`` runs the whole pipeline (train → evaluate →
tables, figures, terrain maps, recordings, cache) on the stand-in env of
``test_evaluate`` with a stand-in trainer; ``test_reproduce_quick_real`` runs
``scppl reproduce --quick`` end to end on the real simulator and learners in a
subprocess, once both exist.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scppl import cli, evaluate, reproduce, rollout
from scppl.errors import ConfigError
from scppl.heldout import HELDOUT_TERRAIN_SEEDS, EvalRoute
from scppl.studies import beta, horizon
from scppl.studies.registry import STUDIES, run_specs
from scppl.studies.runs import METHODS, RunSpec, Setting, _argv, build_config, config_hash
from test_evaluate import FakeBackend

REPO = Path(__file__).resolve().parents[1]
ROUTES = [EvalRoute(1000, 0), EvalRoute(1001, 0)]
OUTPUTS = [
    "table1.md",
    "table1.csv",
    "table2.md",
    "table2.csv",
    "fig3_success.png",
    "fig4_cte.png",
    "fig5_jitter.png",
    "fig6_radar.png",
    "results.json",
]


class GoalSeeker:
    """A stand-in 'trained policy': steers at the goal from the observation alone."""

    def __init__(self, gain: float) -> None:
        self.gain = gain

    def act(self, obs):
        dist, heading = obs["goal"]
        return np.array([0.8, np.clip(self.gain * heading, -2, 2)], np.float32)


def fake_build(spec: RunSpec, runs_dir: Path):
    argv = ["--method", spec.method, "--seed", str(spec.seed), "--steps", str(spec.steps)]
    if spec.horizon:
        argv += ["--horizon", str(spec.horizon)]
    if spec.beta is not None:
        argv += ["--beta", str(spec.beta)]
    digest = config_hash(argv)
    run_dir = runs_dir / f"{spec.label}-{digest}"
    return {"spec": spec, "out": run_dir}, run_dir, digest


class FakeTrainer:
    """Writes ``summary.json`` like ``scppl.train.train`` and counts its calls."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def __call__(self, config, resume):
        spec, out = config["spec"], Path(config["out"])
        out.mkdir(parents=True, exist_ok=True)
        self.calls.append(spec.label)
        ppl = spec.method in ("ppl", "sc-ppl")
        horizon = spec.horizon or 2
        label_err = (
            [0.0] * horizon if spec.method == "sc-ppl" else [0.1 * i for i in range(1, horizon + 1)]
        )
        summary = {
            "method": spec.method,
            "seed": spec.seed,
            "total_steps": spec.steps,
            "expert_data_percentage": 100.0 if spec.method == "bc" else 20.0,
            "interventions": 3,
            "expert_labelled_states": 7 * spec.steps if spec.method == "bc" else 123,
            "wall_time_s": 0.1,
            "label_error_by_horizon": label_err if ppl else None,
            # A stand-in loss that falls with β, so the β table has something to show.
            "final_losses": {"pref_loss": 0.7 / (1.0 + (spec.beta or 0.1))} if ppl else {},
        }
        (out / "summary.json").write_text(json.dumps(summary))
        return summary


@pytest.fixture
def fake_policies(monkeypatch):
    gains = {"bc": 0.3, "ensemble-dagger": 1.0, "moe": 1.5, "ppl": 2.0, "sc-ppl": 3.0}

    def load(run_dir):
        method = json.loads((Path(run_dir) / "summary.json").read_text())["method"]
        return GoalSeeker(gains[method])

    monkeypatch.setattr(rollout, "load_policy", load)


def _setting(tmp_path: Path, **kw) -> Setting:
    return Setting(
        out=tmp_path / "res", seeds=1, steps=50, routes=ROUTES, workers=1, max_steps=200, **kw
    )


def test_reproduce_smoke_with_stand_ins(tmp_path: Path, fake_policies):
    trainer = FakeTrainer()
    setting = _setting(tmp_path)
    result = reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    out = setting.out
    for name in OUTPUTS:
        assert (out / name).stat().st_size > 0, name
    for seed in {r.terrain_seed for r in ROUTES}:
        assert (out / f"fig2_terrain_{seed}.png").exists()
    for pattern in STUDIES["main"].files:
        assert list(out.glob(pattern)), pattern
    for method in [*METHODS, "expert", "blind"]:
        assert (out / "recordings" / f"{method}.rrd").stat().st_size > 0, method
    table1 = (out / "table1.md").read_text()
    blind = f"Blind (no perception, {result['blind']['speed']:.1f} m/s)"
    for name in ["BC", "Ensemble DAgger", "MoE", "PPL", "SC-PPL", "Expert (oracle)", blind]:
        assert f"| {name} |" in table1
        assert f"| {name} |" in (out / "table2.md").read_text()
    assert "| BC | no | 100.0 ± 0.0 | 350 ± 0 |" in table1  # expert labels from the summary
    assert "| Expert (oracle) | — | n/a | — |" in table1
    assert (
        f"| Expert (oracle) | — | n/a | — | — | 1.00 ± 0.00 | 1.00 ± 0.00 |\n| {blind} |" in table1
    )
    assert len(trainer.calls) == 5
    assert result["aggregate"]["expert"]["success"][0] == 1.0
    assert set(result["blind"]["validation"]) == {str(v) for v in rollout.BLIND_SPEEDS}
    assert len(result["blind"]["validation_routes"]) == 20  # not --quick: every one
    # paired differences of the study's five comparisons and of each learner with the blind
    # agent, per route, for both Table I metrics
    pairs = {(d["a"], d["b"], d["metric"]) for d in result["paired"]}
    assert len(pairs) == 20 and ("sc-ppl", "ppl", "success") in pairs
    assert {a for a, b, _ in pairs if b == "blind"} == set(METHODS)
    for d in result["paired"]:
        assert d["routes"] == len(ROUTES) and d["lo"] <= d["mean"] <= d["hi"]
    assert "Paired differences" in table1 and "| SC-PPL − PPL | Success rate |" in table1
    assert (out / "paired.csv").read_text().count("\n") == 21
    # the predicted rollouts are in the PPL/SC-PPL recordings only
    from scppl.viz import read_entities

    assert "/world/predicted" in read_entities(out / "recordings" / "sc-ppl.rrd")
    assert "/world/predicted" not in read_entities(out / "recordings" / "bc.rrd")

    # a rerun trains nothing and evaluates nothing new
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/eval.json")}
    reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert len(trainer.calls) == 5
    assert stamps == {p: p.stat().st_mtime_ns for p in out.glob("runs/*/eval.json")}

    # a new route set re-evaluates but does not retrain
    setting.routes = ROUTES[:1]
    reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert len(trainer.calls) == 5
    data = json.loads(next(out.glob("runs/bc-*/eval.json")).read_text())
    assert data["routes"] == [ROUTES[0].name]


def test_interrupted_run_is_resumed(tmp_path: Path, fake_policies):
    setting = _setting(tmp_path, methods=("bc",), record=False, expert_row=False, blind_row=False)
    _, run_dir, _ = fake_build(RunSpec("bc", 0, 50), setting.out / "runs")
    run_dir.mkdir(parents=True)
    (run_dir / "checkpoint.partial").write_text("x")
    seen = []

    def trainer(config, resume):
        seen.append(resume)
        return FakeTrainer()(config, resume)

    reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert seen == [True]


def test_horizon_study_outputs(tmp_path: Path, fake_policies):
    trainer = FakeTrainer()
    setting = _setting(tmp_path, study="horizon")
    result = reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    out = setting.out
    for pattern in STUDIES["horizon"].files:
        assert list(out.glob(pattern)), pattern
    rows = {(r["method"], r["L"]): r for r in result["horizon"]}
    assert set(rows) == {(m, h) for m in ("PPL", "SC-PPL") for h in horizon.HORIZONS}
    assert rows[("SC-PPL", 8)]["label_error"][0] == 0.0
    assert rows[("SC-PPL", 8)]["seeds"] == 1  # the table says how many seeds each row has
    assert "| Seeds |" in (out / "horizon.md").read_text()
    assert rows[("PPL", 8)]["label_error"][0] == pytest.approx(0.45)
    assert sorted(trainer.calls) == sorted(
        f"{m}-s0" + ("" if h == 2 else f"-L{h}")
        for m in ("ppl", "sc-ppl")
        for h in horizon.HORIZONS
    )
    # SC-PPL − PPL at every L, in success and completion, from the runs' own episodes.
    gaps = {(g["L"], g["metric"]): g for g in result["horizon_paired"]}
    assert set(gaps) == {(h, m) for h in horizon.HORIZONS for m in ("success", "route_completion")}
    success = {
        label: json.loads((out / run["dir"] / "eval.json").read_text())["summary"]["success"]
        for label, run in result["runs"].items()
    }
    for h in horizon.HORIZONS:
        suffix = "" if h == 2 else f"-L{h}"
        assert gaps[(h, "success")]["mean"] == pytest.approx(
            success[f"sc-ppl-s0{suffix}"] - success[f"ppl-s0{suffix}"]
        )
    assert "| L | A − B |" in (out / "horizon_paired.md").read_text()


def _episodes(successes: list[int]) -> list[dict]:
    return [
        {"route": f"r{j}", "success": v, "route_completion": 0.5 * v}
        for j, v in enumerate(successes)
    ]


def test_horizon_paired_gaps_by_hand() -> None:
    spec = RunSpec
    routes = ["r0", "r1", "r2", "r3"]
    episodes = {
        # L = 4: SC-PPL succeeds on every route and PPL on none, in both seeds: +1 exactly.
        spec("sc-ppl", 0, 50, horizon=4): _episodes([1, 1, 1, 1]),
        spec("sc-ppl", 1, 50, horizon=4): _episodes([1, 1, 1, 1]),
        spec("ppl", 0, 50, horizon=4): _episodes([0, 0, 0, 0]),
        # L = 2 (the default, horizon None): SC-PPL better on r0 only, worse on r1: 0 on
        # average, and an interval on both sides of 0.
        spec("sc-ppl", 0, 50): _episodes([1, 0, 1, 0]),
        spec("ppl", 0, 50): _episodes([0, 1, 1, 0]),
        # L = 8: PPL alone, so no pair.
        spec("ppl", 0, 50, horizon=8): _episodes([1, 1, 1, 1]),
    }
    gaps = {(h, d.metric): d for h, d in horizon.horizon_paired(episodes, routes)}
    assert set(gaps) == {(h, m) for h in (2, 4) for m in ("success", "route_completion")}
    four = gaps[(4, "success")]
    assert (four.mean, four.lo, four.hi) == (1.0, 1.0, 1.0)
    assert (four.seeds_a, four.seeds_b, four.verdict) == (2, 1, "sc-ppl wins")
    assert gaps[(4, "route_completion")].mean == pytest.approx(0.5)
    two = gaps[(2, "success")]
    assert two.mean == 0.0 and two.lo < 0.0 < two.hi and two.verdict == "no decision"


def test_beta_study_outputs(tmp_path: Path, fake_policies):
    trainer = FakeTrainer()
    setting = _setting(tmp_path, study="beta")
    result = reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    out = setting.out
    for pattern in STUDIES["beta"].files:
        assert list(out.glob(pattern)), pattern
    for name in ["beta.md", "beta.csv", "fig_beta.png", "results_beta.json"]:
        assert (out / name).stat().st_size > 0, name
    rows = {(r["method"], r["beta"]): r for r in result["beta"]}
    assert set(rows) == {(m, b) for m in ("PPL", "SC-PPL") for b in beta.BETAS}
    assert rows[("PPL", 10.0)]["pref_loss"][0] == pytest.approx(0.7 / 11)
    assert rows[("SC-PPL", 0.1)]["seeds"] == 1
    table = (out / "beta.md").read_text()
    assert "| SC-PPL | 10 | 1 |" in table and "Final preference loss" in table
    # β = 0.1 is the learners' default: those are the main study's runs, labelled as such.
    assert sorted(trainer.calls) == sorted(
        f"{m}-s0" + ("" if b == 0.1 else f"-b{b:g}")
        for m in ("ppl", "sc-ppl")
        for b in (0.1, 1, 10)
    )


def test_beta_specs_pass_beta_to_the_trainer(tmp_path: Path):
    pytest.importorskip("scppl.train")
    config, run_dir, _ = build_config(RunSpec("ppl", 0, 300, beta=10.0), tmp_path)
    assert config.beta == 10.0 and run_dir.name.startswith("ppl-s0-b10-")
    default, _, _ = build_config(RunSpec("ppl", 0, 300), tmp_path)
    assert default.beta == beta.DEFAULT_BETA


def test_run_specs_and_hash_are_stable():
    s = Setting(seeds=3)
    specs = run_specs(s)
    # 5 methods × 3 seeds, and BC at 2.5K/5K/10K expert steps × 3 seeds for the label curve
    assert len(specs) == 24 and len(set(specs)) == 24
    curve = [sp for sp in specs if sp.tag]
    assert sorted({sp.steps for sp in curve}) == [2500, 5000, 10000]
    assert {sp.method for sp in curve} == {"bc"} and len(curve) == 9
    # each curve point takes about the main runs' 3,200 gradient steps
    for sp in curve:
        every = dict(sp.overrides)["update_every"]
        assert abs(sp.steps / every * 8 - 3200) / 3200 < 0.1
    assert config_hash(["a", "1"]) == config_hash(["a", "1"])
    assert config_hash(["a", "1"]) != config_hash(["a", "2"])


def test_hash_follows_env_defaults(monkeypatch):
    import dataclasses

    import scppl.config

    before = config_hash(["a"])

    @dataclasses.dataclass
    class Harder(scppl.config.EnvConfig):
        difficulty: float = 0.9

    monkeypatch.setattr(scppl.config, "EnvConfig", Harder)
    assert config_hash(["a"]) != before


def test_horizon_study_splits_by_method():
    s = Setting(seeds=3, study="horizon", methods=("sc-ppl",))
    specs = run_specs(s)
    assert {spec.method for spec in specs} == {"sc-ppl"}
    assert len(specs) == 3 * len(horizon.HORIZONS)


def test_built_configs_equal_what_scppl_train_parses_from_their_argv(tmp_path: Path):
    train = pytest.importorskip("scppl.train")
    import argparse

    parser = argparse.ArgumentParser()
    train.add_train_arguments(parser)
    s = Setting(study="ablation", seeds=1)
    specs = run_specs(s) + [RunSpec("ppl", 1, 300, horizon=4, beta=1.0)]
    for spec in specs:
        config, run_dir, _ = build_config(spec, tmp_path)
        argv = _argv(spec) + ["--out", str(run_dir)]
        assert config == train.config_from_args(parser.parse_args(argv)), spec.label
    with pytest.raises(ConfigError, match="no field 'gamma'"):
        build_config(RunSpec("bc", 0, 10, overrides=(("gamma", 1),)), tmp_path)


def test_build_config_checks_split_and_hash(tmp_path: Path):
    pytest.importorskip("scppl.train")
    config, run_dir, digest = build_config(RunSpec("sc-ppl", 1, 300), tmp_path)
    assert run_dir.name == f"sc-ppl-s1-{digest}" and run_dir.parent == tmp_path
    again = build_config(RunSpec("sc-ppl", 1, 300), tmp_path / "elsewhere")
    assert again[2] == digest  # the output path is not part of the hash
    assert build_config(RunSpec("sc-ppl", 2, 300), tmp_path)[2] != digest


def test_cli_parses_every_subcommand():
    parser = cli.build_parser(with_train=False)
    ns = parser.parse_args(
        [
            "evaluate",
            "--run",
            "runs/x",
            "--episodes",
            "4",
            "--terrain-seeds",
            "5",
            "6",
            "--routes-per-seed",
            "2",
        ]
    )
    assert ns.episodes == 4 and ns.terrain_seeds == [5, 6] and ns.routes_per_seed == 2
    ns = parser.parse_args(["reproduce", "--quick", "--out", "results/quick"])
    setting = reproduce.setting_from_args(ns)
    assert setting.quick and setting.seeds == 1 and setting.steps == reproduce.QUICK_STEPS
    assert len(setting.routes) == reproduce.QUICK_ROUTES
    assert all(r.terrain_seed in HELDOUT_TERRAIN_SEEDS for r in setting.routes)
    setting = reproduce.setting_from_args(parser.parse_args(["reproduce", "--study", "horizon"]))
    assert setting.seeds == 3 and setting.steps == 20_000 and setting.study == "horizon"
    assert len(setting.routes) == 100 and {r.scale for r in setting.routes} == {"blocked"}
    setting = reproduce.setting_from_args(parser.parse_args(["reproduce"]))
    assert setting.seeds == 5 and setting.study is None and len(setting.routes) == 100
    earlier = parser.parse_args(["reproduce", "--route-scale", "study", "--out", "results/full"])
    assert reproduce.setting_from_args(earlier).route_scale == "study"  # results/full's routes
    setting = reproduce.setting_from_args(
        parser.parse_args(["reproduce", "--study", "long-routes"])
    )
    assert len(setting.routes) == 50 and setting.route_scale == "long" and setting.seeds == 3
    setting = reproduce.setting_from_args(parser.parse_args(["reproduce", "--study", "ablation"]))
    assert len(setting.routes) == 20 and setting.route_scale == "long"
    ns = parser.parse_args(["record", "--terrain-seed", "3", "--policy", "random", "--out", "e"])
    assert ns.terrain_seed == 3 and ns.route_seed == 0 and ns.policy == "random"
    with pytest.raises(SystemExit):
        parser.parse_args(["reproduce", "--study", "width"])


def test_cli_evaluate_expert_on_stand_in(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(evaluate, "Backend", FakeBackend)
    assert (
        cli.main(
            [
                "evaluate",
                "--policy",
                "expert",
                "--terrain-seeds",
                "1000",
                "1001",
                "--routes-per-seed",
                "1",
                "--workers",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads((tmp_path / "eval.json").read_text())
    assert data["num_episodes"] == 2 and data["summary"]["success"] == 1.0


def test_help_runs_without_torch():
    code = (
        "import sys, scppl.cli as c\ntry:\n    c.main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print('torch' in sys.modules)"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), *sys.path]))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout
    assert "reproduce" in out and out.strip().endswith("False")


def test_reproduce_quick_real(tmp_path: Path):
    scppl = pytest.importorskip("scppl")
    pytest.importorskip("scppl.train")
    if not hasattr(scppl, "TerrainNavEnv"):
        pytest.skip("scppl.TerrainNavEnv is not built yet")
    out = tmp_path / "quick"
    cmd = [
        sys.executable,
        "-m",
        "scppl.cli",
        "reproduce",
        "--quick",
        "--steps",
        "100",
        "--max-steps",
        "150",
        "--out",
        str(out),
    ]
    subprocess.run(cmd, check=True, cwd=tmp_path, timeout=1200)
    for name in OUTPUTS:
        assert (out / name).exists(), name
    for method in METHODS:
        assert (out / "recordings" / f"{method}.rrd").exists(), method
    assert list(out.glob("fig2_terrain_*.png"))
    paired_md = (out / "paired.md").read_text()
    assert "| SC-PPL − PPL | Success rate |" in paired_md and "Paired differences" in paired_md
    assert "| SC-PPL − Blind (no perception) | Success rate |" in paired_md
    for table in ("table1.md", "table2.md"):
        text = (out / table).read_text()
        assert "| Expert (oracle) |" in text and "| Blind (no perception, " in text, table
    blind = json.loads((out / "results.json").read_text())["blind"]
    assert blind["speed"] in rollout.BLIND_SPEEDS and len(blind["validation_routes"]) == 2
    assert all(name.startswith("t200") for name in blind["validation_routes"])  # validation
    assert "| All | 5 | 10 |" in (out / "cost.md").read_text()  # 5 runs × 2 quick routes


def test_label_efficiency_curve_runs_stay_out_of_table1(tmp_path: Path, fake_policies):
    trainer = FakeTrainer()
    setting = _setting(tmp_path, methods=("bc", "sc-ppl"), bc_curve=(20, 50, 80), record=False)
    reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    # BC at 20 expert steps joins the curve (50 is the main run itself, 80 exceeds the budget)
    assert sorted(c for c in trainer.calls if c.startswith("bc")) == ["bc-s0", "bc-s0-n20"]
    table1 = (setting.out / "table1.md").read_text()
    assert "| BC | no | 100.0 ± 0.0 | 350 ± 0 |" in table1  # the 50-step run only
    assert (setting.out / "fig_label_efficiency.png").stat().st_size > 0
    cost = (setting.out / "cost.md").read_text()  # the curve run is costed on its own row
    assert "| BC | 1 |" in cost and "| BC curve | 1 |" in cost and "| All | 3 |" in cost


def test_the_cost_table_sums_each_rows_runs_and_the_whole_study(tmp_path: Path) -> None:
    from scppl.tables import write_cost

    runs = [("bc", 3600.0, 1800.0, 100), ("bc", 1800.0, 1800.0, 100), ("ppl", 7200.0, 0.0, 50)]
    totals = write_cost(tmp_path, runs)
    assert totals == {"runs": 3, "episodes": 250, "train_s": 12600.0, "eval_s": 3600.0}
    cost = (tmp_path / "cost.md").read_text()
    assert "| BC | 2 | 200 | 1.50 | 1.00 | 2.50 |" in cost
    assert "| PPL | 1 | 50 | 2.00 | 0.00 | 2.00 |" in cost
    assert "| All | 3 | 250 | 3.50 | 1.00 | 4.50 |" in cost
    assert (tmp_path / "cost.csv").read_text().splitlines()[1] == "bc,2,200,5400.0,3600.0"
