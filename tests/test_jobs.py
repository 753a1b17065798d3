"""``scppl reproduce --backend ray`` (:mod:`scppl.jobs`) against the processes backend.

The study here is the smallest ``reproduce`` allows, not ``--quick`` (five methods at 300
steps: minutes per backend on two cores): ``--steps 60 --seeds 1|3 --routes 1
--max-steps 60 --no-record --no-expert --no-blind`` with BC and SC-PPL, real training and
evaluation.
One local Ray (2 CPUs) serves the module; the killed sweep joins it through ``--address``
from a child process, so that path is exercised against a live cluster too.
"""

from __future__ import annotations

import ast
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from scppl import jobs, reproduce
from scppl.errors import ConfigError
from scppl.heldout import heldout_routes
from scppl.studies.runs import RunSpec, Setting, build_config

REPO = Path(__file__).resolve().parents[1]
TINY = {"steps": 60, "seeds": 1, "routes": heldout_routes()[:1], "max_steps": 60}
TINY_ARGV = ["--steps", "60", "--routes", "1", "--max-steps", "60", "--no-record", "--no-expert"]
TINY_ARGV += ["--no-blind"]
TABLES = ("table1.md", "table1.csv", "table2.md", "table2.csv")


LOOPBACK_ONLY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
"""Ray puts even a local cluster on the machine's outward address; with this (read when Ray
is imported) it takes the loopback, so the tests talk to 127.0.0.1 only."""


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray with 2 CPUs; its GCS address, for joining it from another process."""
    saved = {k: os.environ.get(k) for k in LOOPBACK_ONLY}
    os.environ.update(LOOPBACK_ONLY)
    ray = pytest.importorskip("ray")
    pytest.importorskip("scppl.train")
    ray._private.ray_constants.ENABLE_RAY_CLUSTER = False  # were Ray imported before
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=jobs.LOCAL_OBJECT_STORE_BYTES)
    try:
        address = ray.get_runtime_context().gcs_address
        assert address.startswith("127.0.0.1:"), address
        yield address
    finally:
        ray.shutdown()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _setting(out: Path, **kw) -> Setting:
    values = {**TINY, "methods": ("bc", "sc-ppl"), "record": False, "expert_row": False, **kw}
    values.setdefault("blind_row", False)
    return Setting(out=out, workers=2, **values)


def _results_without_wall_time(out: Path) -> dict:
    data = json.loads((out / "results.json").read_text())
    assert data["setting"].pop("wall_time_s") >= 0  # the fields that may differ: timings
    cost = data.pop("cost")
    assert cost["runs"] == 2 and cost["train_s"] > 0 and cost["eval_s"] > 0
    return data


def _env() -> dict[str, str]:
    paths = [str(REPO / "python"), os.environ.get("PYTHONPATH", "")]
    return {**os.environ, **LOOPBACK_ONLY, "PYTHONPATH": os.pathsep.join(p for p in paths if p)}


def test_ray_backend_writes_what_the_processes_backend_writes(tmp_path: Path, local_ray):
    by_processes = reproduce.reproduce(_setting(tmp_path / "processes"))
    by_ray = reproduce.reproduce(_setting(tmp_path / "ray", sweep_backend="ray"))
    assert set(by_ray["runs"]) == {"bc-s0", "sc-ppl-s0"}
    assert by_ray["runs"] == by_processes["runs"]  # the same run directories (hashes) too
    assert _results_without_wall_time(tmp_path / "ray") == _results_without_wall_time(
        tmp_path / "processes"
    )
    for name in TABLES:
        ray_bytes = (tmp_path / "ray" / name).read_bytes()
        assert ray_bytes and ray_bytes == (tmp_path / "processes" / name).read_bytes(), name
    for run in by_ray["runs"].values():  # and each run's own evaluation, episode by episode
        assert _episodes(tmp_path / "ray" / run["dir"]) == _episodes(
            tmp_path / "processes" / run["dir"]
        )


def _episodes(run_dir: Path) -> list[dict]:
    episodes = json.loads((run_dir / "eval.json").read_text())["episodes"]
    for episode in episodes:
        assert episode.pop("wall_time_s") >= 0  # the one field that may differ
    return episodes


def _summaries(out: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}


def test_a_killed_ray_sweep_resumes_training_only_the_missing_runs(
    tmp_path: Path, local_ray, capsys
):
    out = tmp_path / "study"
    argv = ["reproduce", "--backend", "ray", "--address", local_ray, "--methods", "bc"]
    child = subprocess.Popen(
        [sys.executable, "-m", "scppl.cli", *argv, "--seeds", "3", "--out", str(out), *TINY_ARGV],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: the kill reaches only it
    )
    deadline = time.monotonic() + 300
    while not list(out.glob("runs/*/eval.json")):  # the first finished run
        assert child.poll() is None, child.stderr.read().decode()[-2000:]
        assert time.monotonic() < deadline, "no run finished in 300 s"
        time.sleep(0.2)
    os.killpg(child.pid, signal.SIGKILL)
    child.wait()
    child.stderr.close()
    ray = sys.modules["ray"]
    while ray.available_resources().get("CPU", 0) < 2:  # Ray ends the dead driver's tasks
        assert time.monotonic() < deadline, "the killed sweep's tasks are still running"
        time.sleep(0.2)
    finished = {p.parent for p in out.glob("runs/*/eval.json")}
    before = _summaries(out)  # trained (perhaps not yet evaluated) when it was killed
    assert 1 <= len(finished) <= len(before) < 3 and not (out / "results.json").exists()

    capsys.readouterr()
    setting = _setting(out, methods=("bc",), seeds=3, sweep_backend="ray")
    result = reproduce.reproduce(setting)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if re.match(r"\[\d/3\] ", ln)]
    trained = [ln for ln in lines if "(trained," in ln]
    assert len(lines) == 3 and len(trained) == 3 - len(before), lines
    assert set(result["runs"]) == {"bc-s0", "bc-s1", "bc-s2"}
    after = _summaries(out)
    for path, mtime in before.items():  # what had been trained was not trained again
        assert after[path] == mtime, path
    assert len(after) == 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_wrong_address_fails_within_seconds_naming_it(tmp_path: Path):
    pytest.importorskip("ray")
    address = f"127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "scppl.cli", "reproduce", "--backend", "ray", "--address", address]
        + ["--out", str(tmp_path / "study"), *TINY_ARGV],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,  # a hang fails here, not in CI's limit
    )
    elapsed = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr[-2000:]
    message = proc.stderr.strip().splitlines()[-1]
    assert message.startswith(f"scppl: error: --address {address}: no Ray cluster"), message
    assert elapsed < 60, elapsed  # interpreter and imports included; no minute-long retry
    assert not list(tmp_path.glob("study/runs/*")), "nothing is planned or trained"


def test_an_open_port_that_is_no_ray_cluster_fails_within_the_join_timeout(monkeypatch):
    pytest.importorskip("ray")
    for key, value in LOOPBACK_ONLY.items():  # for the child that tries to join
        monkeypatch.setenv(key, value)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    stop = threading.Event()

    def accept_and_say_nothing() -> None:
        server.settimeout(0.2)
        held = []
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue
        for conn in held:
            conn.close()

    thread = threading.Thread(target=accept_and_say_nothing, daemon=True)
    thread.start()
    address = f"127.0.0.1:{server.getsockname()[1]}"
    try:
        jobs.check_reachable(address)  # it does accept connections
        start = time.monotonic()
        with pytest.raises(ConfigError, match=f"--address {address}: no Ray cluster answered"):
            jobs.check_joinable(address, timeout_s=10)
        assert time.monotonic() - start < 30
    finally:
        stop.set()
        thread.join()
        server.close()


@pytest.mark.parametrize("address", ["localhost", "host:port", "ray://:6379", "h:70000"])
def test_malformed_addresses_are_refused(address: str):
    with pytest.raises(ConfigError, match="--address must be HOST:PORT"):
        jobs.parse_address(address)


def test_address_needs_the_ray_backend(tmp_path: Path):
    setting = Setting(out=tmp_path, address="127.0.0.1:6379")
    with pytest.raises(ConfigError, match="--address 127.0.0.1:6379 needs --backend ray"):
        reproduce.reproduce(setting)
    with pytest.raises(ConfigError, match="--cpus-per-run must be >= 1, got 0"):
        reproduce.reproduce(Setting(out=tmp_path, cpus_per_run=0))
    with pytest.raises(ConfigError, match="--cpus-per-run must be >= 1, got 0"):
        jobs.run_units([], jobs.Evaluation(routes=[]), cluster=jobs.Cluster(cpus_per_run=0))


def test_more_cpus_per_run_train_with_as_many_threads_under_their_own_hash(tmp_path: Path):
    pytest.importorskip("scppl.train")
    built = []

    def build(spec, runs_dir):
        built.append(build_config(spec, runs_dir))
        return built[-1]

    spec = RunSpec("bc", 0, 60)
    reproduce._build_threaded(build, 2, spec, tmp_path)
    config, run_dir, digest = built[-1]
    one_config, one_dir, one_digest = build_config(spec, tmp_path)
    assert config.num_threads == 2 and one_config.num_threads == 1
    assert digest != one_digest and run_dir.name.startswith("bc-s0-")


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what an install without the extra has
    with pytest.raises(ConfigError, match=r"--backend ray needs Ray: pip install 'scppl\[ray\]'"):
        jobs.run_units([], jobs.Evaluation(routes=[]), sweep_backend="ray")


def test_only_the_job_runner_imports_ray():
    importers = []
    for path in (REPO / "python" / "scppl").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            if any(n == "ray" or n.startswith("ray.") for n in names):
                importers.append(path.name)
    assert importers == ["jobs.py"]
    code = "import sys, scppl, scppl.reproduce, scppl.cli, scppl.jobs; print('ray' in sys.modules)"
    proc = subprocess.run(
        [sys.executable, "-c", code], env=_env(), capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == "False"
