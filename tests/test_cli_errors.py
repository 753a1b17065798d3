"""Expected errors on the command line: one line ``scppl: error: …`` on stderr, exit 2.

Each case runs ``python -m scppl.cli`` in a subprocess from a scratch directory, as a
user would; ``--debug`` brings the traceback back. The worker-pool failures behind
``scppl evaluate`` are also checked directly on :func:`scppl.evaluate.evaluate_routes`.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scppl import cli, evaluate
from scppl.errors import EvaluationError, SimulationError
from scppl.heldout import EvalRoute
from test_evaluate import FakeBackend

REPO = Path(__file__).resolve().parents[1]


def scppl(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), *sys.path]))
    return subprocess.run(
        [sys.executable, "-m", "scppl.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def assert_one_line_error(proc: subprocess.CompletedProcess[str], *fragments: str) -> str:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("scppl: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]
    return lines[0]


def truncated_run(run: Path) -> Path:
    """A run directory whose ``policy.safetensors`` was cut off half-way."""
    from safetensors.numpy import save_file

    run.mkdir(parents=True)
    save_file({"w": np.zeros((64, 64), np.float32)}, str(run / "policy.safetensors"))
    data = (run / "policy.safetensors").read_bytes()
    (run / "policy.safetensors").write_bytes(data[: len(data) // 2])
    (run / "policy.json").write_text(json.dumps({"format_version": 1, "spec": {}}))
    return run


@pytest.mark.skipif(importlib.util.find_spec("torch") is None, reason="needs the learners")
def test_train_rejects_a_negative_step_count(tmp_path: Path):
    line = assert_one_line_error(scppl(tmp_path, "train", "--steps", "-5"))
    assert line == "scppl: error: steps must be >= 1, got -5"
    assert list(tmp_path.iterdir()) == []  # failed before writing anything


def test_evaluate_names_a_missing_run_directory(tmp_path: Path):
    assert not Path("/nonexistent").exists()
    assert_one_line_error(scppl(tmp_path, "evaluate", "--run", "/nonexistent"), "/nonexistent")


def test_evaluate_names_a_missing_policy_file(tmp_path: Path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "summary.json").write_text("{}")
    assert_one_line_error(
        scppl(tmp_path, "evaluate", "--run", "run"), "--run run", "policy.safetensors"
    )


@pytest.mark.parametrize("workers", ["2", "1"])
def test_evaluate_names_a_truncated_checkpoint(tmp_path: Path, workers: str):
    pytest.importorskip("safetensors")
    truncated_run(tmp_path / "run")
    proc = scppl(tmp_path, "evaluate", "--run", "run", "--episodes", "2", "--workers", workers)
    line = assert_one_line_error(proc, "policy.safetensors", "not a valid safetensors file")
    if workers != "1":  # from a worker: which route, and the worker's own error
        assert "route t" in line and "CheckpointError" in line


def test_evaluate_without_an_agent_is_an_error(tmp_path: Path):
    assert_one_line_error(scppl(tmp_path, "evaluate"), "--run", "--policy")


def test_debug_shows_the_traceback(tmp_path: Path):
    proc = scppl(tmp_path, "--debug", "evaluate", "--run", "/nonexistent")
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "CheckpointError" in proc.stderr
    assert "/nonexistent" in proc.stderr and "scppl: error:" not in proc.stderr


@pytest.mark.skipif(importlib.util.find_spec("torch") is None, reason="needs the learners")
def test_debug_before_train_keeps_trains_options(tmp_path: Path):
    proc = scppl(tmp_path, "--debug", "train", "--steps", "-5")
    assert proc.returncode == 1 and "Traceback" in proc.stderr
    assert "ConfigError: steps must be >= 1, got -5" in proc.stderr


def test_interrupts_and_bugs_are_not_swallowed(monkeypatch):
    def interrupted(ns):
        raise KeyboardInterrupt

    def buggy(ns):
        raise RuntimeError("a bug, not bad input")

    for func, raised in [(interrupted, KeyboardInterrupt), (buggy, RuntimeError)]:
        monkeypatch.setattr(cli, "_evaluate", func)
        with pytest.raises(raised):
            cli.main(["evaluate", "--policy", "expert"])


class FailingBackend(FakeBackend):
    """Raises like the simulator on route seed 1; on route seed 2 the worker dies."""

    def make_env(self, route: EvalRoute, max_steps: int | None = None):
        if route.route_seed == 1:
            raise SimulationError("physics diverged at step 0")
        if route.route_seed == 2:
            os._exit(3)
        return super().make_env(route, max_steps)


@pytest.mark.parametrize(
    ("routes", "message"),
    [
        (
            [EvalRoute(1000, 1), EvalRoute(1000, 0)],
            "route t1000-r1 failed in a worker: SimulationError: physics diverged",
        ),
        (  # a dead worker breaks the whole pool: either route may be the one reported
            [EvalRoute(1000, 2), EvalRoute(1001, 2)],
            r"route t100[01]-r2 failed in a worker: a worker process died",
        ),
    ],
)
def test_a_failed_worker_is_one_scppl_error_naming_the_route(routes, message: str):
    with pytest.raises(EvaluationError, match=message) as info:
        evaluate.evaluate_routes(
            evaluate.AgentSpec(kind="random"),
            routes,
            backend=FailingBackend(),
            workers=2,
            max_steps=5,
            progress=False,
        )
    assert info.value.__cause__ is not None
