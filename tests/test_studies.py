"""The study registry (:mod:`scppl.studies.registry`): what each study says about itself, and
the committed studies' run directories found again through it."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from scppl import reproduce
from scppl.heldout import heldout_routes, long_heldout_routes, validation_routes
from scppl.studies import ablation, baselines, long_routes, main
from scppl.studies.registry import OPTIONS, STUDIES, default_seeds, run_specs, study_of
from scppl.studies.runs import METHODS, Setting, build_config

ROOT = Path(__file__).resolve().parents[1]


def _committed(study: str) -> set[str]:
    runs = ROOT / "results" / study / "runs"
    return {
        p.name
        for p in runs.iterdir()
        if p.is_dir() and not p.name.startswith(("expert-", "blind-"))
    }


def test_every_study_is_registered_once_by_its_name():
    assert list(STUDIES) == [
        "main",
        "horizon",
        "beta",
        "ablation",
        "long-routes",
        "baselines",
        "competence",
    ]
    assert all(name == s.name for name, s in STUDIES.items())
    assert OPTIONS == ("horizon", "beta", "ablation", "long-routes", "competence")
    assert study_of(None) is STUDIES["main"] is main.STUDY
    assert all(study_of(o).option == o for o in OPTIONS)
    assert {n: default_seeds(s.option) for n, s in STUDIES.items() if s.option} == {
        "horizon": 3,
        "beta": 3,
        "ablation": 3,
        "long-routes": 3,
        "competence": 3,
    }
    assert default_seeds(None) == 5 and baselines.STUDY.seeds == 1
    assert [s.results_name for s in STUDIES.values()] == [
        "results.json",
        "results_horizon.json",
        "results_beta.json",
        "results_ablation.json",
        "results_long-routes.json",
        "results.json",
        "results_competence.json",
    ]
    assert all(s.files and s.summary for s in STUDIES.values())


def test_the_cli_offers_the_registry_s_studies():
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    action = next(a for a in parser._actions if a.dest == "study")
    assert tuple(action.choices) == OPTIONS
    assert all(o in action.help for o in OPTIONS)
    with pytest.raises(SystemExit):
        parser.parse_args(["--study", "main"])  # the main study is the default, not a choice


def test_each_study_s_routes():
    assert main.STUDY.routes(None) == heldout_routes()
    assert main.STUDY.routes("study") == heldout_routes(scale="study")
    assert long_routes.STUDY.routes("study") == long_heldout_routes()  # --route-scale ignored
    assert ablation.STUDY.routes(None) == validation_routes(scale="long")
    assert baselines.STUDY.routes(None) == heldout_routes(scale="study")


def test_the_main_study_s_variants_plan_its_runs():
    setting = Setting(seeds=2, routes=long_heldout_routes())
    assert run_specs(Setting(seeds=2, routes=long_heldout_routes(), study="long-routes")) == (
        run_specs(setting)
    )
    labels = [s.label for s in run_specs(baselines.setting())]
    assert labels == [f"{m}-s0" for m in baselines.METHODS]
    assert not set(baselines.BASELINES) & set(METHODS)


def test_the_committed_baselines_are_found_by_their_hashes():
    # results/baselines: the main study's runner with the baselines' methods, one seed,
    # study-scale routes, the path expert (results/baselines/PROVENANCE.md).
    setting = baselines.setting(out=ROOT / "results" / "baselines", expert="path")
    built = {build_config(s, setting.out / "runs")[1].name for s in run_specs(setting)}
    assert built == _committed("baselines")
