"""``scppl reproduce --study competence`` (issue #32), with stand-in training."""

from __future__ import annotations

from pathlib import Path

import pytest

from scppl import heldout, reproduce
from scppl.studies import competence
from scppl.studies.ablation import row_label
from scppl.studies.registry import run_specs
from scppl.studies.runs import Setting, _argv, build_config
from test_cli import FakeTrainer, fake_build, fake_policies  # noqa: F401 - fixture
from test_evaluate import FakeBackend


def test_every_row_builds_a_config_its_override_reaches(tmp_path: Path) -> None:
    train = pytest.importorskip("scppl.train")
    setting = Setting(study="competence", seeds=3, routes=competence.routes(None))
    assert all(r.scale == "blocked" for r in setting.routes)  # the new benchmark's
    assert {r.terrain_seed for r in setting.routes} <= set(heldout.VALIDATION_TERRAIN_SEEDS)
    specs = run_specs(setting)
    assert len(specs) == 3 * len(competence.ROWS)  # three seeds of every row
    assert [s.seed for s in specs] == sorted(s.seed for s in specs)  # seed-major
    for spec in specs:
        config, _, _ = build_config(spec, tmp_path)
        assert isinstance(config, train.TrainConfig)
        for name, value in spec.overrides:
            assert getattr(config, name) == value, (spec.label, name)


def test_sequence_and_switch_overrides_are_written_as_the_cli_takes_them() -> None:
    setting = Setting(study="competence", seeds=1, routes=competence.routes(None))
    specs = {s.tag: s for s in run_specs(setting) if s.method == "bc"}
    argv = _argv(specs["terrains64"])
    i = argv.index("--train-terrain-seeds")
    assert argv[i + 1 : i + 65] == [str(t) for t in range(64)]
    assert "--proprioception" in _argv(specs["proprio"])


def test_each_row_is_compared_with_the_right_reference() -> None:
    labels = {row_label(r): competence.reference_label(r) for r in competence.ROWS}
    assert labels["bc/centre"] == competence.BLIND
    assert labels["sc-ppl/centre"] == labels["ppl/centre"] == "bc/centre"
    assert labels["bc/dart"] == labels["bc/budget16k"] == "bc/centre"
    assert labels["sc-ppl/hold20"] == labels["sc-ppl/proprio"] == "sc-ppl/centre"


DIAGNOSTICS = {
    "open_loop": {"validation": {"v_corr": 0.25, "w_corr": 0.75, "v_rms": 0.2, "w_rms": 0.3}},
    "train_routes": 32,
    "train_success": 0.5,
}


@pytest.mark.usefixtures("fake_policies")
def test_quick_competence_writes_its_table_with_the_blind_rule(tmp_path: Path, monkeypatch) -> None:
    asked: list[Path] = []
    monkeypatch.setattr(  # every run's diagnostics are asked for and reach the table
        "scppl.fit.run_diagnostics", lambda run_dir, **kw: asked.append(run_dir) or DIAGNOSTICS
    )
    routes = heldout.validation_routes()[:2]
    setting = Setting(
        out=tmp_path / "comp",
        seeds=1,
        steps=50,
        routes=routes,
        workers=1,
        max_steps=60,
        study="competence",
        rows=["bc/centre", "bc/dart", "sc-ppl/centre"],
    )
    result = reproduce.reproduce(
        setting, train_fn=FakeTrainer(), backend=FakeBackend(), build=fake_build
    )
    for name in (*competence.STUDY.files, competence.STUDY.results_name):
        assert (setting.out / name).stat().st_size > 0, name
    rows = {r["row"]: r for r in result["competence"]}
    assert list(rows) == ["bc/centre", "bc/dart", "sc-ppl/centre"]  # the table's order
    assert rows["bc/centre"]["vs"] == competence.BLIND
    assert rows["bc/dart"]["vs"] == rows["sc-ppl/centre"]["vs"] == "bc/centre"
    assert result["blind"]["speed"] > 0
    assert len(asked) == 3  # the runs, not the blind rule
    assert rows["bc/dart"]["fit_w_corr"] == (0.75, 0.0)
    assert rows["bc/dart"]["train_success"] == (0.5, 0.0)
    table = (setting.out / "competence.md").read_text()
    assert "| Success on its training routes |" in table and "vs blind rule: " in table
    assert "| Δ route completion |" in table
    assert len(rows["bc/dart"]["delta_completion"]) == 3
