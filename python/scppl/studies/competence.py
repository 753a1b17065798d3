"""``scppl reproduce --study competence``: what stops imitation at half the expert (issue #32).

Writes ``competence.md/.csv`` and ``fig_competence.png`` (``results_competence.json``).

One factor at a time around the training defaults, for BC and SC-PPL (PPL's centre beside
them), every row trained on the training routes and scored on the **validation** routes of
the ``blocked`` benchmark (:func:`scppl.heldout.validation_routes`), 3 seeds a row. The
factors are those the measurements pointed at: the gradient budget, proprioception (wheel
odometry and the previous action), random-shift image augmentation, the number of training
terrains, DART's noisy expert driving (BC) and the takeover's hold (SC-PPL).

Every run is evaluated with its diagnostics (:mod:`scppl.fit`: the open-loop fit on expert
states and success on its own training routes), which the table shows beside success.

Comparisons, of success and of route completion (which still moves where success sits at
the floor), are paired over routes and seeds (:mod:`scppl.paired`): a factor row against its
method's centre, SC-PPL's and PPL's centres against BC's, and BC's centre against the blind
rule (:mod:`scppl.studies.references`, its speed chosen on the same validation routes), so a
row is better or worse only where its interval excludes 0.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scppl.heldout import EvalRoute, validation_routes
from scppl.routes import DEFAULT_ROUTE_SCALE
from scppl.studies import ablation
from scppl.studies.ablation import AblationRow
from scppl.studies.outputs import episodes_of
from scppl.studies.references import blind_reference
from scppl.studies.runs import SWEEP_SEEDS, Setting
from scppl.studies.study import Finished, PlannedRun, Study

SEEDS = SWEEP_SEEDS
"""Seeds of every row: 3."""
BLIND = "blind rule"
"""The label BC's centre is compared with."""
TARGET = 0.30
"""Issue #32's bar: BC's validation success at least the blind rule's + 0.30."""

_COMMON: tuple[tuple[str, str, str, tuple[tuple[str, Any], ...]], ...] = (
    ("budget16k", "budget", "16K gradient steps (update every 10 steps)", (("update_every", 10),)),
    (
        "proprio",
        "proprioception",
        "wheel odometry and the previous action (a fifth observation entry)",
        (("proprioception", True),),
    ),
    (
        "odometry",
        "proprioception",
        "wheel odometry only (proprioception without the previous action)",
        (("proprioception", True), ("previous_action", False)),
    ),
    ("shift4", "augmentation", "random-shift camera augmentation (pad 4)", (("image_shift", 4),)),
    (
        "terrains64",
        "terrains",
        "64 training terrains instead of 8 (episodes cycle route-major)",
        (("train_terrain_seeds", tuple(range(64))),),
    ),
)

ROWS: tuple[AblationRow, ...] = (
    AblationRow("centre", "bc", "centre", "BC at the defaults", seeds=SEEDS),
    *(AblationRow(k, "bc", f, d, o, seeds=SEEDS) for k, f, d, o in _COMMON),
    *(
        AblationRow(
            key,
            "bc",
            "dart",
            f"DART: noise σ = {sigma} (m/s, rad/s) on the expert's driving, clean labels",
            (("dart_noise", sigma),),
            seeds=SEEDS,
        )
        for key, sigma in (("dart", 0.3), ("dart0.6", 0.6))
    ),
    AblationRow(
        "dart-budget16k",
        "bc",
        "combination",
        "DART σ = 0.3 with 16K gradient steps (the one factor that moved success, with the "
        "budget that restores the open-loop fit DART costs)",
        (("dart_noise", 0.3), ("update_every", 10)),
        seeds=SEEDS,
    ),
    AblationRow("centre", "sc-ppl", "centre", "SC-PPL at the defaults", seeds=SEEDS),
    AblationRow("centre", "ppl", "centre", "PPL at the defaults", seeds=SEEDS),
    *(AblationRow(k, "sc-ppl", f, d, o, seeds=SEEDS) for k, f, d, o in _COMMON),
    AblationRow(
        "lambda0",
        "sc-ppl",
        "loss",
        "preference term off (λ = 0): BC on the takeover labels D_h only",
        (("pref_weight", 0.0),),
        seeds=SEEDS,
    ),
    AblationRow(
        "hold20",
        "sc-ppl",
        "takeover",
        "takeover decided every 20 steps (held 20) instead of 10",
        (("decide_every", 20),),
        seeds=SEEDS,
    ),
)
"""The study's rows, in run order within each seed (BC's first: it is the cheapest)."""


def reference_label(row: AblationRow) -> str | None:
    """A factor row → its method's centre; a learner's centre → BC's; BC's → the blind rule."""
    if row.key != "centre":
        return f"{row.method}/centre"
    return BLIND if row.method == "bc" else "bc/centre"


def routes(scale: str | None) -> list[EvalRoute]:
    """The validation routes at ``--route-scale`` (default: the ``blocked`` benchmark)."""
    return validation_routes(scale=scale or DEFAULT_ROUTE_SCALE)


def plan(setting: Setting) -> list[PlannedRun]:
    """Every row's runs, seed-major (``--methods`` and ``--rows`` filter rows)."""
    return [PlannedRun(spec, row) for spec, row in ablation.ablation_specs(setting, ROWS)]


def run_row(run_dir: Path, evaluation: dict, summary: dict) -> dict[str, Any]:
    """The ablation's per-seed row with the run's diagnostics (NaN where it has none)."""
    row = ablation.run_row(run_dir, evaluation, summary)
    diag = evaluation.get("diagnostics") or {}
    fit = (diag.get("open_loop") or {}).get("validation") or {}
    row["fit_w_corr"] = float(fit.get("w_corr", float("nan")))
    row["fit_v_corr"] = float(fit.get("v_corr", float("nan")))
    row["train_success"] = float(diag.get("train_success", float("nan")))
    return row


COLUMNS = {
    "success": "Success",
    "route_completion": "Route completion",
    "train_success": "Success on its training routes",
    "fit_v_corr": "Fit r(v), validation",
    "fit_w_corr": "Fit r(ω), validation",
    "expert_data_percentage": "Expert data (%)",
}
"""What the competence table shows per row (mean ± std over seeds)."""


def outputs(finished: Finished) -> dict[str, Any]:
    """``results_competence.json``'s rows with their paired gaps, and the blind rule's row."""
    setting, groups = finished.setting, finished.groups
    extra, blind = {}, None
    if setting.blind_row:
        choice, blind = blind_reference(finished.out, setting, finished.backend)
        extra[BLIND] = [episodes_of(blind.run_dir)]
    episodes = {row: [episodes_of(d) for d, _ in runs] for row, runs in groups.items()}
    diffs, completion = (
        ablation.paired_to_reference(
            episodes, finished.route_names, reference=reference_label, extra=extra, metric=m
        )
        for m in ("success", "route_completion")
    )
    rows = ablation.table_rows(
        {row: [r for _, r in runs] for row, runs in groups.items()},
        diffs,
        order=ROWS,
        columns=COLUMNS,
        completion=completion,
    )
    marks = {}
    if blind is not None:
        level = float(blind.evaluation["summary"].get("success") or 0.0)
        marks = {f"blind rule {blind.speed} m/s": level, "target: blind + 0.30": level + TARGET}
    ablation.write_outputs(
        finished.out, rows, len(setting.routes), name="competence", columns=COLUMNS, marks=marks
    )
    result: dict[str, Any] = {"competence": rows}
    if blind is not None:
        result["blind"] = {**choice, "success": blind.evaluation["summary"].get("success")}
    return result


STUDY = Study(
    name="competence",
    option="competence",
    summary="what stops imitation: one factor at a time for BC and SC-PPL, validation routes",
    seeds=SEEDS,
    plan=plan,
    outputs=outputs,
    files=("competence.md", "competence.csv", "fig_competence.png"),
    routes=routes,
    check=ablation.check,
    run_row=run_row,
    diagnostics=True,
)
