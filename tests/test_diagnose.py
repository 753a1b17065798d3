"""``scppl diagnose``: restore k steps before a policy's failure and let the expert drive on.

A scripted agent at full speed rolls the Jackal over on the first validation route in
174 steps, so every case is a short episode on the real simulator; the budget is cut to
400 steps (``max_steps``) to keep each expert drive short.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from scppl import cli, diagnose
from scppl.errors import ConfigError
from scppl.heldout import validation_routes
from scppl.rollout import Backend, ExpertAgent, run_episode
from scppl.types import ACTION_HIGH, ACTION_LOW

ROUTES = validation_routes()[:2]
ROUTE = ROUTES[0]
BUDGET = 400


class FullSpeed:
    """Straight ahead at full speed: rolls over on ``ROUTE`` (module level: it pickles)."""

    def reset(self, env, expert) -> None:
        pass

    def act(self, obs) -> np.ndarray:
        return np.array([2.0, 0.0], np.float32)


class Still:
    """Never moves: no stuck detection (``v = 0`` is not commanded motion), a timeout."""

    def reset(self, env, expert) -> None:
        pass

    def act(self, obs) -> np.ndarray:
        return np.zeros(2, np.float32)


@pytest.fixture(scope="module")
def policy_trace():
    """``run_episode``'s own episode of the scripted agent, under the same budget."""
    return run_episode(FullSpeed(), ROUTE, max_steps=BUDGET)


@pytest.fixture(scope="module")
def diagnosis():
    return diagnose.diagnose_route(
        FullSpeed(), ROUTE, ks=(1, 5, 50, 1000), experts=("path",), max_steps=BUDGET
    )


def test_the_policy_drive_is_run_episodes_episode(policy_trace, diagnosis):
    assert policy_trace.final_event == "rollover"  # the scripted failure this file relies on
    assert diagnosis.final_event == policy_trace.final_event
    assert diagnosis.steps == len(policy_trace.actions)
    assert diagnosis.goalpoints_reached == policy_trace.goalpoints_reached
    assert diagnosis.budget == BUDGET and diagnosis.failed
    assert [(r.expert, r.k) for r in diagnosis.recoveries] == [
        ("path", 1),
        ("path", 5),
        ("path", 50),
        ("path", 1000),
    ]


@pytest.mark.parametrize("k", [1, 5, 50])
def test_the_restore_point_is_k_steps_before_the_failing_step(policy_trace, diagnosis, k):
    failing = len(policy_trace.actions)  # the simulator's counter after the failing step
    rec = next(r for r in diagnosis.recoveries if r.k == k)
    assert rec.start_step == failing - k and not rec.short
    # positions[i] is the pose after step i + 1, i.e. at counter i + 1
    np.testing.assert_array_equal(rec.start_position, policy_trace.positions[failing - k - 1])


def test_the_expert_drives_on_from_the_restored_state_with_a_fresh_budget(policy_trace, diagnosis):
    """Replayed without any snapshot: the agent's first F − k actions, then the expert."""
    k = 50
    rec = next(r for r in diagnosis.recoveries if r.k == k)
    backend = Backend(expert="path")
    env = backend.make_env(ROUTE, 10 * BUDGET)
    obs, _ = env.reset(seed=ROUTE.route_seed)
    for action in policy_trace.actions[: len(policy_trace.actions) - k]:
        obs, *_ = env.step(action)
    np.testing.assert_array_equal(env.unwrapped.state().position, rec.start_position)
    agent = ExpertAgent()
    agent.reset(env, backend.make_expert(env))
    steps, event, reached = 0, "running", 0
    while steps < BUDGET:
        action = np.clip(agent.act(obs), ACTION_LOW, ACTION_HIGH).astype(np.float32)
        obs, _, terminated, _, info = env.step(action)
        steps, event = steps + 1, info["event"]
        reached = max(reached, info["waypoint_index"])
        if terminated:
            break
    event = "timeout" if event == "running" else event
    assert (rec.steps, rec.final_event, rec.goalpoints_reached) == (steps, event, reached)
    np.testing.assert_array_equal(rec.final_position, env.unwrapped.state().position)
    # the policy's spent steps are not taken off the expert's budget
    assert rec.final_event != "timeout" or rec.steps == BUDGET > BUDGET - rec.start_step


def test_a_k_longer_than_the_episode_restores_the_start(diagnosis):
    rec = next(r for r in diagnosis.recoveries if r.k == 1000)
    assert rec.short and rec.start_step == 0
    expert = run_episode(ExpertAgent(), ROUTE, max_steps=BUDGET)  # the expert from the start
    np.testing.assert_array_equal(rec.final_position, expert.positions[-1])
    assert (rec.steps, rec.final_event, rec.goalpoints_reached) == (
        len(expert.actions),
        expert.final_event,
        expert.goalpoints_reached,
    )
    assert rec.route_completion == pytest.approx(expert.metrics["route_completion"])


def test_an_episode_without_a_failure_is_not_diagnosed():
    d = diagnose.diagnose_route(Still(), ROUTE, ks=(5,), experts=("path",), max_steps=30)
    trace = run_episode(Still(), ROUTE, max_steps=30)
    assert d.final_event == trace.final_event == "timeout"
    assert d.steps == len(trace.actions) == 30
    assert not d.failed and d.recoveries == ()


@pytest.mark.parametrize("bad", ["0", "-5", "5,x", "", "2.5", "5,,20", [0], [True]])
def test_bad_k_is_a_config_error_naming_the_argument(bad):
    with pytest.raises(ConfigError, match="--k"):
        diagnose.parse_ks(bad)


def test_k_and_expert_lists_parse():
    assert diagnose.parse_ks(" 50,5, 20,5") == (5, 20, 50)
    assert diagnose.parse_ks([20, 5]) == (5, 20)
    assert diagnose.parse_experts("field,path,field") == ("field", "path")
    for bad in ("astar", "", "path,"):
        with pytest.raises(ConfigError, match="--expert"):
            diagnose.parse_experts(bad)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--run", "MISSING"], "no such run directory"),
        (["--policy", "blind", "--k", "5,0"], "--k"),
        (["--policy", "blind", "--expert", "path,astar"], "--expert"),
        (["--policy", "blind", "--episodes", "99"], "--episodes"),
    ],
)
def test_the_cli_turns_bad_arguments_into_one_line(tmp_path: Path, capsys, args, fragment):
    args = [str(tmp_path / a) if a == "MISSING" else a for a in args]
    assert cli.main(["diagnose", *args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("scppl: error: ") and fragment in err[0]
    assert not (tmp_path / "out").exists()


def test_two_runs_give_identical_json_in_and_out_of_worker_processes(tmp_path: Path):
    runs = []
    for workers in (1, 2):
        result = diagnose.diagnose(
            FullSpeed(),
            ROUTES,
            ks=(5, 20),
            experts=("path", "field"),
            max_steps=BUDGET,
            workers=workers,
            progress=False,
        )
        md = diagnose.write(tmp_path / f"w{workers}", result)
        data = json.loads((md.parent / diagnose.DIAGNOSE_JSON).read_text())
        assert data["provenance"]["workers"] == workers and data["provenance"]["cpu"]
        del data["provenance"]  # command, date, wall time: the only differences allowed
        runs.append(data)
    assert runs[0] == runs[1]
    data = runs[0]
    assert data["policy"]["failures"] >= 1 and data["ks"] == [5, 20]
    cell = data["summary"]["path"]["5"]
    rows = [
        x for r in data["routes"] for x in r["recoveries"] if (x["expert"], x["k"]) == ("path", 5)
    ]
    assert cell["failures"] == len(rows) == data["policy"]["failures"]
    assert cell["success"] == pytest.approx(np.mean([x["success"] for x in rows]))
    assert cell["route_completion"] == pytest.approx(np.mean([x["route_completion"] for x in rows]))
    text = md.read_text()
    assert "| Expert | k = 5 | k = 20 |" in text and "| field |" in text
    assert f"| {ROUTE.name} | rollover @ 174 " in text
