"""Every study ``scppl reproduce`` knows, by name: :data:`STUDIES`.

Adding a study is one module in :mod:`scppl.studies` with a :class:`~.study.Study` (its
routes, seeds, plan and outputs) and one line here.
"""

from __future__ import annotations

from scppl.studies import ablation, baselines, beta, competence, horizon, long_routes, main
from scppl.studies.runs import RunSpec, Setting
from scppl.studies.study import Study

STUDIES: dict[str, Study] = {
    s.name: s
    for s in (
        main.STUDY,
        horizon.STUDY,
        beta.STUDY,
        ablation.STUDY,
        long_routes.STUDY,
        baselines.STUDY,
        competence.STUDY,
    )
}
"""Each study by :attr:`~.study.Study.name`."""

OPTIONS: tuple[str, ...] = tuple(s.option for s in STUDIES.values() if s.option is not None)
"""``scppl reproduce --study`` choices (no ``--study``: the main study)."""


def study_of(option: str | None) -> Study:
    """The study ``--study option`` runs (``None``: the main study)."""
    if option is None:
        return STUDIES["main"]
    by_option = {s.option: s for s in STUDIES.values() if s.option is not None}
    return by_option[option]


def default_seeds(option: str | None) -> int:
    """``scppl reproduce``'s seeds when ``--seeds`` is not given (the ablation's rows cap
    their own)."""
    return study_of(option).seeds


def run_specs(setting: Setting) -> list[RunSpec]:
    """The training runs ``setting``'s study needs, in execution order."""
    return [p.spec for p in study_of(setting.study).plan(setting)]
