"""The failure taxonomy of every evaluation (issue #32, diagnostics): how episodes fail, and
how fast the policy was still asking to drive just before."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from scppl.evaluate import evaluate_run, failure_line
from scppl.heldout import heldout_routes
from scppl.metrics import failure_taxonomy
from scppl.rollout import AgentSpec


def _drive(v: list[float]) -> np.ndarray:
    return np.stack([np.asarray(v, np.float32), np.zeros(len(v), np.float32)], axis=1)


def test_counts_shares_and_the_last_fifty_steps_speed_by_hand() -> None:
    events = ["success", "stuck", "stuck", "rollover"]
    actions = [
        _drive([1.0] * 80),
        _drive([0.2] * 10 + [0.8] * 50),  # the last 50 steps: 0.8
        _drive([0.1, 0.2, 0.3]),  # shorter than the window: all of it, 0.2
        _drive([0.0] * 49 + [1.0] * 51),  # the last 50: all 1.0
    ]
    f = failure_taxonomy(events, actions)
    assert f["stuck"] == {"count": 2, "share": 0.5, "mean_speed_last_50": pytest.approx(0.5)}
    assert f["rollover"] == {"count": 1, "share": 0.25, "mean_speed_last_50": pytest.approx(1.0)}
    assert f["timeout"]["count"] == 0 and math.isnan(f["timeout"]["mean_speed_last_50"])
    assert failure_line(f) == "stuck 2 (0.50 m/s) | rollover 1 (1.00 m/s) | timeout 0"
    short = failure_taxonomy(events, actions, last=1)
    assert short["stuck"]["mean_speed_last_1"] == pytest.approx((0.8 + 0.3) / 2)


def test_bad_inputs_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="one entry per episode"):
        failure_taxonomy(["stuck"], [])
    with pytest.raises(ValueError, match="last"):
        failure_taxonomy(["stuck"], [_drive([1.0])], last=0)


def test_every_evaluation_writes_and_prints_its_failures(tmp_path: Path) -> None:
    lines: list[str] = []
    routes = heldout_routes()[:3]
    result = evaluate_run(
        tmp_path,
        routes=routes,
        workers=1,
        progress=False,
        spec=AgentSpec(kind="blind", speed=0.8),
        log=lines.append,
    )
    written = json.loads((tmp_path / "eval.json").read_text())["failures"]
    events = [e["final_event"] for e in result["episodes"]]
    for kind in ("stuck", "rollover", "timeout"):
        assert written[kind]["count"] == events.count(kind)
        assert written[kind]["share"] == pytest.approx(events.count(kind) / len(events))
    failed = [k for k in written if written[k]["count"]]
    assert failed  # the blind rule fails these blocked routes
    for kind in failed:  # it commands 0.8 m/s, or 0.2 m/s while turning towards the goal
        assert 0.2 <= written[kind]["mean_speed_last_50"] <= 0.8 + 1e-6
    assert any(line.startswith("failures: ") for line in lines)
