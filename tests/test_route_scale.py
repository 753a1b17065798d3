"""Route scales: the study's 45–55 m expert paths, the long routes kept bit for bit, and the
run hashes of the long-route results that must not move."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from scppl.config import EnvConfig
from scppl.env import procedural_terrain
from scppl.errors import ConfigError
from scppl.heldout import heldout_routes, long_heldout_routes, validation_routes
from scppl.jobs import covers
from scppl.planning import plan_route
from scppl.routes import ROUTE_SCALES, path_length, sample_route
from scppl.studies.ablation import ablation_specs
from scppl.studies.registry import default_seeds, run_specs
from scppl.studies.runs import Setting, build_config

ROOT = Path(__file__).resolve().parents[1]
ABLATION = ROOT / "results" / "ablation"


@pytest.mark.parametrize("terrain_seed", [0, 3, 6])
def test_study_scale_expert_paths_fall_in_the_window(terrain_seed: int) -> None:
    terrain = procedural_terrain(terrain_seed, 100.0, 0.25, 1.0)
    lo, hi = ROUTE_SCALES["study"].path_m
    for route_seed in (0, 1):
        route = sample_route(terrain.heights, 0.25, route_seed, scale="study")
        assert 3 <= len(route.goalpoints) <= 5
        assert lo <= route.meta["path_length"] <= hi
        # The route is a prefix of a longer candidate: planning it afresh must give the path
        # the expert will drive, of the recorded length.
        replanned = plan_route(terrain.heights, 0.25, route.start_pose[:2], route.goalpoints)
        assert path_length(replanned.path) == pytest.approx(route.meta["path_length"], rel=1e-9)


def test_a_fixed_goalpoint_count_is_respected_at_study_scale() -> None:
    terrain = procedural_terrain(1, 100.0, 0.25, 1.0)
    route = sample_route(terrain.heights, 0.25, 0, num_goalpoints=3, scale="study")
    assert len(route.goalpoints) == 3 and 45.0 <= route.meta["path_length"] <= 55.0


def _committed_eval(name_prefix: str) -> dict:
    tracked = subprocess.run(
        ["git", "ls-files", "results/ablation/runs"], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    path = next(p for p in tracked if p.startswith(f"results/ablation/runs/{name_prefix}-"))
    return json.loads((ROOT / Path(path).parent / "eval.json").read_text())


def test_long_scale_regenerates_the_routes_the_ablation_was_evaluated_on() -> None:
    # The ablation's seed-0 BC run was evaluated before route scales existed: the long
    # generator must give every one of its validation routes the same goalpoint count.
    episodes = {e["route"]: e for e in _committed_eval("bc-s0")["episodes"]}
    routes = validation_routes(scale="long")
    assert set(episodes) == {r.name for r in routes}
    for r in routes:
        cfg = EnvConfig(terrain_seed=r.terrain_seed, route_seed=r.route_seed, route_scale="long")
        terrain = procedural_terrain(cfg.terrain_seed, 100.0, 0.25, 1.0)
        route = sample_route(terrain.heights, 0.25, r.route_seed, scale=cfg.route_scale)
        assert len(route.goalpoints) == episodes[r.name]["num_goalpoints"], r.name


def test_long_route_runs_keep_their_run_directories() -> None:
    tracked = subprocess.run(
        ["git", "ls-files", "results/ablation/runs"], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    committed = {Path(p).parts[3] for p in tracked}
    committed = {d for d in committed if "-matched-" not in d}
    assert len(committed) >= 10
    # They were made with the path expert, the default then: --expert path finds them.
    setting = Setting(
        out=ABLATION,
        seeds=3,
        study="ablation",
        routes=validation_routes(scale="long"),
        expert="path",
    )
    built = {
        build_config(spec, ABLATION / "runs")[1].name
        for spec, row in ablation_specs(setting)
        if not row.label_matched
    }
    assert committed <= built, sorted(committed - built)
    # ... and with today's default expert they are new runs.
    field = dataclasses.replace(setting, expert="field")
    spec = ablation_specs(field)[0][0]
    assert build_config(spec, ABLATION / "runs")[1].name not in committed
    # ... and the same runs at the study's scale are new runs.
    study = Setting(out=ABLATION, seeds=1, study="ablation", routes=validation_routes())
    spec = ablation_specs(study)[0][0]
    assert build_config(spec, ABLATION / "runs")[1].name not in committed


def test_evaluations_without_a_scale_count_as_long_routes() -> None:
    long = Setting(routes=long_heldout_routes())
    study = Setting()
    assert len(long.routes) == 50 and len(study.routes) == 100
    old = {"routes": [r.name for r in long.routes]}  # an eval.json from before route scales
    assert covers(old, long.routes)
    assert not covers({"routes": [r.name for r in long.routes]}, study.routes)
    names = [r.name for r in study.routes]
    assert covers({"routes": names, "route_scale": "blocked"}, study.routes)
    # The same names on the earlier preset's routes are other routes.
    assert not covers({"routes": names, "route_scale": "study"}, study.routes)


def test_bad_route_scales_are_named() -> None:
    with pytest.raises(ConfigError, match="route_scale"):
        EnvConfig(route_scale="medium").validate()
    from scppl.train import TrainConfig

    with pytest.raises(ConfigError, match="route_scale"):
        TrainConfig(route_scale="medium")
    with pytest.raises(ValueError, match="scale"):
        sample_route(np.zeros((200, 200), np.float32), 0.25, 0, scale="medium")


def test_showcase_drives_the_committed_policies_on_their_own_route_scale(tmp_path: Path) -> None:
    from scppl.showcase import study_routes

    committed = study_routes(ROOT / "results" / "long-routes")  # a study from before route scales
    assert len(committed) == 50 and {r.scale for r in committed} == {"long"}
    (tmp_path / "results.json").write_text(json.dumps({"setting": {"route_scale": "study"}}))
    assert {r.scale for r in study_routes(tmp_path)} == {"study"}
    assert {r.scale for r in study_routes(ROOT / "results" / "full")} == {"study"}


def test_the_expert_drives_the_study_scale_routes_of_20_held_out_terrains() -> None:
    from scppl.evaluate import AgentSpec, evaluate_routes
    from scppl.heldout import heldout_routes

    # Route 0 on each of the 20 held-out terrains, at the earlier default preset.
    routes = heldout_routes(routes_per_seed=1, scale="study")
    assert len(routes) == 20 and {r.scale for r in routes} == {"study"}
    lo, hi = ROUTE_SCALES["study"].path_m
    for r in routes:
        terrain = procedural_terrain(r.terrain_seed, 100.0, 0.25, 1.0)
        route = sample_route(terrain.heights, 0.25, r.route_seed, scale="study")
        length = route.meta["path_length"]
        assert lo <= length <= hi, r.name
    traces = evaluate_routes(AgentSpec(kind="expert"), routes, workers=2, progress=False)
    assert sum(t.success for t in traces) >= 19, [t.route.name for t in traces if not t.success]


def test_the_main_study_finds_its_committed_runs_under_the_path_expert() -> None:
    # results/full was trained and evaluated with the path expert, the default then: with
    # --expert path every committed run directory is found by its hash; with the field
    # expert, today's default, none is (they would be new runs).
    runs = ROOT / "results/full/runs"
    committed = {
        p.name
        for p in runs.iterdir()
        if p.is_dir() and not p.name.startswith(("expert-", "blind-"))
    }
    assert len(committed) >= 50

    def built(expert: str) -> set[str]:
        names: set[str] = set()
        for study in (None, "horizon", "beta"):
            setting = Setting(
                out=runs.parent,
                study=study,
                seeds=default_seeds(study),
                routes=heldout_routes(scale="study"),
                expert=expert,
            )
            specs = run_specs(setting)
            names |= {build_config(s, runs)[1].name for s in specs}
        return names

    assert committed <= built("path"), sorted(committed - built("path"))
    assert not committed & built("field")
