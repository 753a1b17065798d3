"""The blind agent: go-to-goal on ``obs["goal"]`` alone, and its reference row in the tables.

Its actions are checked against the rule worked by hand; on a flat map it reaches an open
goal and fails behind a wall that the expert, who sees the terrain, drives around; bad
speeds are refused by the class and by ``scppl evaluate``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from scppl import cli, evaluate, reproduce, rollout
from scppl.errors import ConfigError
from scppl.heldout import EvalRoute, is_heldout
from scppl.rollout import BLIND_SPEEDS, AgentSpec, Backend, BlindAgent, ExpertAgent, run_episode
from scppl.studies.references import blind_reference, blind_validation_routes
from scppl.studies.runs import Setting
from test_cli import ROUTES, FakeTrainer, fake_build, fake_policies  # noqa: F401 - fixture
from test_evaluate import FakeBackend


def _obs(heading: float, distance: float = 5.0) -> dict[str, np.ndarray]:
    """Everything but the goal is garbage: a blind agent must not read it."""
    return {
        "camera": np.full((3, 64, 64), 255, np.uint8),
        "lidar": np.full(675, np.nan, np.float32),
        "imu": np.full(6, np.nan, np.float32),
        "goal": np.array([distance, heading], np.float32),
    }


@pytest.mark.parametrize("speed", [0.6, 1.0, 1.5])
@pytest.mark.parametrize(
    ("heading", "v_slow", "omega"),
    [
        (0.0, False, 0.0),  # straight at the goal: full speed, no turn
        (0.5, False, 1.0),  # 28.6° off: ω = 2 · 0.5
        (0.9, False, 1.8),  # 51.6° off, still under 70°
        (1.5, True, 2.0),  # 85.9° off: slow, ω = 2 · 1.5 = 3 clipped to 2
        (math.radians(75), True, 2.0),  # just past 70°: 2 · 1.309 = 2.618, clipped
        (math.pi, True, 2.0),  # goal behind
    ],
)
def test_actions_follow_the_rule_worked_by_hand(
    speed: float, heading: float, v_slow: bool, omega: float
) -> None:
    agent = BlindAgent(speed)
    agent.reset(None, None)
    v_expected = 0.2 if v_slow else speed
    for sign in (1.0, -1.0):  # a goal on the right mirrors one on the left
        action = agent.act(_obs(sign * heading))
        assert action.dtype == np.float32 and action.shape == (2,)
        assert action[0] == pytest.approx(v_expected, abs=1e-6)
        assert action[1] == pytest.approx(sign * omega, abs=1e-6)


def test_the_distance_does_not_change_the_action() -> None:
    agent = BlindAgent(1.0)
    near, far = agent.act(_obs(0.3, 0.5)), agent.act(_obs(0.3, 40.0))
    assert np.array_equal(near, far) and near[0] == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, 2.01, 5.0, float("nan"), float("inf"), "fast"])
def test_bad_speeds_are_refused_naming_the_range(bad) -> None:
    with pytest.raises(ConfigError, match=r"speed .*\(0, 2\.0\]"):
        BlindAgent(bad)
    with pytest.raises(ConfigError, match=r"speed"):
        AgentSpec(kind="blind", speed=bad)


def test_the_top_speed_is_the_action_bound() -> None:
    assert BlindAgent(2.0).speed == 2.0
    assert all(0 < v <= 2.0 for v in BLIND_SPEEDS)


def test_the_spec_parses_pickles_and_builds() -> None:
    import pickle

    spec = AgentSpec.parse("blind")
    assert spec.kind == "blind" and spec.speed == 1.0
    fast = pickle.loads(pickle.dumps(AgentSpec(kind="blind", speed=1.5)))
    agent = fast.build()
    assert isinstance(agent, BlindAgent) and agent.speed == 1.5
    with pytest.raises(ConfigError, match="blind agent only"):
        AgentSpec(kind="expert", speed=1.0)


# ---------------------------------------------------------------- a wall it cannot see
CELL = 0.25
SIDE = 161  # 40 m × 40 m
START = (-10.0, 0.0, 0.0)
GOAL = (10.0, 0.0)


def _flat(wall: bool) -> np.ndarray:
    """A flat 40 m map; with ``wall`` a band 1 m high, 1 m thick and 16 m long across the
    straight line from start to goal, half way, centred on it."""
    h = np.zeros((SIDE, SIDE), np.float32)
    if wall:
        coord = (np.arange(SIDE) - (SIDE - 1) / 2) * CELL  # row ↔ y, col ↔ x
        cols = np.abs(coord) <= 0.5
        rows = np.abs(coord) <= 8.0
        h[np.ix_(rows, cols)] = 1.0
    return h


class FlatBackend(Backend):
    """The flat map, with or without its wall (module level: picklable)."""

    def __init__(self, wall: bool) -> None:
        self.wall = wall

    def make_env(self, route, max_steps=None):
        import scppl

        return scppl.TerrainNavEnv(
            heightfield=_flat(self.wall),
            cell_size=CELL,
            start_pose=START,
            goalpoints=[GOAL],
            max_steps=max_steps or 600,
        )


def _sim():
    scppl = pytest.importorskip("scppl")
    if not hasattr(scppl, "TerrainNavEnv"):
        pytest.skip("scppl.TerrainNavEnv is not built yet")
    return scppl


def test_the_wall_stands_across_the_straight_line() -> None:
    h = _flat(True)
    assert h.max() == 1.0 and (h > 0).sum() == 5 * 65  # vertices spanning 1 m × 16 m
    centre = (SIDE - 1) // 2
    assert h[centre, centre] == 1.0 and h[centre, centre - 8] == 0.0


def test_blind_reaches_an_open_goal() -> None:
    _sim()
    trace = run_episode(BlindAgent(1.0), EvalRoute(0, 0), backend=FlatBackend(wall=False))
    assert trace.final_event == "success", trace.final_event
    assert len(trace.actions) < 300  # 19 m at about 1 m/s


def test_blind_fails_behind_a_wall_the_expert_drives_around() -> None:
    _sim()
    walled = FlatBackend(wall=True)
    blind = run_episode(BlindAgent(1.0), EvalRoute(0, 0), backend=walled, max_steps=400)
    assert not blind.success and blind.final_event in ("stuck", "rollover", "timeout")
    assert blind.positions[:, 0].max() < 0.5  # it never got over the wall
    expert = run_episode(ExpertAgent(), EvalRoute(0, 0), backend=walled, max_steps=600)
    assert expert.final_event == "success", expert.final_event
    assert np.abs(expert.positions[:, 1]).max() > 8.0  # round an end of the wall


# ---------------------------------------------------------------- the command line
def test_cli_refuses_a_negative_speed_in_one_line(capsys) -> None:
    assert cli.main(["evaluate", "--policy", "blind", "--speed", "-1"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("scppl: error: --speed")
    assert "(0, 2.0]" in err[0]


@pytest.mark.parametrize("speed", ["0", "nan", "2.5"])
def test_cli_refuses_other_bad_speeds(capsys, speed: str) -> None:
    assert cli.main(["evaluate", "--policy", "blind", "--speed", speed]) == cli.EXIT_USAGE
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("policy", [["--policy", "expert"], ["--run", "runs/x"], []])
def test_cli_refuses_a_speed_without_the_blind_policy(capsys, policy: list[str]) -> None:
    assert cli.main(["evaluate", *policy, "--speed", "1.0"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--speed is for --policy blind only" in err


def test_cli_evaluates_the_blind_agent_at_its_speed(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(evaluate, "Backend", FakeBackend)
    argv = ["evaluate", "--policy", "blind", "--speed", "0.6", "--terrain-seeds", "1000"]
    argv += ["--routes-per-seed", "1", "--workers", "1", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    data = json.loads((tmp_path / "eval.json").read_text())
    assert data["agent"] == {"kind": "blind", "run_dir": None, "seed": 0, "speed": 0.6}
    assert data["num_episodes"] == 1


# ---------------------------------------------------------------- the reference row
@pytest.mark.usefixtures("fake_policies")
def test_the_blind_row_is_chosen_on_validation_routes_and_tabulated(
    tmp_path: Path, monkeypatch
) -> None:
    # On the stand-in env, success at every speed ties: the lower speed wins unless one
    # completes more. Make 1.0 m/s the only winner to see the choice follow the numbers.
    real = rollout.BlindAgent.act

    def act(self, obs):
        a = real(self, obs)
        return a if self.speed == 1.0 else np.zeros(2, np.float32)

    monkeypatch.setattr(rollout.BlindAgent, "act", act)
    setting = Setting(
        out=tmp_path / "res",
        seeds=1,
        steps=50,
        methods=("bc", "sc-ppl"),
        routes=ROUTES,
        workers=1,
        max_steps=200,
        record=False,
        expert_row=False,
        quick=True,
    )
    result = reproduce.reproduce(
        setting, train_fn=FakeTrainer(), backend=FakeBackend(), build=fake_build
    )
    out = setting.out
    blind = result["blind"]
    assert blind["speed"] == 1.0
    assert blind["validation"]["1.0"]["success"] == 1.0
    assert blind["validation"]["0.6"]["success"] == 0.0
    assert len(blind["validation_routes"]) == len(ROUTES)  # quick: as many as the study's
    assert not any(is_heldout(_route(n)) for n in blind["validation_routes"])
    assert result["aggregate"]["blind"]["success"][0] == 1.0
    for table in ("table1.md", "table2.md"):
        assert "| Blind (no perception, 1.0 m/s) |" in (out / table).read_text(), table
    assert "blind," in (out / "table1.csv").read_text()
    dirs = sorted(p.name.rsplit("-", 1)[0] for p in (out / "runs").glob("blind-*"))
    assert dirs == ["blind-v0.6", "blind-v1.0", "blind-v1.0", "blind-v1.5"]
    pairs = {(d["a"], d["b"]) for d in result["paired"]}
    assert ("sc-ppl", "blind") in pairs and ("bc", "blind") in pairs
    assert "| SC-PPL − Blind (no perception) |" in (out / "paired.md").read_text()

    # --no-blind leaves the row out; a rerun evaluates nothing again
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/blind-*/eval.json")}
    reproduce.reproduce(setting, train_fn=FakeTrainer(), backend=FakeBackend(), build=fake_build)
    assert stamps == {p: p.stat().st_mtime_ns for p in out.glob("runs/blind-*/eval.json")}
    setting.only_finished = True  # the row is tabulated from its cached evaluations
    trainer = FakeTrainer()
    result = reproduce.reproduce(setting, train_fn=trainer, backend=FakeBackend(), build=fake_build)
    assert trainer.calls == []
    assert result["blind"]["speed"] == 1.0 and result["aggregate"]["blind"]["success"][0] == 1.0
    assert stamps == {p: p.stat().st_mtime_ns for p in out.glob("runs/blind-*/eval.json")}
    setting.blind_row = False
    result = reproduce.reproduce(
        setting, train_fn=FakeTrainer(), backend=FakeBackend(), build=fake_build
    )
    assert "blind" not in result["aggregate"] and "Blind" not in (out / "table1.md").read_text()


@pytest.mark.parametrize(
    ("drives", "chosen"),
    [({1.5}, 1.5), ({0.6, 1.5}, 0.6), ({1.0, 1.5}, 1.0), (set(), 0.6)],
)
def test_the_best_validation_speed_wins_and_a_tie_goes_to_the_slower(
    tmp_path: Path, monkeypatch, drives: set[float], chosen: float
) -> None:
    # Speeds in ``drives`` all drive as 1.5 m/s does (so they tie); the others stand still.
    real, fast = rollout.BlindAgent.act, BlindAgent(1.5)

    def act(self, obs):
        return real(fast, obs) if self.speed in drives else np.zeros(2, np.float32)

    monkeypatch.setattr(rollout.BlindAgent, "act", act)
    setting = Setting(out=tmp_path, routes=ROUTES[:1], workers=1, max_steps=200, quick=True)
    choice, row = blind_reference(tmp_path, setting, FakeBackend())
    assert choice["speed"] == row.speed == chosen
    assert {float(v): r["success"] for v, r in choice["validation"].items()} == {
        v: float(v in drives) for v in BLIND_SPEEDS
    }
    assert row.evaluation["agent"]["speed"] == chosen
    assert row.evaluation["routes"] == [ROUTES[0].name]


def _route(name: str) -> EvalRoute:
    t, r = name.removeprefix("t").split("-r")
    return EvalRoute(int(t), int(r))


def test_no_blind_is_a_reproduce_option() -> None:
    parser = cli.build_parser(with_train=False)
    assert reproduce.setting_from_args(parser.parse_args(["reproduce"])).blind_row
    ns = parser.parse_args(["reproduce", "--no-blind", "--quick"])
    setting = reproduce.setting_from_args(ns)
    assert not setting.blind_row
    routes = blind_validation_routes(setting)
    assert len(routes) == len(setting.routes) and not any(is_heldout(r) for r in routes)
