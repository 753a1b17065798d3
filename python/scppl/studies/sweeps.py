"""What the horizon and β studies share: PPL and SC-PPL trained at each value of one
hyperparameter, one table row per method and value.

Each sweep point at the learners' default is the main study's own runs (its spec leaves
the value at ``None``, so its run directory is theirs).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl import metrics
from scppl.studies.runs import RunSpec, Setting
from scppl.studies.study import PlannedRun
from scppl.tables import DISPLAY

SWEPT_METHODS = ("ppl", "sc-ppl")
"""Both sweeps are of PPL and SC-PPL only."""


def swept_methods(setting: Setting) -> list[str]:
    """:data:`SWEPT_METHODS` in ``--methods`` (which lets two processes split one sweep)."""
    return [m for m in SWEPT_METHODS if m in setting.methods]


def sweep_plan(
    setting: Setting, field: str, values: Sequence[Any], default: Any
) -> list[PlannedRun]:
    """Method-major, then each of ``values`` of the RunSpec ``field`` (``horizon``,
    ``beta``), then seed; the ``default`` point is the main study's own run (``None``)."""
    return [
        PlannedRun(
            RunSpec(
                m,
                s,
                setting.steps,
                route_scale=setting.route_scale,
                expert=setting.expert,
                **{field: None if v == default else v},
            )
        )
        for m in swept_methods(setting)
        for v in values
        for s in range(setting.seeds)
    ]


def sweep_rows(
    done: dict[Any, tuple[Path, dict]],
    key: str,
    values: Sequence[float],
    value_of: Callable[[Any], float],
    columns: Mapping[str, str],
) -> list[dict]:
    """One row per method (PPL, SC-PPL) and swept value: seeds and (mean, std) per column."""
    rows = []
    for method in SWEPT_METHODS:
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
