"""The main study's outputs: Table I/II rows, paired intervals, figures 2–6, the
label-efficiency figure and the rerun recordings, from finished runs (:mod:`scppl.study_runs`
plans them, :mod:`scppl.reproduce` runs them)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from scppl import figures, metrics, paired
from scppl.evaluate import EVAL_CTE, EVAL_JSON, AgentSpec, Backend
from scppl.heldout import EvalRoute
from scppl.study_runs import CURVE_TAG
from scppl.tables import DISPLAY, blind_label, write_cost, write_paired, write_tables

if TYPE_CHECKING:
    from scppl.study_runs import RunSpec, Setting


@dataclasses.dataclass(frozen=True)
class BlindRow:
    """The blind reference row: its run directory and evaluation on the study's routes, the
    speed chosen on the validation routes, and each candidate speed's validation success."""

    run_dir: Path
    evaluation: dict
    speed: float
    validation_success: Mapping[float, float]
    validation_routes: int

    def note(self) -> str:
        """The line under Tables I and II that says what the row is and how it was chosen."""
        tried = ", ".join(f"{v} m/s {s:.2f}" for v, s in self.validation_success.items())
        return (
            f"{blind_label(self.speed)}: steers at the goalpoint from its distance and heading "
            f"alone (no camera, LiDAR or IMU). Its speed had the best success on "
            f"{self.validation_routes} validation routes ({tried})."
        )


def per_seed(run_dir: Path, evaluation: dict, summary: dict) -> dict[str, Any]:
    row: dict[str, Any] = dict(evaluation["summary"])
    row["expert_data_percentage"] = summary.get("expert_data_percentage", np.nan)
    row["total_data_usage"] = summary.get("total_data_usage", summary.get("total_steps", np.nan))
    row["interventions"] = summary.get("interventions", np.nan)
    row["expert_labels"] = summary.get("expert_labelled_states", np.nan)
    label_err = [e for e in summary.get("label_error_by_horizon") or [] if e is not None]
    row["label_error"] = float(np.mean(label_err)) if label_err else np.nan
    row["pref_loss"] = (summary.get("final_losses") or {}).get("pref_loss", np.nan)
    row["run"] = run_dir.name
    return row


def run_cost(run_dir: Path) -> tuple[float, float, int]:
    """``(training s, evaluation s, episodes)`` of a finished run, from its files: kept out of
    the per-seed rows, which two identical runs must share."""
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    episodes = episodes_of(run_dir)
    evaluation = sum(float(e.get("wall_time_s") or 0.0) for e in episodes)
    return float(summary.get("wall_time_s", np.nan)), evaluation, len(episodes)


def episodes_of(run_dir: Path) -> list[dict[str, Any]]:
    """The evaluated episodes of a run (``eval.json``), for per-route comparisons."""
    return json.loads((run_dir / EVAL_JSON).read_text())["episodes"]


def cte_of(run_dir: Path) -> np.ndarray:
    path = run_dir / EVAL_CTE
    if not path.exists():
        return np.zeros(0, np.float32)
    with np.load(path) as data:
        return np.concatenate([data[k] for k in data.files] or [np.zeros(0, np.float32)])


def main_outputs(
    out: Path,
    setting: Setting,
    done: dict[RunSpec, tuple[Path, dict]],
    backend: Backend | None,
    expert: tuple[Path, dict] | None = None,
    blind: BlindRow | None = None,
) -> tuple[dict, list[dict], dict[str, float]]:
    """Tables, figures, terrain maps, recordings and the compute table of the five-method
    comparison.

    Args:
        out: the study's output directory.
        setting: the study (methods, routes, steps, whether to record).
        done: every finished run with its per-seed row (:func:`per_seed`), BC's
            label-curve runs (tag ``n…``) included.
        backend: builds envs and experts for the terrain maps and recordings.
        expert: the expert row's run directory and evaluation, if the table has one.
        blind: the blind row, if the table has one; every learner is also paired with it
            (``SC-PPL − Blind``).

    Returns the per-method aggregates, the paired differences (:mod:`scppl.paired`) and
    the study's process time (:func:`~scppl.tables.write_cost`'s totals).
    """
    curve_runs = {s: v for s, v in done.items() if s.tag.startswith(CURVE_TAG)}
    cost = write_cost(
        out,
        [("BC curve" if s in curve_runs else s.method, *run_cost(d)) for s, (d, _) in done.items()],
    )
    done = {s: v for s, v in done.items() if s not in curve_runs}
    methods = [m for m in setting.methods if any(s.method == m for s in done)]
    rows = {m: [row for s, (_, row) in done.items() if s.method == m] for m in methods}
    agg = {m: metrics.aggregate(rows[m]) for m in methods}
    cte = {
        DISPLAY[m]: np.concatenate([cte_of(d) for s, (d, _) in done.items() if s.method == m])
        for m in methods
    }
    first_runs = {m: next(d for s, (d, _) in done.items() if s.method == m) for m in methods}
    table_methods = list(methods)
    labels = {m: DISPLAY[m] for m in methods}
    references: dict[str, Path] = {}
    notes = []
    if expert is not None:
        references["expert"], ev = expert
        agg["expert"] = metrics.aggregate([ev["summary"]])
        labels["expert"] = DISPLAY["expert"]
    if blind is not None:
        references["blind"] = blind.run_dir
        agg["blind"] = metrics.aggregate([blind.evaluation["summary"]])
        labels["blind"] = blind_label(blind.speed)
        notes.append(blind.note())
    for ref, ref_dir in references.items():
        cte[labels[ref]] = cte_of(ref_dir)
        table_methods.append(ref)
    write_tables(out, agg, table_methods, labels, notes)
    episodes = {m: [episodes_of(d) for s, (d, _) in done.items() if s.method == m] for m in methods}
    pairs = paired.DEFAULT_PAIRS
    if blind is not None:
        pairs = (*pairs, *((m, "blind") for m in methods))
    diffs = paired.compare(
        {**episodes, **({"blind": [episodes_of(blind.run_dir)]} if blind is not None else {})},
        [r.name for r in setting.routes],
        pairs,
    )
    write_paired(out, diffs)
    label_efficiency(out, setting, episodes, agg, curve_runs)
    named = {labels[m]: agg[m] for m in table_methods}
    figures.success_bars(named, out / "fig3_success.png")
    figures.cte_distribution(cte, out / "fig4_cte.png")
    figures.jitter_bars(named, out / "fig5_jitter.png")
    figures.radar(named, out / "fig6_radar.png")
    terrain_maps(out, setting.routes, backend)
    if setting.record and setting.routes:
        first_runs.update(references)
        specs = {"blind": AgentSpec("blind", speed=blind.speed)} if blind is not None else {}
        record_methods(out, first_runs, setting.routes[0], backend, specs)
    aggregate = {m: {k: list(v) for k, v in a.items()} for m, a in agg.items()}
    return aggregate, [dataclasses.asdict(d) for d in diffs], cost


def label_efficiency(
    out: Path,
    setting: Setting,
    episodes: Mapping[str, list[list[dict]]],
    agg: Mapping[str, Mapping[str, tuple[float, float]]],
    curve_runs: Mapping[RunSpec, tuple[Path, dict]],
) -> dict[str, Any]:
    """``fig_label_efficiency.png``: success against expert labels, with 95 % intervals."""
    names = [r.name for r in setting.routes]

    def success(runs: list[list[dict]]) -> tuple[float, float, float]:
        return paired.bootstrap_mean(paired.route_matrix(runs, "success", names))

    curve: dict[int, tuple[float, float, float]] = {}
    for n in sorted({s.steps for s in curve_runs}):
        curve[n] = success([episodes_of(d) for s, (d, _) in curve_runs.items() if s.steps == n])
    if episodes.get("bc"):
        curve[setting.steps] = success(episodes["bc"])
    points = {
        DISPLAY[m]: (agg[m]["expert_labels"][0], *success(runs))
        for m, runs in episodes.items()
        if m != "bc" and runs and not np.isnan(agg[m].get("expert_labels", (np.nan,))[0])
    }
    if curve or points:
        figures.label_efficiency(curve, points, out / "fig_label_efficiency.png")
    return {"bc_curve": curve, "points": points}


def terrain_maps(out: Path, routes: Sequence[EvalRoute], backend: Backend | None) -> list[Path]:
    """Fig. 2 for every evaluation terrain: elevation, routes and the expert's paths."""
    backend = backend or Backend()
    by_seed: dict[int, list[EvalRoute]] = {}
    for r in routes:
        by_seed.setdefault(r.terrain_seed, []).append(r)
    written = []
    for seed, rs in sorted(by_seed.items()):
        path = out / f"fig2_terrain_{seed}.png"
        if path.exists():
            written.append(path)
            continue
        infos, hf, cell = [], None, 1.0
        for r in rs:
            env = backend.make_env(r)
            try:
                env.reset(seed=r.route_seed)
                u = env.unwrapped
                hf, cell = np.asarray(u.heightfield), float(u.cell_size)
                try:
                    expert_path = np.asarray(backend.make_expert(env).path)
                except (ValueError, RuntimeError):
                    expert_path = None
                infos.append(
                    {
                        "name": r.name,
                        "start_pose": u.route.start_pose,
                        "goalpoints": u.route.goalpoints,
                        "expert_path": expert_path,
                    }
                )
            finally:
                env.close()
        written.append(figures.elevation_map(hf, cell, infos, path, f"terrain seed {seed}"))
    return written


def record_methods(
    out: Path,
    runs: dict[str, Path],
    route: EvalRoute,
    backend: Backend | None,
    specs: Mapping[str, AgentSpec] | None = None,
) -> dict[str, str]:
    """One rerun recording per method (its first seed) on ``route``; cached by run name.

    ``specs`` gives the agent of a row that is not a trained run or the expert (the blind
    agent; its run directory's name holds its speed, so the cache follows it).
    """
    from scppl import viz

    rec_dir = out / "recordings"
    manifest_path = rec_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    for method, run_dir in runs.items():
        target = rec_dir / f"{method}.rrd"
        key = f"{run_dir.name}:{route.name}"
        if target.exists() and manifest.get(method) == key:
            continue
        spec = (specs or {}).get(method) or (
            AgentSpec(kind="expert") if method == "expert" else AgentSpec.parse(str(run_dir))
        )
        monitor = viz.PredictiveMonitor.from_run(run_dir) if method in ("ppl", "sc-ppl") else None
        viz.record_episode(
            spec.build(),
            route,
            target,
            backend=backend,
            monitor=monitor,
            name=f"{DISPLAY.get(method, method)} on {route.name}",
            sensor_every=2,
            lidar_stride=3,
        )  # a few MB per file
        manifest[method] = key
        rec_dir.mkdir(parents=True, exist_ok=True)
        manifest_path.write_text(json.dumps(manifest, indent=2))
    return manifest
