"""The run hash (:mod:`scppl.run_hash`): every committed run is found by the hash of the config
it wrote, read back through :meth:`TrainConfig.from_dict` (their ``config.json`` files are the
older flat ones, every method's fields in one)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import pytest

from scppl.heldout import heldout_routes, validation_routes
from scppl.run_hash import LEGACY_FIELDS, config_hash, legacy_view
from scppl.studies import runs
from scppl.studies.ablation import ablation_specs, label_matched
from scppl.studies.registry import default_seeds, run_specs

pytest.importorskip("scppl.train")
from scppl.train import TrainConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


RESOLVED = ("full", "ablation", "baselines")
"""The results whose runs are found by today's hash (results/long-routes predates it)."""


def _committed_configs() -> list[Path]:
    tracked = subprocess.run(
        ["git", "ls-files", *(f"results/{r}/runs/*/config.json" for r in RESOLVED)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    ).stdout.split()
    return [ROOT / p for p in tracked]


def _specs(out: Path, routes: list, studies: tuple, methods: tuple, seeds: int | None = None):
    """The run specs of a results directory's settings (path expert, as they were made)."""
    specs = []
    for study in studies:
        setting = runs.Setting(
            out=out,
            study=study,
            seeds=seeds or default_seeds(study),
            routes=routes,
            methods=methods,
            expert="path",
        )
        if study == "ablation":
            for spec, row in ablation_specs(setting):
                if row.label_matched:
                    spec = label_matched(spec, setting, runs.build_config)
                if spec is not None:
                    specs.append(spec)
        else:
            specs += run_specs(setting)
    return specs


def test_every_committed_run_is_found_by_the_hash_of_its_config_json() -> None:
    paths = _committed_configs()
    assert len(paths) >= 100
    study = heldout_routes(scale="study")
    everything = runs.ALL_METHODS
    candidates = {
        "full": _specs(ROOT / "results/full", study, (None, "horizon", "beta"), everything),
        "baselines": _specs(ROOT / "results/baselines", study, (None,), everything, seeds=1),
        "ablation": _specs(ROOT / "results/ablation", validation_routes(scale="long"),
                           ("ablation",), everything, seeds=3),
    }  # fmt: skip
    by_label = {name: {spec.label: spec for spec in specs} for name, specs in candidates.items()}
    unmatched = []
    for path in paths:
        results, run = path.parts[-4], path.parent.name
        label, digest = run.rsplit("-", 1)
        spec = by_label[results].get(label)
        if spec is None:
            unmatched.append(run)
            continue
        config = TrainConfig.from_dict(json.loads(path.read_text()))
        assert config.method == spec.method and config.seed == spec.seed, run
        assert config_hash(runs._argv(spec, scale=False), config) == digest, run
        # ... and the spec builds the same config, in the same directory.
        built, run_dir, _ = runs.build_config(spec, path.parent.parent)
        assert run_dir == path.parent
        assert dataclasses.replace(built, out=config.out) == config, run
    assert not unmatched, unmatched


def test_a_config_s_hash_covers_its_own_fields_and_the_legacy_ones() -> None:
    bc, ppl = TrainConfig(method="bc"), TrainConfig(method="ppl")
    # Another method's legacy fields stand at their frozen defaults in the legacy view.
    assert legacy_view(bc)["L"] == LEGACY_FIELDS["L"] and "L" not in bc.to_dict()
    assert config_hash([], ppl) != config_hash([], TrainConfig(method="ppl", L=4))
    # A field added since (a baseline's hyper-parameter) counts only off its default.
    pvp = TrainConfig(method="pvp")
    assert "gamma" not in legacy_view(pvp)
    assert config_hash([], TrainConfig(method="pvp", gamma=0.9)) != config_hash([], pvp)
    assert legacy_view(TrainConfig(method="pvp", gamma=0.9))["gamma"] == 0.9


def test_proprioception_off_hashes_as_before_and_on_makes_a_new_run() -> None:
    for method in ("bc", "sc-ppl", "ensemble-dagger"):
        off = TrainConfig(method=method)
        assert off.proprioception is False and "proprioception" not in legacy_view(off)
        on = TrainConfig(method=method, proprioception=True)
        assert legacy_view(on)["proprioception"] is True
        assert config_hash([], on) != config_hash([], off)
    # a config.json written before the field existed reads back with it off
    data = TrainConfig(method="bc").to_dict()
    del data["proprioception"]
    assert TrainConfig.from_dict(data).proprioception is False
