"""The main study: the five methods × seeds on the held-out routes, BC's label-efficiency
curve, and the expert's and the blind agent's reference rows.

``scppl reproduce`` (no ``--study``) writes ``table1.md/.csv`` and ``table2.md/.csv``
(Tables I and II, mean ± std over seeds), ``paired.md/.csv`` (paired bootstrap intervals
of the gaps), ``cost.md/.csv``, ``fig_label_efficiency.png``, ``fig2_terrain_<seed>.png``,
``fig3_success.png`` … ``fig6_radar.png`` and ``recordings/<method>.rrd``. The long-route
study (:mod:`scppl.studies.long_routes`) and the baselines
(:mod:`scppl.studies.baselines`) are this study on other routes or methods.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scppl import figures, metrics, paired
from scppl.evaluate import AgentSpec, Backend
from scppl.studies.outputs import cte_of, episodes_of, record_methods, run_cost, terrain_maps
from scppl.studies.references import BlindRow, blind_reference, expert_row
from scppl.studies.runs import MAIN_SEEDS, RunSpec, Setting, matched_overrides
from scppl.studies.study import Finished, PlannedRun, Study
from scppl.tables import DISPLAY, blind_label, write_cost, write_paired, write_tables

CURVE_TAG = "n"
"""Run-directory tag of BC's label-efficiency runs (``bc-s0-n2500``)."""

FILES = (
    "table1.md",
    "table1.csv",
    "table2.md",
    "table2.csv",
    "paired.md",
    "paired.csv",
    "cost.md",
    "cost.csv",
    "fig_label_efficiency.png",
    "fig2_terrain_*.png",
    "fig3_success.png",
    "fig4_cte.png",
    "fig5_jitter.png",
    "fig6_radar.png",
    "recordings/*.rrd",
)
"""What the main study writes under ``--out`` (recordings unless ``--no-record``)."""


def run_specs(setting: Setting) -> list[RunSpec]:
    """Every ``--methods`` method at every seed, then BC's curve, with the study's expert."""
    main = [
        RunSpec(m, s, setting.steps, route_scale=setting.route_scale)
        for m in setting.methods
        for s in range(setting.seeds)
    ]
    return [dataclasses.replace(s, expert=setting.expert) for s in main + curve_specs(setting)]


def curve_specs(setting: Setting) -> list[RunSpec]:
    """BC on fewer expert steps (:attr:`Setting.bc_curve`), at the main runs' gradient steps:
    the label-efficiency curve the interactive methods are plotted against."""
    if "bc" not in setting.methods:
        return []
    every = 50  # TrainConfig's update_every: scaled so each point takes as many grad steps
    return [
        RunSpec(
            "bc",
            s,
            n,
            # the label-matched BC's rule: as many gradient steps as a main run
            overrides=matched_overrides(n, setting.steps, every)[1:],
            tag=f"{CURVE_TAG}{n}",
            route_scale=setting.route_scale,
        )
        for n in setting.bc_curve
        if n < setting.steps
        for s in range(setting.seeds)
    ]


def plan(setting: Setting) -> list[PlannedRun]:
    return [PlannedRun(spec) for spec in run_specs(setting)]


def outputs(finished: Finished) -> dict[str, Any]:
    """The reference rows (``--no-expert``, ``--no-blind`` leave them out), then
    :func:`main_outputs`; ``results.json``'s ``blind``, ``aggregate``, ``paired``, ``cost``."""
    out, setting, backend = finished.out, finished.setting, finished.backend
    result: dict[str, Any] = {}
    expert = blind = None
    if setting.expert_row:
        expert = expert_row(out, setting, backend)
    if setting.blind_row:
        result["blind"], blind = blind_reference(out, setting, backend)
    written = main_outputs(out, setting, finished.runs, backend, expert, blind)
    result["aggregate"], result["paired"], result["cost"] = written
    return result


STUDY = Study(
    name="main",
    option=None,
    summary="the five methods × seeds on the held-out routes, with BC's label curve and "
    "the expert's and the blind agent's rows",
    seeds=MAIN_SEEDS,
    plan=plan,
    outputs=outputs,
    files=FILES,
)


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
