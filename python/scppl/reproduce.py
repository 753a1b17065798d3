"""``scppl reproduce``: train every method × seed, evaluate, and write the study's outputs.

Layout under ``--out`` (default ``results/``)::

    runs/<method>-s<seed>[-L<l>|-b<β>]-<hash>/  one training run each (summary.json, eval.json, …)
    runs/expert-<hash>/                   the expert on the same routes (reference row)
    runs/blind-v<speed>-<hash>/           the blind agent at each candidate speed on the
                                          validation routes, and the chosen one on the study's
    table1.md/.csv  table2.md/.csv        Table I and Table II, mean ± std over seeds
    paired.md/.csv                        paired bootstrap intervals of the study's gaps
    fig_label_efficiency.png              success against expert labels (BC's curve)
    cost.md/.csv                          process time per method and in all
    fig2_terrain_<seed>.png               elevation map of each evaluation terrain
    fig3_success.png fig4_cte.png fig5_jitter.png fig6_radar.png
    recordings/<method>.rrd               one rerun recording per method, same route
    horizon.md/.csv fig_horizon.png       with --study horizon (results_horizon.json)
    horizon_paired.md/.csv                SC-PPL − PPL per L, paired bootstrap intervals
    beta.md/.csv fig_beta.png             with --study beta (results_beta.json)
    ablation.md/.csv fig_ablation.png     with --study ablation, on validation routes
                                          (results_ablation.json; see scppl.studies.ablation)
    competence.md/.csv fig_competence.png with --study competence, on validation routes
                                          (results_competence.json; scppl.studies.competence)
    results.json                          everything above as data, plus the setting
                                          (results_<study>.json with --study)

A run directory's name ends in a hash of its training configuration, so a rerun
finds finished runs and does only what is missing (an interrupted run resumes;
evaluation is redone only when the route set changed). Each run is one unit of work of
:mod:`scppl.jobs`, run in this process (``--backend processes``, the default) or as Ray
tasks (``--backend ray``, locally or on a cluster with ``--address``): both use the same
run directories, so a study stopped on one resumes on either.

Every study is the same loop here: :func:`reproduce` looks the study up in
:data:`scppl.studies.registry.STUDIES`, checks the setting, plans its runs, runs the
missing ones through :mod:`scppl.jobs`, and lets the study write its outputs.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from scppl.errors import ConfigError
from scppl.evaluate import Backend
from scppl.expert.expert import DEFAULT_EXPERT, EXPERT_KINDS
from scppl.jobs import (
    BACKENDS,
    Cluster,
    TrainFn,
    Unit,
    UnitResult,
    check_reachable,
    default_train,
    is_finished,
    run_units,
)
from scppl.machine import cpu_model
from scppl.routes import ROUTE_SCALES
from scppl.studies import ablation, competence
from scppl.studies.registry import OPTIONS, STUDIES, study_of
from scppl.studies.runs import ALL_METHODS, METHODS, Build, RunSpec, Setting, build_config
from scppl.studies.study import Finished, PlannedRun

QUICK_STEPS = 300
QUICK_ROUTES = 2


def _git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _build_threaded(
    build: Build, threads: int, spec: RunSpec, runs_dir: Path
) -> tuple[Any, Path, str]:
    """``build`` of the spec with ``threads`` torch threads for its gradient updates: a
    field of the run's config, so of its hash (a thread count can change the floats)."""
    return build(
        dataclasses.replace(spec, overrides=(*spec.overrides, ("num_threads", threads))),
        runs_dir,
    )


def reproduce(
    setting: Setting,
    *,
    train_fn: TrainFn = default_train,
    backend: Backend | None = None,
    build: Build = build_config,
) -> dict:
    """Train, evaluate and tabulate everything ``setting`` asks for; returns ``results.json``."""
    if setting.address is not None and setting.sweep_backend != "ray":
        raise ConfigError(f"--address {setting.address} needs --backend ray")
    if setting.cpus_per_run < 1:
        raise ConfigError(f"--cpus-per-run must be >= 1, got {setting.cpus_per_run}")
    if setting.address is not None:
        check_reachable(setting.address)  # before torch loads: a typo fails in seconds
    if backend is None:
        backend = Backend(expert=setting.expert)
    out = Path(setting.out)
    if setting.sweep_backend == "ray":
        out = out.resolve()  # a Ray worker's working directory is not ours
    (out / "runs").mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    study = study_of(setting.study)
    study.check(setting)
    planned = study.plan(setting)
    if setting.cpus_per_run != 1:
        build = functools.partial(_build_threaded, build, setting.cpus_per_run)
    ran = _run(planned, setting, out, build, train_fn, backend, study.diagnostics)
    finished = Finished(out, setting, backend, runs={})
    for i in sorted(ran):  # plan order, whichever order the runs finished in
        spec, run_dir, outcome = ran[i]
        if outcome is None:
            continue
        row = study.run_row(run_dir, outcome.evaluation, outcome.summary)
        finished.runs[spec] = (run_dir, row)
        if planned[i].group is not None:
            finished.groups.setdefault(planned[i].group, []).append((run_dir, row))
    result: dict[str, Any] = {
        "setting": {
            "seeds": setting.seeds,
            "steps": setting.steps,
            "quick": setting.quick,
            "study": setting.study,
            "routes": [r.name for r in setting.routes],
            "route_scale": setting.route_scale,
            "git_commit": _git_commit(),
            "machine": platform.platform(),
            "processor": cpu_model(),
        },
        "runs": {
            s.label: {"dir": str(d.relative_to(out)), **row}
            for s, (d, row) in finished.runs.items()
        },
    }
    result.update(study.outputs(finished))
    result["setting"]["wall_time_s"] = round(time.perf_counter() - start, 1)
    (out / study.results_name).write_text(json.dumps(result, indent=2, default=_json_default))
    return result


def _run(
    planned: list[PlannedRun],
    setting: Setting,
    out: Path,
    build: Build,
    train_fn: TrainFn,
    backend: Backend,
    diagnostics: bool = False,
) -> dict[int, tuple[RunSpec, Path, UnitResult | None]]:
    """Every planned run, trained and evaluated where it is not yet (``--only-finished``:
    none is): plan index → (its final spec, its run directory, its outcome or ``None``)."""
    cluster = Cluster(setting.address, setting.cpus_per_run, setting.ray_cpus)
    ran: dict[int, tuple[RunSpec, Path, UnitResult | None]] = {}
    # A run that reads another's result (PlannedRun.resolve) waits for a second wave when
    # the first had to train that one.
    for wave in ("first", "second"):
        if len(ran) == len(planned):
            break
        units: dict[int, tuple[RunSpec, Unit]] = {}
        for i, p in enumerate(planned):
            if i in ran:
                continue
            spec = p.spec
            if p.resolve is not None:
                resolved = p.resolve(spec, setting, build)
                if resolved is None:
                    if wave == "second":
                        print(f"{spec.label}: skipped until {p.waits_for} has finished")
                    continue
                spec = resolved
            config, run_dir, _ = build(spec, out / "runs")
            if setting.only_finished and not is_finished(run_dir, setting.routes):
                if wave == "first":
                    print(f"{spec.label}: not trained and evaluated yet, left out")
                ran[i] = (spec, run_dir, None)
                continue
            units[i] = (spec, Unit(spec.label, config, run_dir))
        if not units:
            continue
        results = run_units(
            [unit for _, unit in units.values()],
            dataclasses.replace(setting.evaluation, diagnostics=diagnostics),
            sweep_backend=setting.sweep_backend,
            cluster=cluster,
            train_fn=train_fn,
            backend=backend,
        )
        for (i, (spec, unit)), outcome in zip(units.items(), results, strict=True):
            ran[i] = (spec, unit.run_dir, outcome)
    return ran


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``scppl reproduce``."""
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"smoke size: {QUICK_STEPS} steps, 1 seed, {QUICK_ROUTES} routes",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="training seeds 0…N-1 (main study: 5; horizon, beta, long-routes: 3)",
    )
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (20000)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output directory")
    parser.add_argument(
        "--study",
        choices=OPTIONS,
        default=None,
        help="; ".join(f"{s.option}: {s.summary}" for s in STUDIES.values() if s.option)
        + " (default: the main study)",
    )
    parser.add_argument("--methods", nargs="+", choices=ALL_METHODS, default=list(METHODS))
    parser.add_argument(
        "--routes",
        type=int,
        default=None,
        help="evaluate on the first N routes (held-out: 100; long-routes: 50; ablation: 20)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        help="parallel evaluation processes (a Ray task uses its --cpus-per-run)",
    )
    parser.add_argument("--max-steps", type=int, default=None, help="episode step limit")
    parser.add_argument(
        "--route-scale",
        choices=tuple(ROUTE_SCALES),
        default=None,
        help="route preset of the main, horizon and beta studies: blocked (the default, the "
        "perception benchmark) | study (the earlier routes of results/full) | long",
    )
    parser.add_argument("--no-record", action="store_true", help="skip the rerun recordings")
    parser.add_argument("--no-expert", action="store_true", help="skip the expert reference row")
    parser.add_argument(
        "--no-blind",
        action="store_true",
        help="skip the blind reference row (its speed is chosen on the validation routes)",
    )
    parser.add_argument(
        "--rows",
        nargs="+",
        default=None,
        choices=sorted({ablation.row_label(r) for r in (*ablation.ROWS, *competence.ROWS)}),
        metavar="METHOD/ROW",
        help="ablation, competence: run only these rows, e.g. sc-ppl/latch10 (default: all)",
    )
    parser.add_argument(
        "--only-finished",
        action="store_true",
        help="train and evaluate nothing: tables and figures of the runs already done",
    )
    parser.add_argument(
        "--backend",
        dest="sweep_backend",
        choices=BACKENDS,
        default="processes",
        help="where the runs execute: one after another here (processes), or as Ray tasks "
        "(ray: a local Ray, or the cluster at --address; pip install 'scppl[ray]')",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: a running Ray cluster, HOST:PORT, ray://HOST:PORT or auto "
        "(default: start a local Ray)",
    )
    parser.add_argument(
        "--cpus-per-run",
        type=int,
        default=1,
        help="torch threads of a run's updates; on Ray also the CPUs its task reserves (1)",
    )
    parser.add_argument(
        "--expert",
        choices=EXPERT_KINDS,
        default=DEFAULT_EXPERT,
        help="the expert that labels, takes over, drives the expert row and draws every CTE "
        "reference: field | path (the committed studies were made with path: "
        f"--expert path finds their runs) (default: {DEFAULT_EXPERT})",
    )


def setting_from_args(ns: argparse.Namespace) -> Setting:
    """A :class:`Setting` from parsed ``scppl reproduce`` options (``--quick`` defaults)."""
    study = study_of(ns.study)
    pool = study.routes(getattr(ns, "route_scale", None))
    routes = pool[:QUICK_ROUTES] if ns.quick else pool
    if ns.routes is not None:
        routes = pool[: ns.routes]
    return Setting(
        out=ns.out,
        seeds=ns.seeds or (1 if ns.quick else study.seeds),
        steps=ns.steps or (QUICK_STEPS if ns.quick else 20_000),
        quick=ns.quick,
        study=ns.study,
        methods=tuple(ns.methods),
        routes=routes,
        workers=ns.workers,
        max_steps=ns.max_steps,
        record=not ns.no_record,
        expert_row=not ns.no_expert,
        blind_row=not ns.no_blind,
        rows=ns.rows,
        only_finished=ns.only_finished,
        sweep_backend=ns.sweep_backend,
        address=ns.address,
        cpus_per_run=ns.cpus_per_run,
        expert=getattr(ns, "expert", DEFAULT_EXPERT),
    )
