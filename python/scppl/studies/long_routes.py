"""``scppl reproduce --study long-routes``: the main study on the 50 long held-out routes.

The same runs and outputs as :mod:`scppl.studies.main` (methods × seeds, BC's curve, the
expert's and the blind agent's rows, Tables I and II …), three seeds by default, on
:func:`scppl.heldout.long_heldout_routes` at the ``long`` route scale whatever
``--route-scale`` says; ``results_long-routes.json``. The committed study is
``results/long-routes``.
"""

from __future__ import annotations

import dataclasses

from scppl.heldout import EvalRoute, long_heldout_routes
from scppl.studies import main
from scppl.studies.runs import SWEEP_SEEDS


def routes(scale: str | None) -> list[EvalRoute]:
    """The 50 long held-out routes (``--route-scale`` does not apply)."""
    return long_heldout_routes()


STUDY = dataclasses.replace(
    main.STUDY,
    name="long-routes",
    option="long-routes",
    summary="the main study on the 50 long held-out routes",
    seeds=SWEEP_SEEDS,
    routes=routes,
)
