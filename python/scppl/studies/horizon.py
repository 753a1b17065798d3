"""``scppl reproduce --study horizon``: PPL and SC-PPL against the preference horizon L.

PPL's broadcast label drifts from the expert's action as L grows and SC-PPL's does not, so
if the correction matters, SC-PPL − PPL should grow with L. Writes ``horizon.md/.csv``,
``fig_horizon.png`` (success and label error against L) and ``horizon_paired.md/.csv``
(SC-PPL − PPL per L on the same routes, paired bootstrap intervals); the L = 2 point is
the main study's runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from scppl import figures, paired, tables
from scppl.studies.outputs import episodes_of
from scppl.studies.runs import SWEEP_SEEDS, Setting
from scppl.studies.study import Finished, PlannedRun, Study
from scppl.studies.sweeps import sweep_plan, sweep_rows

HORIZONS = (1, 2, 4, 8)
DEFAULT_HORIZON = 2
"""The learners' default preference horizon L; the L = 2 sweep point reuses the main runs."""

HORIZON_COLUMNS = {
    "success": "Success rate",
    "label_error": "Label error",
    "mean_cte": "Mean CTE (m)",
}
"""What the horizon table shows per method and L (mean ± std over seeds)."""


def plan(setting: Setting) -> list[PlannedRun]:
    """Method-major, then L, then seed."""
    return sweep_plan(setting, "horizon", HORIZONS, DEFAULT_HORIZON)


def outputs(finished: Finished) -> dict[str, Any]:
    """``results_horizon.json``'s ``horizon`` rows and ``horizon_paired`` gaps."""
    episodes = {s: episodes_of(d) for s, (d, _) in finished.runs.items()}
    rows, gaps = horizon_outputs(finished.out, finished.runs, episodes, finished.route_names)
    return {
        "horizon": rows,
        "horizon_paired": [{"L": h, **dataclasses.asdict(d)} for h, d in gaps],
    }


def horizon_outputs(
    out: Path,
    done: dict[Any, tuple[Path, dict]],
    episodes: Mapping[Any, Sequence[Mapping[str, object]]],
    routes: Sequence[str],
) -> tuple[list[dict], list[tuple[int, paired.PairedDiff]]]:
    """``horizon.md/.csv``, ``fig_horizon.png`` and ``horizon_paired.md/.csv``.

    Args:
        done: each finished run's spec → (run directory, per-seed row).
        episodes: each finished run's spec → its evaluated episodes (``eval.json``).
        routes: the route names every run was evaluated on.

    Returns the table rows and the paired gaps as (L, difference).
    """
    rows = sweep_rows(done, "L", HORIZONS, _horizon_of, HORIZON_COLUMNS)
    title = "Horizon study — PPL vs SC-PPL against the preference horizon L"
    tables.sweep_tables(out / "horizon", title, "L", "L", rows, HORIZON_COLUMNS)
    figures.horizon_study(rows, out / "fig_horizon.png")
    gaps = horizon_paired(episodes, routes)
    tables.write_sweep_paired(out / "horizon_paired", "L", "L", gaps)
    return rows, gaps


def horizon_paired(
    episodes: Mapping[Any, Sequence[Mapping[str, object]]], routes: Sequence[str]
) -> list[tuple[int, paired.PairedDiff]]:
    """SC-PPL − PPL at each L where both were evaluated, in success and route completion."""
    gaps = []
    for h in HORIZONS:
        runs = {
            m: [eps for s, eps in episodes.items() if s.method == m and _horizon_of(s) == h]
            for m in ("sc-ppl", "ppl")
        }
        gaps += [(h, d) for d in paired.compare(runs, routes, pairs=(("sc-ppl", "ppl"),))]
    return gaps


def _horizon_of(spec: Any) -> int:
    return spec.horizon or DEFAULT_HORIZON


STUDY = Study(
    name="horizon",
    option="horizon",
    summary="sweep L ∈ {1,2,4,8} (PPL and SC-PPL)",
    seeds=SWEEP_SEEDS,
    plan=plan,
    outputs=outputs,
    files=(
        "horizon.md",
        "horizon.csv",
        "fig_horizon.png",
        "horizon_paired.md",
        "horizon_paired.csv",
    ),
)
