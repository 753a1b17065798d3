"""``scppl reproduce --study ablation``: one factor at a time around the chosen configuration.

Writes ``ablation.md/.csv`` and ``fig_ablation.png`` (``results_ablation.json``).

Every row trains on the training routes and is scored on the **validation** routes
(:func:`scppl.heldout.validation_routes`); the held-out routes are never read here, so the
choices this study supports can be evaluated on them once, afterwards. The centre is the
training defaults of :class:`scppl.train.TrainConfig`; each other row changes one thing.

Rows run seed-major in :data:`ROWS` order (every row's seed 0 first, takeover rows early),
so an interrupted study has already measured one seed of the most telling rows.

Each row is compared with its method's centre (the centres with BC's) on the same routes:
:func:`paired_to_reference` gives the success gap with a paired bootstrap interval over
routes and seeds (:mod:`scppl.paired`), so a row is called better or worse only where that
interval excludes 0.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scppl import figures, metrics, paired, tables
from scppl.algorithms.registry import REGISTRY
from scppl.heldout import EvalRoute, check_selection_routes, validation_routes
from scppl.studies.outputs import episodes_of, per_seed
from scppl.studies.runs import SWEEP_SEEDS, Build, RunSpec, Setting, matched_overrides
from scppl.studies.study import Finished, PlannedRun, Study

CENTER_SEEDS = SWEEP_SEEDS
"""Seeds of the chosen configuration (SC-PPL's centre row): 3."""
ROW_SEEDS = 2
"""Seeds of every other row."""


@dataclass(frozen=True)
class AblationRow:
    """One row: a method and the config fields it changes from the centre.

    Attributes:
        key: short id, part of the run directory's name.
        method: registry name.
        factor: what the row varies (``centre``, ``takeover``, ``objective``, …).
        description: the table's wording.
        overrides: ``(TrainConfig field, value)`` pairs.
        seeds: training seeds 0…seeds−1 (capped by the study's ``--seeds``).
        label_matched: BC on as many expert steps as the SC-PPL centre's D_h at the same
            seed, with the centre's gradient-step count.
    """

    key: str
    method: str
    factor: str
    description: str
    overrides: tuple[tuple[str, Any], ...] = ()
    seeds: int = ROW_SEEDS
    label_matched: bool = False


_LOOKAHEAD = (("takeover", "lookahead"),)

ROWS: tuple[AblationRow, ...] = (
    AblationRow("centre", "sc-ppl", "centre", "chosen configuration", seeds=CENTER_SEEDS),
    AblationRow("centre", "bc", "centre", "BC, 20K expert steps"),
    AblationRow("centre", "ppl", "centre", "chosen configuration"),
    AblationRow(
        "study-cfg",
        "sc-ppl",
        "reading",
        "the study's reading (study objective, study pairs, lookahead rule, latch 5)",
        (("pref_objective", "study"), ("pairs", "study"), *_LOOKAHEAD, ("latch_steps", 5)),
    ),
    *(
        AblationRow(
            f"latch{n}",
            "sc-ppl",
            "takeover",
            f"lookahead rule (H = 5), latch {n}",
            (*_LOOKAHEAD, ("latch_steps", n)),
        )
        for n in (5, 10, 20)
    ),
    AblationRow(
        "latch5-nostall",
        "sc-ppl",
        "takeover",
        "lookahead rule, latch 5, no stall trigger",
        (*_LOOKAHEAD, ("latch_steps", 5), ("min_progress_mps", 0.0)),
    ),
    AblationRow(
        "matched",
        "bc",
        "labels",
        "BC on as many expert labels as SC-PPL's D_h",
        (),
        label_matched=True,
    ),
    AblationRow("study-pairs", "sc-ppl", "pairs", "study pairs (one state)", (("pairs", "study"),)),
    *(
        AblationRow(f"obj-{o}", m, "objective", f"{o} objective", (("pref_objective", o),))
        for m in ("sc-ppl", "ppl")
        for o in ("study", "dpo", "ipo", "slic")
    ),
    AblationRow("bc-only", "sc-ppl", "loss", "BC loss only (λ = 0)", (("pref_weight", 0.0),)),
    AblationRow("pref-only", "sc-ppl", "loss", "preference loss only", (("bc_weight", 0.0),)),
    AblationRow("rand-pos", "sc-ppl", "labels", "random a⁺", (("pair_ablation", "random-pos"),)),
    AblationRow("rand-neg", "sc-ppl", "labels", "random a⁻", (("pair_ablation", "random-neg"),)),
    *(
        AblationRow(f"beta{b:g}", "sc-ppl", "beta", f"β = {b:g}", (("beta", b),))
        for b in (1.0, 10.0)
    ),
    *(
        AblationRow(
            "budget5x",
            m,
            "budget",
            "5× gradient samples (update every 10 steps)",
            (("update_every", 10),),
        )
        for m in ("sc-ppl", "bc")
    ),
)
"""The study's rows, in run order within each seed."""


def row_label(row: AblationRow) -> str:
    """``sc-ppl/latch10``-style name of a row."""
    return f"{row.method}/{row.key}"


COLUMNS = {
    "success": "Success",
    "route_completion": "Route completion",
    "expert_data_percentage": "Expert data (%)",
    "dh_labels": "D_h labels",
    "pref_acc": "Pref. accuracy",
    "v_jitter": "V-jitter (m/s²)",
}
"""What the ablation table shows per row (mean ± std over seeds)."""


def per_seed_extras(summary: Mapping[str, Any]) -> dict[str, float]:
    """Row values a run's ``summary.json`` holds (NaN where the method has none)."""
    sizes = summary.get("buffer_sizes") or {}
    losses = summary.get("final_losses") or {}
    method = REGISTRY.get(summary.get("method", ""))
    # an expert that always drives (BC) labels every step, whether or not it keeps a D_h
    every_step = method is not None and not method.human_in_the_loop
    dh = sizes.get("D_h", summary.get("total_steps") if every_step else None)
    return {
        "dh_labels": float(dh) if dh is not None else np.nan,
        "pref_acc": float(losses.get("pref_acc", np.nan)),
    }


def reference_label(row: AblationRow) -> str | None:
    """The row ``row`` is compared with: its method's centre; a centre with BC's centre."""
    if row.key != "centre":
        return f"{row.method}/centre"
    return None if row.method == "bc" else "bc/centre"


def paired_to_reference(
    episodes: Mapping[AblationRow, Sequence[Sequence[Mapping[str, object]]]],
    routes: Sequence[str],
    reference: Callable[[AblationRow], str | None] = reference_label,
    extra: Mapping[str, Sequence[Sequence[Mapping[str, object]]]] | None = None,
    metric: str = "success",
) -> dict[AblationRow, paired.PairedDiff]:
    """``metric`` (success) of each row minus its ``reference`` row's, paired over routes.

    Args:
        episodes: ``{row: [episodes of seed 0, episodes of seed 1, …]}`` (``eval.json``).
        routes: the validation route names every run was evaluated on.
        reference: the label of the row a row is compared with (``None``: none).
        extra: further references by label that are not rows (the blind rule).

    Rows whose reference has no finished run are left out.
    """
    by_label = {row_label(r): runs for r, runs in episodes.items() if runs}
    by_label.update({k: v for k, v in (extra or {}).items() if v})
    out = {}
    for row, runs in episodes.items():
        ref = reference(row)
        if not runs or ref is None or ref not in by_label:
            continue
        label = row_label(row)
        (diff,) = paired.compare(
            {label: runs, ref: by_label[ref]}, routes, pairs=[(label, ref)], metrics=[metric]
        )
        out[row] = diff
    return out


def table_rows(
    done: Mapping[AblationRow, Sequence[Mapping[str, Any]]],
    diffs: Mapping[AblationRow, paired.PairedDiff] | None = None,
    order: Sequence[AblationRow] = ROWS,
    columns: Mapping[str, str] = COLUMNS,
    completion: Mapping[AblationRow, paired.PairedDiff] | None = None,
) -> list[dict[str, Any]]:
    """One entry per row of ``order`` with results: label, factor, seeds, (mean, std) per
    column and, where ``diffs`` has the row, its paired success gap to its reference (``vs``,
    ``delta``: (mean, lo, hi), ``verdict``); with ``completion``, also its route-completion
    gap (``delta_completion``)."""
    rows = []
    for row in order:
        per_seed = list(done.get(row, ()))
        if not per_seed:
            continue
        agg = metrics.aggregate(per_seed)
        d = (diffs or {}).get(row)
        rows.append(
            {
                "row": row_label(row),
                "method": row.method,
                "factor": row.factor,
                "description": row.description,
                "seeds": len(per_seed),
                "success_per_seed": [float(r.get("success", np.nan)) for r in per_seed],
                **{k: agg.get(k, (np.nan, np.nan)) for k in columns},
                "vs": d.b if d else "",
                "delta": (d.mean, d.lo, d.hi) if d else (np.nan, np.nan, np.nan),
                "verdict": _verdict(d) if d else "",
            }
        )
        if completion is not None:
            c = completion.get(row)
            rows[-1]["delta_completion"] = (c.mean, c.lo, c.hi) if c else (np.nan,) * 3
    return rows


def _verdict(d: paired.PairedDiff) -> str:
    """:attr:`~scppl.paired.PairedDiff.verdict` in the row's terms: better, worse, or neither."""
    return {1: "better", -1: "worse", 0: "no decision"}[d.sign]


def _interval_cell(delta: tuple[float, float, float]) -> str:
    mean, lo, hi = delta
    return "—" if np.isnan(mean) else f"{mean:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def _delta_cell(r: Mapping[str, Any]) -> str:
    cell = _interval_cell(r["delta"])
    return cell if cell == "—" else f"{cell} vs {r['vs']}: {r['verdict']}"


def write_outputs(
    out: Path,
    rows: list[dict[str, Any]],
    routes: int,
    name: str = "ablation",
    columns: Mapping[str, str] = COLUMNS,
    marks: Mapping[str, float] | None = None,
) -> None:
    """``NAME.md``, ``NAME.csv`` and ``fig_NAME.png`` (``name``: ablation, competence) of
    :func:`table_rows` made with the same ``columns``."""
    head = ["Row", "Factor", "Description", "Seeds"]
    with_completion = any("delta_completion" in r for r in rows)
    tail = ["Δ success"] + (["Δ route completion"] if with_completion else [])
    tables.write_md(
        out / f"{name}.md",
        f"{name.capitalize()} — validation success on {routes} routes (mean ± std over seeds; "
        "Δ success: paired, 95 % bootstrap interval over routes and seeds)",
        head + list(columns.values()) + tail,
        [
            [r["row"], r["factor"], r["description"], str(r["seeds"])]
            + [tables.fmt(r[k], 0 if k == "dh_labels" else 2) for k in columns]
            + [_delta_cell(r)]
            + ([_interval_cell(r["delta_completion"])] if with_completion else [])
            for r in rows
        ],
    )
    tables.write_csv(
        out / f"{name}.csv",
        ["row", "factor", "description", "seeds"]
        + [f"{k}_{s}" for k in columns for s in ("mean", "std")]
        + ["vs", "delta_success", "delta_lo", "delta_hi", "verdict"]
        + (["delta_completion", "delta_completion_lo", "delta_completion_hi"] * with_completion),
        [
            [
                r["row"],
                r["factor"],
                r["description"],
                r["seeds"],
                *(v for k in columns for v in r[k]),
                r["vs"],
                *r["delta"],
                r["verdict"],
                *(r["delta_completion"] if with_completion else ()),
            ]
            for r in rows
        ],
    )
    if name == "ablation":
        figures.ablation_bars(rows, out / "fig_ablation.png")
    else:
        title = f"{name.capitalize()} factors"
        figures.factor_effects(rows, out / f"fig_{name}.png", title, marks)


def routes(scale: str | None) -> list[EvalRoute]:
    """The validation routes at the long scale, whatever ``--route-scale`` says: the study
    began on long routes and finished on them, so its rows stay comparable."""
    return validation_routes(scale="long")


def check(setting: Setting) -> None:
    """Choices are never made on held-out routes."""
    check_selection_routes(setting.routes)


def ablation_specs(
    setting: Setting, rows: Sequence[AblationRow] = ROWS
) -> list[tuple[RunSpec, AblationRow]]:
    """The runs of ``rows`` (the ablation's, or another one-factor study's), seed-major,
    each with its row (``--methods`` and ``--rows`` filter rows)."""
    return [
        (
            RunSpec(
                row.method,
                seed,
                setting.steps,
                overrides=row.overrides,
                tag="" if row.key == "centre" else row.key,
                route_scale=setting.route_scale,
                expert=setting.expert,
            ),
            row,
        )
        for seed in range(setting.seeds)
        for row in rows
        if seed < min(row.seeds, setting.seeds)
        and row.method in setting.methods
        and (setting.rows is None or row_label(row) in setting.rows)
    ]


def plan(setting: Setting) -> list[PlannedRun]:
    """:func:`ablation_specs`, each run grouped under its row; the label-matched BC waits
    for the SC-PPL centre at its seed (:func:`label_matched`)."""
    return [
        PlannedRun(spec, row, label_matched, f"sc-ppl-s{spec.seed}")
        if row.label_matched
        else PlannedRun(spec, row)
        for spec, row in ablation_specs(setting)
    ]


def label_matched(spec: RunSpec, setting: Setting, build: Build) -> RunSpec | None:
    """The label-matched BC run: as many expert steps as the SC-PPL centre's D_h at the same
    seed (read from its finished run), or ``None`` while that run has not finished."""
    centre = RunSpec(
        "sc-ppl", spec.seed, setting.steps, route_scale=setting.route_scale, expert=spec.expert
    )
    _, centre_dir, _ = build(centre, Path(setting.out) / "runs")
    summary_path, config_path = centre_dir / "summary.json", centre_dir / "config.json"
    if not summary_path.exists():
        return None
    dh = per_seed_extras(json.loads(summary_path.read_text()))["dh_labels"]
    every = (
        json.loads(config_path.read_text()).get("update_every", 50) if config_path.exists() else 50
    )
    if np.isnan(dh):
        return None
    over = matched_overrides(int(dh), setting.steps, int(every))
    return dataclasses.replace(spec, overrides=over)


def run_row(run_dir: Path, evaluation: dict, summary: dict) -> dict[str, Any]:
    """:func:`~scppl.studies.outputs.per_seed` with :func:`per_seed_extras`."""
    row = per_seed(run_dir, evaluation, summary)
    row.update(per_seed_extras(summary))
    return row


def outputs(finished: Finished) -> dict[str, Any]:
    """``results_ablation.json``'s ``ablation`` rows, with their paired gaps."""
    groups = finished.groups
    diffs = paired_to_reference(
        {row: [episodes_of(d) for d, _ in runs] for row, runs in groups.items()},
        finished.route_names,
    )
    rows = table_rows({row: [r for _, r in runs] for row, runs in groups.items()}, diffs)
    write_outputs(finished.out, rows, len(finished.setting.routes))
    return {"ablation": rows}


STUDY = Study(
    name="ablation",
    option="ablation",
    summary="one factor at a time around the defaults, on the validation routes",
    seeds=SWEEP_SEEDS,
    plan=plan,
    outputs=outputs,
    files=("ablation.md", "ablation.csv", "fig_ablation.png"),
    routes=routes,
    check=check,
    run_row=run_row,
)
