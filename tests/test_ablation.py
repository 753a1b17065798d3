"""The validation split and ``scppl reproduce --study ablation`` (with stand-in training)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from scppl import heldout, reproduce
from scppl.studies import ablation
from scppl.studies.registry import run_specs
from scppl.studies.runs import Setting, build_config
from test_cli import FakeTrainer, fake_build, fake_policies  # noqa: F401 - fixture
from test_evaluate import FakeBackend


def test_three_disjoint_seed_sets() -> None:
    train = set(heldout.TRAINING_TERRAIN_SEEDS)
    val = set(heldout.VALIDATION_TERRAIN_SEEDS)
    held = set(heldout.HELDOUT_TERRAIN_SEEDS)
    assert not train & val and not train & held and not val & held
    routes = heldout.validation_routes()
    assert len(routes) == 20 and {r.terrain_seed for r in routes} == set(range(2000, 2010))
    assert not any(heldout.is_heldout(r) for r in routes)


def test_training_configs_never_name_validation_or_heldout_seeds(tmp_path: Path) -> None:
    train = pytest.importorskip("scppl.train")
    with pytest.raises(ValueError, match="validation set: \\[2003\\]"):
        heldout.check_training_config({"train_terrain_seeds": (1, 2003)})
    setting = Setting(study="ablation", seeds=3, routes=heldout.validation_routes())
    specs = run_specs(setting)
    assert len(specs) >= len(ablation.ROWS)
    for spec in specs:
        config, _, _ = build_config(spec, tmp_path)  # checks the split itself
        assert isinstance(config, train.TrainConfig)
        seeds = heldout.training_terrain_seeds(config)
        assert seeds and seeds <= set(heldout.TRAINING_TERRAIN_SEEDS)
        for name, value in spec.overrides:  # every override reached the config
            assert getattr(config, name) == value, (spec.label, name)


def test_ablation_is_chosen_on_validation_routes_only(tmp_path: Path) -> None:
    ns = argparse.Namespace(
        quick=True,
        study="ablation",
        seeds=None,
        steps=None,
        out=tmp_path,
        methods=["bc"],
        routes=None,
        workers=1,
        max_steps=None,
        no_record=True,
        no_expert=True,
        no_blind=True,
        rows=None,
        only_finished=False,
        sweep_backend="processes",
        address=None,
        cpus_per_run=1,
    )
    setting = reproduce.setting_from_args(ns)
    assert setting.routes and all(
        r.terrain_seed in heldout.VALIDATION_TERRAIN_SEEDS for r in setting.routes
    )
    held = Setting(out=tmp_path, study="ablation", routes=heldout.heldout_routes()[:1])
    with pytest.raises(ValueError, match="validation routes only"):
        reproduce.reproduce(held, train_fn=FakeTrainer(), backend=FakeBackend(), build=fake_build)


class _DhTrainer(FakeTrainer):
    """Stand-in trainer that also reports a D_h size (what the label-matched row reads)."""

    def __call__(self, config, resume):
        summary = super().__call__(config, resume)
        spec = config["spec"]
        steps = dict(spec.overrides).get("steps", spec.steps)
        summary["buffer_sizes"] = {"D_h": 17} if spec.method != "bc" else {"D_h": steps}
        summary["final_losses"] = {"pref_acc": 0.75} if spec.method != "bc" else {}
        (Path(config["out"]) / "summary.json").write_text(json.dumps(summary))
        return summary


@pytest.mark.usefixtures("fake_policies")
def test_quick_ablation_writes_every_row_and_the_figure(tmp_path: Path) -> None:
    routes = heldout.validation_routes()[:2]
    setting = Setting(
        out=tmp_path / "abl",
        seeds=1,
        steps=50,
        routes=routes,
        workers=1,
        max_steps=100,
        study="ablation",
    )
    trainer = _DhTrainer()
    result = reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    out = setting.out
    for name in (*ablation.STUDY.files, ablation.STUDY.results_name):
        assert (out / name).stat().st_size > 0, name
    labels = [r["row"] for r in result["ablation"]]
    assert labels == [ablation.row_label(r) for r in ablation.ROWS]  # every row, in order
    table = (out / "ablation.md").read_text()
    for label in labels:
        assert f"| {label} |" in table
    assert table.count("\n| ") == len(ablation.ROWS) + 1  # header + one line per row
    assert "| Δ success |" in table and "vs sc-ppl/centre: " in table and "vs bc/centre: " in table
    # the label-matched BC trained on as many steps as the SC-PPL centre's D_h
    matched = [c for c in trainer.calls if c.startswith("bc-s0-matched")]
    assert len(matched) == 1
    rows = {r["row"]: r for r in result["ablation"]}
    assert rows["bc/matched"]["dh_labels"][0] == 17
    assert rows["sc-ppl/centre"]["pref_acc"][0] == 0.75
    assert not any(r.startswith("t10") for r in result["setting"]["routes"])  # no held-out route


@pytest.mark.usefixtures("fake_policies")
def test_only_finished_tabulates_what_is_there_and_trains_nothing(tmp_path: Path) -> None:
    routes = heldout.validation_routes()[:1]
    kw = dict(out=tmp_path / "abl", seeds=1, steps=50, routes=routes, workers=1, max_steps=50)
    some = Setting(study="ablation", rows=["sc-ppl/centre", "bc/centre"], **kw)
    trainer = _DhTrainer()
    reproduce.reproduce(some, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert len(trainer.calls) == 2
    every = Setting(study="ablation", only_finished=True, **kw)
    result = reproduce.reproduce(every, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert len(trainer.calls) == 2  # nothing new was trained
    assert [r["row"] for r in result["ablation"]] == ["sc-ppl/centre", "bc/centre"]


def _episodes(successes: list[float], routes: list[str]) -> list[dict]:
    return [{"route": r, "success": s} for r, s in zip(routes, successes, strict=True)]


def test_rows_are_compared_with_their_method_centre_on_the_same_routes() -> None:
    rows = {ablation.row_label(r): r for r in ablation.ROWS}
    routes = [f"v{i}" for i in range(40)]
    bc = [_episodes([1.0] * 40, routes)] * 2  # BC succeeds everywhere
    centre = [_episodes([1.0] * 20 + [0.0] * 20, routes)] * 2  # SC-PPL on half the routes
    # latch10 fails exactly where the centre fails, and on 2 more: a gap of −2/40
    latch = [_episodes([1.0] * 18 + [0.0] * 22, routes)] * 2
    episodes = {rows["bc/centre"]: bc, rows["sc-ppl/centre"]: centre, rows["sc-ppl/latch10"]: latch}
    diffs = ablation.paired_to_reference(episodes, routes)
    assert set(diffs) == {rows["sc-ppl/centre"], rows["sc-ppl/latch10"]}  # BC has no reference
    centre_gap, latch_gap = diffs[rows["sc-ppl/centre"]], diffs[rows["sc-ppl/latch10"]]
    assert (centre_gap.a, centre_gap.b) == ("sc-ppl/centre", "bc/centre")
    assert centre_gap.mean == pytest.approx(-0.5)
    assert centre_gap.hi < 0  # half the routes lost: the interval excludes 0
    assert (latch_gap.b, latch_gap.mean) == ("sc-ppl/centre", pytest.approx(-0.05))
    # paired: the gap is 0 on 38 of 40 routes, so the interval is narrow and touches 0
    assert -0.15 < latch_gap.lo < 0.0 and latch_gap.hi == pytest.approx(0.0)
    table = {
        r["row"]: r for r in ablation.table_rows({r: [{"success": 0.5}] for r in episodes}, diffs)
    }
    assert table["sc-ppl/centre"]["verdict"] == "worse"
    assert table["sc-ppl/latch10"]["verdict"] == "no decision"
    assert table["bc/centre"]["vs"] == "" and np.isnan(table["bc/centre"]["delta"][0])
    # a row whose centre has no finished run is left out, not compared with nothing
    assert ablation.paired_to_reference({rows["ppl/obj-dpo"]: latch}, routes) == {}
