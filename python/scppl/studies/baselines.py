"""The optional baselines (HG-DAgger, ThriftyDAgger, PVP) beside PPL and SC-PPL.

Not a ``--study`` of its own: it is the main study (:mod:`scppl.studies.main`) run with
other ``--methods``, one seed and no expert row, at the ``study`` route scale, as the
committed ``results/baselines`` was (see its PROVENANCE.md)::

    scppl reproduce --methods hg-dagger thrifty-dagger pvp ppl sc-ppl --seeds 1 \\
        --no-expert --route-scale study --expert path --out results/baselines

:func:`setting` is that command's :class:`~scppl.studies.runs.Setting`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from scppl.algorithms.registry import REGISTRY
from scppl.heldout import EvalRoute
from scppl.studies import main
from scppl.studies.runs import Setting
from scppl.studies.study import held_out

BASELINES = tuple(m.name for m in REGISTRY.values() if m.optional)
"""The registry's optional methods: ``scppl reproduce`` runs them only when named."""
METHODS = (*BASELINES, "ppl", "sc-ppl")
"""What the baselines are compared with: themselves and the two preference learners."""
SEEDS = 1
ROUTE_SCALE = "study"


def routes(scale: str | None) -> list[EvalRoute]:
    """The held-out routes, at the ``study`` scale unless ``--route-scale`` says otherwise."""
    return held_out(scale or ROUTE_SCALE)


def setting(out: Path = Path("results/baselines"), **kw: Any) -> Setting:
    """The committed study's setting (``kw`` overrides any field, e.g. ``expert="path"``)."""
    values: dict[str, Any] = {
        "out": out,
        "seeds": SEEDS,
        "methods": METHODS,
        "routes": routes(None),
        "expert_row": False,
    }
    return Setting(**{**values, **kw})


STUDY = dataclasses.replace(
    main.STUDY,
    name="baselines",
    option=None,
    summary="HG-DAgger, ThriftyDAgger and PVP beside PPL and SC-PPL (the main study's "
    "runs and outputs with --methods)",
    seeds=SEEDS,
    routes=routes,
)
