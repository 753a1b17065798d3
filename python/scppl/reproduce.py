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
                                          (results_ablation.json; see scppl.ablation)
    results.json                          everything above as data, plus the setting

A run directory's name ends in a hash of its training configuration, so a rerun
finds finished runs and does only what is missing (an interrupted run resumes;
evaluation is redone only when the route set changed). Each run is one unit of work of
:mod:`scppl.sweep`, run in this process (``--backend processes``, the default) or as Ray
tasks (``--backend ray``, locally or on a cluster with ``--address``): both use the same
run directories, so a study stopped on one resumes on either.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from scppl import ablation
from scppl.errors import ConfigError
from scppl.evaluate import BLIND_SPEEDS, AgentSpec, Backend
from scppl.expert.expert import DEFAULT_EXPERT, EXPERT_KINDS
from scppl.heldout import (
    EvalRoute,
    check_selection_routes,
    heldout_routes,
    long_heldout_routes,
    validation_routes,
)
from scppl.machine import cpu_model
from scppl.routes import DEFAULT_ROUTE_SCALE, ROUTE_SCALES
from scppl.studies import (
    beta_outputs,
    horizon_outputs,
)
from scppl.study_outputs import BlindRow, episodes_of, main_outputs, per_seed
from scppl.study_runs import (
    ALL_METHODS,
    METHODS,
    RunSpec,
    Setting,
    ablation_specs,
    build_config,
    config_hash,
    default_seeds,
    label_matched,
    run_specs,
)
from scppl.sweep import (
    BACKENDS,
    Cluster,
    TrainFn,
    Unit,
    UnitResult,
    check_reachable,
    default_train,
    ensure_evaluated,
    is_finished,
    run_units,
)

STUDIES = ("horizon", "beta", "ablation", "long-routes")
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
    build: Callable[[RunSpec, Path], tuple[Any, Path, str]],
    threads: int,
    spec: RunSpec,
    runs_dir: Path,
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
    build: Callable[[RunSpec, Path], tuple[Any, Path, str]] = build_config,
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
    if setting.study == "ablation":
        check_selection_routes(setting.routes)  # choices are never made on held-out routes
        planned = ablation_specs(setting)
    else:
        planned = [(spec, None) for spec in run_specs(setting)]
    if setting.cpus_per_run != 1:
        build = functools.partial(_build_threaded, build, setting.cpus_per_run)
    cluster = Cluster(setting.address, setting.cpus_per_run, setting.ray_cpus)
    ran: dict[int, tuple[RunSpec, Path, UnitResult | None]] = {}  # plan index → its run
    # The label-matched BC rows read their SC-PPL centre's finished run: they wait for a
    # second wave when the first had to train it.
    for wave in ("first", "second"):
        if len(ran) == len(planned):
            break
        units: dict[int, tuple[RunSpec, Unit]] = {}
        for i, (spec, row) in enumerate(planned):
            if i in ran:
                continue
            if row is not None and row.label_matched:
                matched = label_matched(spec, setting, build)
                if matched is None:
                    if wave == "second":
                        print(f"{spec.label}: skipped until sc-ppl-s{spec.seed} has finished")
                    continue
                spec = matched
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
            setting.evaluation,
            sweep_backend=setting.sweep_backend,
            cluster=cluster,
            train_fn=train_fn,
            backend=backend,
        )
        for (i, (spec, unit)), outcome in zip(units.items(), results, strict=True):
            ran[i] = (spec, unit.run_dir, outcome)
    done: dict[RunSpec, tuple[Path, dict]] = {}
    ablation_runs: dict[Any, list[tuple[Path, dict]]] = {}  # ablation row → its seeds' runs
    for i in sorted(ran):  # plan order, whichever order the runs finished in
        spec, run_dir, outcome = ran[i]
        if outcome is None:
            continue
        done[spec] = (run_dir, per_seed(run_dir, outcome.evaluation, outcome.summary))
        row = planned[i][1]
        if row is not None:
            done[spec][1].update(ablation.per_seed_extras(outcome.summary))
            ablation_runs.setdefault(row, []).append(done[spec])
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
        "runs": {s.label: {"dir": str(d.relative_to(out)), **row} for s, (d, row) in done.items()},
    }
    if setting.study == "horizon":
        episodes = {s: episodes_of(d) for s, (d, _) in done.items()}
        routes = [r.name for r in setting.routes]
        result["horizon"], gaps = horizon_outputs(out, done, episodes, routes)
        result["horizon_paired"] = [{"L": h, **dataclasses.asdict(d)} for h, d in gaps]
    elif setting.study == "beta":
        result["beta"] = beta_outputs(out, done)
    elif setting.study == "ablation":
        diffs = ablation.paired_to_reference(
            {row: [episodes_of(d) for d, _ in runs] for row, runs in ablation_runs.items()},
            [r.name for r in setting.routes],
        )
        rows = {row: [r for _, r in runs] for row, runs in ablation_runs.items()}
        result["ablation"] = ablation.table_rows(rows, diffs)
        ablation.write_outputs(out, result["ablation"], len(setting.routes))
    else:
        expert = blind = None
        if setting.expert_row:
            names = [r.name for r in setting.routes]
            names += _expert_key(setting)
            expert_dir = (
                out / "runs" / f"expert-{config_hash(names, route_scale=setting.route_scale)}"
            )
            spec = AgentSpec(kind="expert")
            expert = (expert_dir, ensure_evaluated(expert_dir, setting.evaluation, backend, spec))
        if setting.blind_row:
            result["blind"], blind = blind_reference(out, setting, backend)
        outputs = main_outputs(out, setting, done, backend, expert, blind)
        result["aggregate"], result["paired"], result["cost"] = outputs
    result["setting"]["wall_time_s"] = round(time.perf_counter() - start, 1)
    name = "results.json" if setting.study is None else f"results_{setting.study}.json"
    (out / name).write_text(json.dumps(result, indent=2, default=_json_default))
    return result


def _expert_key(setting: Setting) -> list[str]:
    """What the expert adds to an evaluation's cache key: nothing for ``path``, whose
    evaluations the committed studies cached before ``field`` was the default."""
    return [] if setting.expert == "path" else ["--expert", setting.expert]


def blind_validation_routes(setting: Setting) -> list[EvalRoute]:
    """Where the blind agent's speed is chosen: the validation routes at the study's scale
    (``--quick``: only as many as the study has routes, so it stays quick)."""
    routes = validation_routes(scale=setting.route_scale)
    if setting.quick:
        routes = routes[: max(1, len(setting.routes))]
    check_selection_routes(routes)  # never a held-out route
    return routes


def blind_reference(
    out: Path, setting: Setting, backend: Backend | None
) -> tuple[dict[str, Any], BlindRow]:
    """The blind reference row: :class:`~scppl.rollout.BlindAgent` at each of
    :data:`~scppl.rollout.BLIND_SPEEDS` on the validation routes, the best one (success,
    then route completion, then the lower speed) on the study's routes.

    Every evaluation is cached in ``runs/blind-v<speed>-<hash of its routes>/``. Returns
    the choice for ``results.json`` and the row.
    """
    routes = blind_validation_routes(setting)
    scale = setting.route_scale

    def run_dir(speed: float, rs: list[EvalRoute]) -> Path:
        digest = config_hash(
            [r.name for r in rs] + ["--blind-speed", repr(speed)] + _expert_key(setting),
            route_scale=scale,
        )
        return out / "runs" / f"blind-v{speed}-{digest}"

    evaluation = dataclasses.replace(setting.evaluation, routes=routes)
    validation: dict[float, dict[str, Any]] = {}
    for speed in BLIND_SPEEDS:
        d, spec = run_dir(speed, routes), AgentSpec("blind", speed=speed)
        summary = ensure_evaluated(d, evaluation, backend, spec)["summary"]
        validation[speed] = {
            "success": summary.get("success"),
            "route_completion": summary.get("route_completion"),
            "dir": str(d.relative_to(out)),
        }

    def score(speed: float) -> tuple[float, float, float]:  # rates in [0, 1]: NaN never wins
        success, completion = (
            float(np.nan_to_num(_num(validation[speed][k]), nan=-1.0))
            for k in ("success", "route_completion")
        )
        return success, completion, -speed

    speed = max(BLIND_SPEEDS, key=score)
    chosen = run_dir(speed, list(setting.routes))
    ev = ensure_evaluated(chosen, setting.evaluation, backend, AgentSpec("blind", speed=speed))
    choice = {
        "speed": speed,
        "dir": str(chosen.relative_to(out)),
        "validation_routes": [r.name for r in routes],
        "validation": {str(v): row for v, row in validation.items()},
    }
    print(
        f"blind: {speed} m/s chosen on {len(routes)} validation routes ("
        + ", ".join(f"{v} m/s {_num(r['success']):.2f}" for v, r in validation.items())
        + f"); success {_num(ev['summary'].get('success')):.2f} on the study's routes"
    )
    success = {v: _num(row["success"]) for v, row in validation.items()}
    return choice, BlindRow(chosen, ev, speed, success, len(routes))


def _num(value: Any) -> float:
    """A summary value as a float (NaN for a missing one)."""
    return float("nan") if value is None else float(value)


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
        choices=STUDIES,
        default=None,
        help="horizon: sweep L ∈ {1,2,4,8}; beta: sweep β ∈ {0.1,1,10} (PPL and SC-PPL); "
        "ablation: one factor at a time around the defaults, on the validation routes",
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
        choices=[ablation.row_label(r) for r in ablation.ROWS],
        metavar="METHOD/ROW",
        help="ablation: run only these rows, e.g. sc-ppl/latch10 (default: all)",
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
    if ns.study == "ablation":
        # Begun on long routes; finished on them so its rows stay comparable.
        pool = validation_routes(scale="long")
    elif ns.study == "long-routes":
        pool = long_heldout_routes()
    else:
        pool = heldout_routes(scale=getattr(ns, "route_scale", None) or DEFAULT_ROUTE_SCALE)
    routes = pool[:QUICK_ROUTES] if ns.quick else pool
    if ns.routes is not None:
        routes = pool[: ns.routes]
    return Setting(
        out=ns.out,
        seeds=ns.seeds or (1 if ns.quick else default_seeds(ns.study)),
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
