"""What a study is: :class:`Study`, the one shape every entry of
:data:`scppl.studies.registry.STUDIES` has.

A study says where it is evaluated (:attr:`Study.routes`), how many seeds it trains by
default (:attr:`Study.seeds`), which runs it consists of (:attr:`Study.plan`, a list of
:class:`PlannedRun`) and what it writes from them once they have finished
(:attr:`Study.outputs`, from a :class:`Finished`). :mod:`scppl.reproduce` does the rest the
same way for all of them: builds each run's config and directory, runs the missing ones
through :mod:`scppl.jobs`, and writes ``results.json``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scppl.evaluate import Backend
from scppl.heldout import EvalRoute, heldout_routes
from scppl.routes import DEFAULT_ROUTE_SCALE
from scppl.studies.outputs import per_seed
from scppl.studies.runs import Build, RunSpec, Setting


@dataclass(frozen=True)
class PlannedRun:
    """One run of a study's plan.

    Attributes:
        spec: what it trains.
        group: what the study's outputs group it under (the ablation's row; ``None``: its
            spec says it all).
        resolve: for a run whose spec depends on another run's result (the label-matched
            BC reads the SC-PPL centre's D_h): the final spec, or ``None`` while that run
            has not finished; such a run waits for a second wave.
        waits_for: the label of the run ``resolve`` reads (for the message while it waits).
    """

    spec: RunSpec
    group: Any = None
    resolve: Callable[[RunSpec, Setting, Build], RunSpec | None] | None = None
    waits_for: str = ""


@dataclass
class Finished:
    """A study's finished runs, in plan order, with what its outputs need beside them.

    Attributes:
        out: the study's output directory.
        setting: what ``scppl reproduce`` was asked for.
        backend: builds envs, experts and agents (for reference rows, maps, recordings).
        runs: each finished run's spec → (run directory, per-seed row).
        groups: each :attr:`PlannedRun.group` → its finished runs (seed order).
    """

    out: Path
    setting: Setting
    backend: Backend
    runs: dict[RunSpec, tuple[Path, dict]]
    groups: dict[Any, list[tuple[Path, dict]]] = field(default_factory=dict)

    @property
    def route_names(self) -> list[str]:
        """The routes every run was evaluated on."""
        return [r.name for r in self.setting.routes]


def held_out(scale: str | None) -> list[EvalRoute]:
    """The held-out routes at ``--route-scale`` (default :data:`DEFAULT_ROUTE_SCALE`)."""
    return heldout_routes(scale=scale or DEFAULT_ROUTE_SCALE)


def _no_check(setting: Setting) -> None:
    return None


@dataclass(frozen=True)
class Study:
    """One study of :data:`~scppl.studies.registry.STUDIES`.

    Attributes:
        name: the registry's key.
        option: the ``scppl reproduce --study`` value that selects it; ``None`` for the
            main study (no ``--study``) and for a study run as the main study with other
            options (the baselines: ``--methods``).
        summary: one line on what it asks.
        seeds: training seeds 0…N-1 when ``--seeds`` is not given.
        routes: its route pool at a ``--route-scale`` (``None``: not given); ``--routes N``
            and ``--quick`` take the first routes of it.
        plan: its runs, in execution order.
        outputs: writes its tables and figures from the finished runs; returns what
            ``results.json`` holds of them, beside ``setting`` and ``runs``.
        files: what :attr:`outputs` writes under ``--out`` (glob patterns).
        check: refuses a setting the study must not run (ablation: held-out routes).
        run_row: a finished run's per-seed row (default :func:`~.outputs.per_seed`).
        diagnostics: evaluate every run with its diagnostics (:mod:`scppl.fit`) too.
    """

    name: str
    option: str | None
    summary: str
    seeds: int
    plan: Callable[[Setting], list[PlannedRun]]
    outputs: Callable[[Finished], dict[str, Any]]
    files: Sequence[str] = ()
    routes: Callable[[str | None], list[EvalRoute]] = held_out
    check: Callable[[Setting], None] = _no_check
    run_row: Callable[[Path, dict, dict], dict[str, Any]] = per_seed
    diagnostics: bool = False

    @property
    def results_name(self) -> str:
        """``results.json``, or ``results_<option>.json`` for a ``--study``."""
        return "results.json" if self.option is None else f"results_{self.option}.json"
