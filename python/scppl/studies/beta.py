"""``scppl reproduce --study beta``: PPL and SC-PPL against the preference temperature β.

Writes ``beta.md/.csv`` and ``fig_beta.png`` (success, CTE and preference loss against β);
the β = 0.1 point is the main study's runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scppl import figures, tables
from scppl.studies.runs import SWEEP_SEEDS, Setting
from scppl.studies.study import Finished, PlannedRun, Study
from scppl.studies.sweeps import sweep_plan, sweep_rows

BETAS = (0.1, 1.0, 10.0)
DEFAULT_BETA = 0.1
"""The learners' default preference temperature β; the β = 0.1 point reuses the main runs."""

BETA_COLUMNS = {
    "success": "Success rate",
    "route_completion": "Route completion",
    "mean_cte": "Mean CTE (m)",
    "pref_loss": "Final preference loss",
    "expert_data_percentage": "Expert data (%)",
}
"""What the β table shows per method and β (mean ± std over seeds)."""


def plan(setting: Setting) -> list[PlannedRun]:
    """Method-major, then β, then seed."""
    return sweep_plan(setting, "beta", BETAS, DEFAULT_BETA)


def outputs(finished: Finished) -> dict[str, Any]:
    """``results_beta.json``'s ``beta`` rows."""
    return {"beta": beta_outputs(finished.out, finished.runs)}


def beta_outputs(out: Path, done: dict[Any, tuple[Path, dict]]) -> list[dict]:
    """``beta.md/.csv`` and ``fig_beta.png``: success, CTE and preference loss against β."""
    rows = sweep_rows(
        done, "beta", BETAS, lambda s: DEFAULT_BETA if s.beta is None else s.beta, BETA_COLUMNS
    )
    title = "β study — PPL vs SC-PPL against the preference temperature β"
    tables.sweep_tables(out / "beta", title, "beta", "β", rows, BETA_COLUMNS)
    figures.beta_study(rows, out / "fig_beta.png")
    return rows


STUDY = Study(
    name="beta",
    option="beta",
    summary="sweep β ∈ {0.1,1,10} (PPL and SC-PPL)",
    seeds=SWEEP_SEEDS,
    plan=plan,
    outputs=outputs,
    files=("beta.md", "beta.csv", "fig_beta.png"),
)
