"""The job runner: a study's units of work, and the two backends that run them (local
processes or Ray).

One unit is one (method, seed, study variant) run: training, then its held-out (or
validation) evaluation, in the run directory named by the config hash
(:func:`scppl.studies.runs.build_config`). That directory is the cache: a unit whose
``summary.json`` exists is not trained again, one whose ``eval.json`` covers the same routes
is not evaluated again, and a run directory without a summary resumes from its last
checkpoint. So a sweep killed halfway, on either backend, picks up where it stopped when
started again on either backend, and both write the same ``--out`` layout.

Backends (``scppl reproduce --backend``):

``processes`` (the default)
    The units run one after another in this process; each evaluation spreads its episodes
    over ``--workers`` processes (:func:`scppl.evaluate.evaluate_routes`).
``ray``
    Each unit is one Ray task asking for ``--cpus-per-run`` CPUs, on a local Ray started
    in-process (no ``--address``) or on a running cluster (``--address``). A task's
    evaluation uses its own CPUs as episode workers. Every node must reach ``--out`` at the
    same absolute path (a shared file system) and have scppl installed.

Why plain Ray tasks rather than Ray Tune: a study is a fixed list of independent runs,
with no search, no early stopping and no trial scheduler to gain from. Tune's own restore
(``Tuner.restore``) would keep a second record of what finished, beside the run
directories that already say it, and the two could disagree (a run finished but its trial
not checkpointed, or a study moved to another ``--out``); Tune would also put its trial
directories and logs beside ours. ``ray.remote`` with ``num_cpus`` gives the per-run
resources, ``ray.wait`` the finished-run stream for the progress bar, and the cache gives
resume on both backends alike.

This is the only module that imports Ray, and only when the Ray backend is used, so
``import scppl`` and the processes backend never need it (``pip install scppl[ray]``).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scppl.errors import ConfigError
from scppl.evaluate import EVAL_JSON, AgentSpec, Backend, evaluate_run
from scppl.heldout import EvalRoute
from scppl.routes import LEGACY_ROUTE_SCALE

BACKENDS = ("processes", "ray")
"""``scppl reproduce --backend`` choices."""
CONNECT_TIMEOUT_S = 5.0
"""How long ``--address`` may take to accept a TCP connection."""
JOIN_TIMEOUT_S = 30.0
"""How long joining the Ray cluster at ``--address`` may take (a healthy one: seconds)."""
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20
"""A local Ray's object store: units pass only configs and summaries, so a small one
(Ray's default takes 30 % of the machine's memory)."""

TrainFn = Callable[[Any, bool], dict]


def default_train(config: Any, resume: bool) -> dict:
    """``scppl.train.train`` (imported in the process that trains: torch loads there)."""
    from scppl import train

    return train.train(config, resume=resume)


@dataclass(frozen=True)
class Unit:
    """One run of a study: its label (``sc-ppl-s0-L4``), training config and directory."""

    label: str
    config: Any
    run_dir: Path


@dataclass(frozen=True)
class Evaluation:
    """What a unit's evaluation is run with."""

    routes: Sequence[EvalRoute]
    workers: int = 2
    max_steps: int | None = None
    progress: bool = True
    diagnostics: bool = False
    """Also each run's diagnostics (:func:`scppl.fit.run_diagnostics`) in ``eval.json``."""


@dataclass(frozen=True)
class UnitResult:
    """A finished unit: its training summary and evaluation, and whether it trained now."""

    summary: dict
    evaluation: dict
    trained: bool
    seconds: float


def is_finished(run_dir: Path, routes: Sequence[EvalRoute]) -> bool:
    """Whether ``run_dir`` holds a finished training evaluated on exactly ``routes``."""
    path = run_dir / EVAL_JSON
    if not (run_dir / "summary.json").exists() or not path.exists():
        return False
    return covers(json.loads(path.read_text()), routes)


def covers(evaluation: Mapping[str, Any], routes: Sequence[EvalRoute]) -> bool:
    """Whether an ``eval.json`` is of exactly ``routes``: the same names, at the same scale
    (an evaluation that names no scale predates them, and was of long routes)."""
    scales = sorted({r.scale for r in routes})
    scale = scales[0] if len(scales) == 1 else scales
    names = [r.name for r in routes]
    recorded = evaluation.get("route_scale", LEGACY_ROUTE_SCALE)
    return evaluation.get("routes") == names and (not routes or recorded == scale)


def ensure_trained(config: Any, run_dir: Path, train_fn: TrainFn) -> tuple[dict, bool]:
    """Train unless ``run_dir/summary.json`` exists; resume a run that was interrupted.

    Returns the summary and whether this call trained.
    """
    summary = run_dir / "summary.json"
    trained = not summary.exists()
    if trained:
        partial = run_dir.exists() and any(run_dir.iterdir())
        try:
            train_fn(config, partial)
        except FileNotFoundError:
            if not partial:
                raise
            train_fn(config, False)  # nothing resumable was left: start over
    if not summary.exists():
        raise RuntimeError(f"training finished without writing {summary}")
    return json.loads(summary.read_text()), trained


def ensure_evaluated(
    run_dir: Path,
    evaluation: Evaluation,
    backend: Backend | None,
    spec: AgentSpec | None = None,
) -> dict:
    """Evaluate unless ``eval.json`` already covers exactly ``evaluation.routes``."""
    path = run_dir / EVAL_JSON
    if path.exists():
        cached = json.loads(path.read_text())
        if covers(cached, evaluation.routes):
            return cached
    return evaluate_run(
        run_dir,
        routes=evaluation.routes,
        workers=evaluation.workers,
        backend=backend,
        max_steps=evaluation.max_steps,
        progress=evaluation.progress,
        spec=spec,
        diagnostics=evaluation.diagnostics and spec is None,
        log=print if evaluation.progress else None,  # a Ray task's line: the bar's
    )


def run_unit(
    unit: Unit, evaluation: Evaluation, train_fn: TrainFn, backend: Backend | None
) -> UnitResult:
    """The unit of work, the same on both backends: train (or find trained), then evaluate."""
    start = time.perf_counter()
    summary, trained = ensure_trained(unit.config, unit.run_dir, train_fn)
    result = ensure_evaluated(unit.run_dir, evaluation, backend)
    return UnitResult(summary, result, trained, time.perf_counter() - start)


@dataclass(frozen=True)
class Cluster:
    """Where the Ray backend runs: ``address`` (``None``: a local Ray started here)."""

    address: str | None = None
    cpus_per_run: int = 1
    num_cpus: int | None = None
    """A local Ray's CPUs (``None``: the machine's)."""


def run_units(
    units: Sequence[Unit],
    evaluation: Evaluation,
    *,
    sweep_backend: str = "processes",
    cluster: Cluster | None = None,
    train_fn: TrainFn = default_train,
    backend: Backend | None = None,
    desc: str = "reproduce",
) -> list[UnitResult]:
    """Run every unit on ``sweep_backend``, with a progress bar over finished runs.

    Returns the units' results in the order of ``units``, whatever order they finished in.

    Raises:
        ConfigError: an unknown backend, Ray not installed, or ``cluster.address``
            unreachable.
    """
    from tqdm.auto import tqdm

    if sweep_backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {list(BACKENDS)}, got {sweep_backend!r}")
    cluster = cluster or Cluster()
    if cluster.cpus_per_run < 1:
        raise ConfigError(f"--cpus-per-run must be >= 1, got {cluster.cpus_per_run}")
    if sweep_backend == "ray":
        finished = _on_ray(units, evaluation, cluster, train_fn, backend)
    else:
        finished = ((i, run_unit(u, evaluation, train_fn, backend)) for i, u in enumerate(units))
    results: dict[int, UnitResult] = {}
    with tqdm(total=len(units), desc=desc, unit="run") as bar:
        for i, result in finished:
            results[i] = result
            bar.update()
            bar.set_postfix_str(units[i].label)
            success = result.evaluation["summary"].get("success", float("nan"))
            bar.write(
                f"[{len(results)}/{len(units)}] {units[i].label}: success {success:.2f} "
                f"({'trained' if result.trained else 'cached'}, {result.seconds:.1f}s)"
            )
    return [results[i] for i in range(len(units))]


# ------------------------------------------------------------------------------- Ray
def _import_ray() -> Any:
    try:
        import ray
    except ImportError as err:
        raise ConfigError(f"--backend ray needs Ray: pip install 'scppl[ray]' ({err})") from err
    return ray


def parse_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of a ``host:port`` or ``ray://host:port`` address (``auto``: None).

    Raises:
        ConfigError: the address has neither form.
    """
    if address == "auto":
        return None
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--address must be HOST:PORT, ray://HOST:PORT or auto, got {address!r}")
    return host.strip("[]"), int(port)


def check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Fail within ``timeout_s`` when nothing listens at ``address``.

    ``ray.init`` itself retries an unreachable cluster for a minute or more; a plain TCP
    connection to its port answers at once (refused) or within the timeout.

    Raises:
        ConfigError: naming the address and why it cannot be reached.
    """
    host_port = parse_address(address)
    if host_port is None:
        return
    try:
        with socket.create_connection(host_port, timeout=timeout_s):
            pass
    except OSError as err:
        raise ConfigError(
            f"--address {address}: no Ray cluster reachable there ({err}); start one with "
            "`ray start --head` on the head node, or drop --address for a local Ray"
        ) from err


_JOIN_PROBE = (
    "import sys, ray\n"
    "ray.init(address=sys.argv[1], logging_level='ERROR', log_to_driver=False)\n"
    "ray.shutdown()\n"
)


def check_joinable(address: str, timeout_s: float = JOIN_TIMEOUT_S) -> None:
    """Fail within ``timeout_s`` when ``address`` answers but is no Ray cluster to join.

    ``ray.init`` keeps retrying a port that is open but not a Ray head's, with no way to
    bound it from outside; so the first join is tried in a child process that is killed
    after ``timeout_s``, and this process joins only once that one has.

    Raises:
        ConfigError: naming the address, and the child's last error line.
    """
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _JOIN_PROBE, address],
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired as err:
        raise ConfigError(
            f"--address {address}: no Ray cluster answered there within {timeout_s:g}s "
            "(a Ray head's address is HOST:PORT of its GCS, port 6379 unless changed)"
        ) from err
    if proc.returncode != 0:
        lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
        errors = [ln for ln in lines if "Error" in ln.partition(":")[0]] or lines  # not logs
        why = errors[-1] if errors else f"exit status {proc.returncode}"
        raise ConfigError(f"--address {address}: cannot join the Ray cluster ({why})")


def connect(ray: Any, cluster: Cluster) -> bool:
    """Start a local Ray or join ``cluster.address``; returns whether this call started it.

    Raises:
        ConfigError: ``cluster.address`` is malformed, unreachable or no Ray cluster.
    """
    if ray.is_initialized():
        return False
    quiet = {"logging_level": logging.WARNING, "log_to_driver": True}
    if cluster.address is None:
        ray.init(
            num_cpus=cluster.num_cpus,
            include_dashboard=False,
            object_store_memory=LOCAL_OBJECT_STORE_BYTES,
            **quiet,
        )
        return True
    check_reachable(cluster.address)
    check_joinable(cluster.address)
    ray.init(address=cluster.address, **quiet)
    return True


def _on_ray(
    units: Sequence[Unit],
    evaluation: Evaluation,
    cluster: Cluster,
    train_fn: TrainFn,
    backend: Backend | None,
) -> Iterator[tuple[int, UnitResult]]:
    """Connect (now, so a bad address fails before any bar) and submit one task per unit;
    returns the stream of finished units."""
    ray = _import_ray()
    started = connect(ray, cluster)
    try:
        # A task's episodes run on the CPUs it reserved; worker logs would interleave bars.
        task_eval = dataclasses.replace(evaluation, workers=cluster.cpus_per_run, progress=False)
        remote = ray.remote(num_cpus=cluster.cpus_per_run, max_retries=0)(run_unit)
        pending = {
            remote.remote(
                dataclasses.replace(unit, config=_quiet(unit.config)), task_eval, train_fn, backend
            ): i
            for i, unit in enumerate(units)
        }
    except BaseException:
        if started:
            ray.shutdown()
        raise
    return _as_finished(ray, pending, started)


def _as_finished(
    ray: Any, pending: dict[Any, int], started: bool
) -> Iterator[tuple[int, UnitResult]]:
    """The tasks' results as they finish; a failure (or an interrupt) cancels the rest."""
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as err:
                    cause = err.cause if isinstance(err.cause, Exception) else err
                    raise cause from None
                yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def _quiet(config: Any) -> Any:
    """The config without its training progress bar (``progress`` is not in the hash)."""
    if dataclasses.is_dataclass(config) and hasattr(config, "progress"):
        return dataclasses.replace(config, progress=False)
    return config
