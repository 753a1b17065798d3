"""The horizon and β studies' outputs: one row per method and swept value, tables, figures.

``scppl reproduce --study horizon`` sweeps the preference horizon L and ``--study beta``
the preference temperature β, for PPL and SC-PPL (:func:`scppl.reproduce.run_specs`);
each point's default value is the main study's own runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl import figures, metrics, paired, tables
from scppl.tables import DISPLAY

HORIZONS = (1, 2, 4, 8)
DEFAULT_HORIZON = 2
"""The learners' default preference horizon L; the L = 2 sweep point reuses the main runs."""
BETAS = (0.1, 1.0, 10.0)
DEFAULT_BETA = 0.1
"""The learners' default preference temperature β; the β = 0.1 point reuses the main runs."""


HORIZON_COLUMNS = {
    "success": "Success rate",
    "label_error": "Label error",
    "mean_cte": "Mean CTE (m)",
}
"""What the horizon table shows per method and L (mean ± std over seeds)."""

BETA_COLUMNS = {
    "success": "Success rate",
    "route_completion": "Route completion",
    "mean_cte": "Mean CTE (m)",
    "pref_loss": "Final preference loss",
    "expert_data_percentage": "Expert data (%)",
}
"""What the β table shows per method and β (mean ± std over seeds)."""


def horizon_outputs(
    out: Path,
    done: dict[Any, tuple[Path, dict]],
    episodes: Mapping[Any, Sequence[Mapping[str, object]]],
    routes: Sequence[str],
) -> tuple[list[dict], list[tuple[int, paired.PairedDiff]]]:
    """``horizon.md/.csv``, ``fig_horizon.png`` (success and label error against L) and
    ``horizon_paired.md/.csv`` (SC-PPL − PPL per L on the same routes).

    Args:
        done: each finished run's spec → (run directory, per-seed row).
        episodes: each finished run's spec → its evaluated episodes (``eval.json``).
        routes: the route names every run was evaluated on.

    Returns the table rows and the paired gaps as (L, difference).
    """
    rows = _sweep_rows(done, "L", HORIZONS, _horizon_of, HORIZON_COLUMNS)
    title = "Horizon study — PPL vs SC-PPL against the preference horizon L"
    tables.sweep_tables(out / "horizon", title, "L", "L", rows, HORIZON_COLUMNS)
    figures.horizon_study(rows, out / "fig_horizon.png")
    gaps = horizon_paired(episodes, routes)
    tables.write_sweep_paired(out / "horizon_paired", "L", "L", gaps)
    return rows, gaps


def horizon_paired(
    episodes: Mapping[Any, Sequence[Mapping[str, object]]], routes: Sequence[str]
) -> list[tuple[int, paired.PairedDiff]]:
    """SC-PPL − PPL at each L where both were evaluated, in success and route completion.

    The horizon study's question: PPL's broadcast label drifts from the expert's action as L
    grows and SC-PPL's does not, so if the correction matters, this gap should grow with L.
    """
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


def beta_outputs(out: Path, done: dict[Any, tuple[Path, dict]]) -> list[dict]:
    """``beta.md/.csv`` and ``fig_beta.png``: success, CTE and preference loss against β."""
    rows = _sweep_rows(
        done, "beta", BETAS, lambda s: DEFAULT_BETA if s.beta is None else s.beta, BETA_COLUMNS
    )
    title = "β study — PPL vs SC-PPL against the preference temperature β"
    tables.sweep_tables(out / "beta", title, "beta", "β", rows, BETA_COLUMNS)
    figures.beta_study(rows, out / "fig_beta.png")
    return rows


def _sweep_rows(
    done: dict[Any, tuple[Path, dict]],
    key: str,
    values: Sequence[float],
    value_of: Callable[[Any], float],
    columns: Mapping[str, str],
) -> list[dict]:
    """One row per method (PPL, SC-PPL) and swept value: seeds and (mean, std) per column."""
    rows = []
    for method in ("ppl", "sc-ppl"):
        for v in values:
            per_seed = [
                row for s, (_, row) in done.items() if s.method == method and value_of(s) == v
            ]
            if not per_seed:
                continue
            a = metrics.aggregate(per_seed)
            rows.append(
                {
                    "method": DISPLAY[method],
                    key: v,
                    "seeds": len(per_seed),
                    **{k: a.get(k, (np.nan, np.nan)) for k in columns},
                }
            )
    return rows
