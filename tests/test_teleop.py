"""Teleoperation: input mapping, takeovers, the drawn rollout, Minari datasets, train --demos.

Headless: SDL's dummy video driver and injected pygame events or scripted input. Most tests
drive the fake env (``fake_env.py``) to stay fast; the key-mapping-moves-the-robot test uses
the real simulator.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")
minari = pytest.importorskip("minari")

from fake_env import FAST_TRAIN_ARGS, FakeExpert, FakeTerrainNavEnv, real_env_available  # noqa: E402
from scppl.datasets import load_demonstrations  # noqa: E402
from scppl.errors import ConfigError  # noqa: E402
from scppl.preprocess import OBS_KEYS  # noqa: E402
from scppl.teleop import window  # noqa: E402
from scppl.teleop.config import TeleopConfig  # noqa: E402
from scppl.teleop.input import (  # noqa: E402
    Command,
    JoystickInput,
    KeyboardInput,
    NoJoystickError,
    ScriptedInput,
)
from scppl.teleop.session import TeleopSession  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


class LoggingEnv(gym.Wrapper):
    """The fake env, remembering every observation it returned and action it executed
    (predictions step ``env.unwrapped`` and bypass the log)."""

    def __init__(self, **kw):
        super().__init__(FakeTerrainNavEnv(**kw))
        self.seen: list[list[dict]] = []
        self.executed: list[list[np.ndarray]] = []

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.seen.append([{k: np.array(v) for k, v in obs.items()}])
        self.executed.append([])
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        self.seen[-1].append({k: np.array(v) for k, v in out[0].items()})
        self.executed[-1].append(np.array(action, np.float32))
        return out


def session(tmp_path, source, *, env=None, **kw) -> TeleopSession:
    kw.setdefault("max_steps", 12)
    config = TeleopConfig(
        realtime=False,
        datasets_path=str(tmp_path / "datasets"),
        dataset_id="scppl/test-v0",
        **kw,
    )
    make_env = (lambda **o: env) if env is not None else (lambda **o: LoggingEnv(**o))
    return TeleopSession(config, source, make_env=make_env, make_expert=FakeExpert)


def key(kind: int, code: int) -> None:
    pygame.event.post(pygame.event.Event(kind, key=code, mod=0, unicode="", scancode=0))


@pytest.fixture(autouse=True)
def _pygame_display():
    pygame.display.init()
    yield
    pygame.display.quit()


# -- input --------------------------------------------------------------------------------
def test_keyboard_maps_held_keys_to_velocity_and_takeover():
    pygame.display.set_mode((8, 8))
    kb = KeyboardInput(linear_speed=1.5, angular_speed=0.5)
    key(pygame.KEYDOWN, pygame.K_w)
    key(pygame.KEYDOWN, pygame.K_a)
    cmd = kb.read(pygame.event.get(), 0)
    assert cmd.action.tolist() == [1.5, 0.5] and not cmd.takeover
    key(pygame.KEYUP, pygame.K_w)
    key(pygame.KEYUP, pygame.K_a)
    key(pygame.KEYDOWN, pygame.K_s)
    key(pygame.KEYDOWN, pygame.K_d)
    key(pygame.KEYDOWN, pygame.K_SPACE)
    cmd = kb.read(pygame.event.get(), 1)
    assert cmd.action.tolist() == [-1.5, -0.5] and cmd.takeover
    cmd = kb.read([], 2)  # no new events: the keys are still held
    assert cmd.takeover and cmd.action.tolist() == [-1.5, -0.5]
    key(pygame.KEYUP, pygame.K_SPACE)
    key(pygame.KEYDOWN, pygame.K_e)
    cmd = kb.read(pygame.event.get(), 3)
    assert not cmd.takeover and cmd.pause and not cmd.reset
    key(pygame.KEYDOWN, pygame.K_r)
    assert kb.read(pygame.event.get(), 4).reset


def test_keyboard_rejects_a_speed_outside_the_action_bounds():
    with pytest.raises(ConfigError, match="linear_speed"):
        KeyboardInput(linear_speed=3.0)


def test_no_joystick_is_a_clear_error_naming_the_keyboard():
    with pytest.raises(NoJoystickError, match="--input keyboard"):
        JoystickInput()


def test_no_joystick_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO / "python"), "SDL_VIDEODRIVER": "dummy"}
    proc = subprocess.run(
        [sys.executable, "-m", "scppl.cli", "teleop", "--drive", "--input", "joystick",
         "--headless", "--datasets-path", str(tmp_path)],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("scppl: error: no joystick found")
    assert "--input keyboard" in lines[0] and "Traceback" not in proc.stderr


# -- the real robot moves as commanded ----------------------------------------------------
@pytest.mark.skipif(not real_env_available(), reason="needs the built simulator")
def test_injected_keys_drive_the_real_robot(tmp_path):
    s = TeleopSession(
        TeleopConfig(
            realtime=False,
            max_steps=40,
            datasets_path=str(tmp_path / "datasets"),
            dataset_id="scppl/keys-v0",
        ),
        KeyboardInput(),
    )
    s._events()  # opens the window, so events can be posted
    s._start_episode()
    sim = s.env.unwrapped
    start = sim.state()
    key(pygame.KEYDOWN, pygame.K_w)
    for _ in range(15):
        s.control_step()
    mid = sim.state()
    heading = np.array([np.cos(start.yaw), np.sin(start.yaw)])
    assert float((mid.position[:2] - start.position[:2]) @ heading) > 0.5  # W: forward
    key(pygame.KEYUP, pygame.K_w)
    key(pygame.KEYDOWN, pygame.K_a)
    for _ in range(10):
        s.control_step()
    turned = np.angle(np.exp(1j * (sim.state().yaw - mid.yaw)))
    assert turned > 0.3  # A: yaw increases
    assert s.last["takeover"]  # --drive: every step is the person's
    s.run()


# -- takeovers ----------------------------------------------------------------------------
def test_space_takes_over_exactly_for_the_held_steps(tmp_path):
    s = session(tmp_path, KeyboardInput(), mode="supervise", method="hg-dagger", max_steps=10)
    s._events()
    flags, human = [], []
    for t in range(10):
        if t == 3:
            key(pygame.KEYDOWN, pygame.K_SPACE)
            key(pygame.KEYDOWN, pygame.K_w)
        if t == 7:
            key(pygame.KEYUP, pygame.K_SPACE)
        s.control_step()
        flags.append(s.last["takeover"])
        human.append(s.last["command"].action)
    assert flags == [False] * 3 + [True] * 4 + [False] * 3
    demos = s.algo.demos
    assert len(demos) == 4
    np.testing.assert_array_equal(demos.data["action"][:4], np.stack(human[3:7]))
    np.testing.assert_array_equal(demos.data["action"][:4, 0], [1.0] * 4)  # W held
    seen = s.env.seen[0]
    for i, t in enumerate(range(3, 7)):
        for k in OBS_KEYS:
            np.testing.assert_array_equal(demos.data[k][i], seen[t][k])
    executed = s.env.executed[0]
    for t in range(3, 7):  # the person's action is executed while they hold takeover
        np.testing.assert_array_equal(executed[t], human[t])
    s.run()


@pytest.mark.parametrize("method", ["ppl", "sc-ppl"])
def test_supervised_preference_learner_stores_L_pairs_per_takeover_step(tmp_path, method):
    held = {2, 3, 4, 8}
    script = ScriptedInput(lambda t: Command(np.array([0.8, 0.1], np.float32), takeover=t in held))
    s = session(tmp_path, script, mode="supervise", method=method, L=3, max_steps=12)
    summary = s.run()
    assert summary["takeover_steps"] == len(held)
    assert summary["buffer_sizes"] == {"D_h": len(held), "D_pref": 3 * len(held)}
    np.testing.assert_array_equal(
        s.algo.demos.data["action"][: len(held)], np.tile(np.float32([0.8, 0.1]), (len(held), 1))
    )
    assert summary["interventions"] == 2


# -- the drawn rollout --------------------------------------------------------------------
def test_the_drawn_rollout_is_the_one_the_rule_evaluated_and_red_when_it_fails(tmp_path):
    s = session(tmp_path, ScriptedInput([Command(np.array([-1.0, 0.0], np.float32))]))
    evaluated: list[np.ndarray] = []
    inner = s.rule.predict_failure

    def spy(*args, **kw):
        reason = inner(*args, **kw)
        evaluated.append(np.array(s.rule.last_positions))
        return reason

    s.rule.predict_failure = spy
    s._events()
    frames: list[window.Frame] = []
    draw = s.view.draw
    s.view.draw = lambda f: (frames.append(f), draw(f))[1]
    s.control_step()  # reversing: no progress along the path, the rule predicts a stall
    assert s.last["reason"] == "stall"
    np.testing.assert_array_equal(frames[-1].rollout, evaluated[-1])
    assert len(evaluated[-1]) == s.config.horizon + 1 and frames[-1].rollout_fails
    for p in s.view.world_to_screen(frames[-1].rollout[1:]):
        assert s.view.pixel(p) == window.FAIL_COLOUR
    s.run()


def test_an_accepted_rollout_is_drawn_green(tmp_path):
    env = LoggingEnv()
    expert_input = ScriptedInput.from_expert(lambda: (s.expert, s.env))
    s = session(tmp_path, expert_input, env=env)
    s._events()
    s.control_step()
    assert s.last["reason"] == ""
    rollout = s.last["rollout"]
    assert len(rollout) == s.config.horizon + 1
    for p in s.view.world_to_screen(rollout[1:]):
        assert s.view.pixel(p) == window.OK_COLOUR
    s.view.save(str(tmp_path / "frame.png"))
    assert (tmp_path / "frame.png").stat().st_size > 0
    s.run()


# -- datasets -----------------------------------------------------------------------------
def drive_two_episodes(tmp_path) -> tuple[TeleopSession, dict]:
    env = LoggingEnv(max_steps=6)
    script = ScriptedInput(
        lambda t: Command(np.array([0.5 + 0.1 * t, 0.2], np.float32), takeover=t % 3 == 0)
    )
    s = session(tmp_path, script, env=env, mode="supervise", method="hg-dagger", episodes=2)
    return s, s.run()


def test_a_run_loads_back_through_minari_with_what_was_executed(tmp_path, monkeypatch):
    s, summary = drive_two_episodes(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    dataset = minari.load_dataset(summary["dataset_id"])
    episodes = list(dataset.iterate_episodes())
    assert len(episodes) == 2 and dataset.total_steps == summary["steps"] == 12
    for ep, seen, executed in zip(episodes, s.env.seen, s.env.executed, strict=True):
        assert ep.observations["camera"].dtype == np.uint8
        for k in OBS_KEYS:
            np.testing.assert_array_equal(ep.observations[k], np.stack([o[k] for o in seen]))
        np.testing.assert_array_equal(ep.actions, np.stack(executed))
        take = ep.infos["takeover"][1:]
        human = ep.infos["human_action"][1:]
        novice = ep.infos["novice_action"][1:]
        np.testing.assert_array_equal(ep.actions[take], human[take])
        np.testing.assert_array_equal(ep.actions[~take], novice[~take])
        assert ep.infos["event"][0] == "reset"
    flags = np.concatenate([ep.infos["takeover"][1:] for ep in episodes])
    assert flags.tolist() == [t % 3 == 0 for t in range(12)]


def test_train_demos_puts_exactly_the_taken_over_steps_into_D_h(tmp_path):
    from scppl.train import TrainConfig, Trainer

    s, summary = drive_two_episodes(tmp_path)
    steps = [(o, a) for seen, ex in zip(s.env.seen, s.env.executed, strict=True)
             for o, a in zip(seen[:-1], ex, strict=True)]  # fmt: skip
    taken = [steps[t] for t in range(12) if t % 3 == 0]
    config = TrainConfig(
        method="bc", out=str(tmp_path / "run"), demos=summary["dataset_path"], **FAST_TRAIN_ARGS
    )
    trainer = Trainer(config)
    demos = trainer.algo.demos
    assert len(demos) == len(taken) == 4
    assert demos.capacity == config.steps + 4  # the online budget stays free
    for i, (obs, action) in enumerate(taken):
        np.testing.assert_array_equal(demos.data["action"][i], action)
        for k in OBS_KEYS:
            np.testing.assert_array_equal(demos.data[k][i], obs[k])


def test_scppl_train_demos_trains_on_them(tmp_path):
    from scppl.train import TrainConfig, train

    _, summary = drive_two_episodes(tmp_path)
    config = TrainConfig(
        method="bc",
        steps=30,
        out=str(tmp_path / "run"),
        demos=summary["dataset_path"],
        **FAST_TRAIN_ARGS,
    )
    result = train(config)
    assert result["demonstrations"] == 4
    assert result["buffer_sizes"]["D_h"] == 4 + result["total_steps"]


def test_a_drive_dataset_is_all_demonstrations(tmp_path):
    env = LoggingEnv(max_steps=5)
    s = session(tmp_path, ScriptedInput([Command(np.array([1.0, 0.0], np.float32))]), env=env)
    summary = s.run()
    demos = load_demonstrations(summary["dataset_path"])
    assert len(demos) == 5 and demos.episodes == 1
    np.testing.assert_array_equal(demos.actions, np.tile([1.0, 0.0], (5, 1)))


class NoProprioEnv(LoggingEnv):
    """The fake env as datasets were recorded before the ``proprio`` observation existed."""

    def __init__(self, **kw):
        super().__init__(**kw)
        keep = {k: v for k, v in self.env.observation_space.items() if k != "proprio"}
        self.observation_space = gym.spaces.Dict(keep)

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return {k: v for k, v in obs.items() if k != "proprio"}, info

    def step(self, action):
        obs, *rest = super().step(action)
        return ({k: v for k, v in obs.items() if k != "proprio"}, *rest)


def test_a_dataset_recorded_before_proprio_loads_with_the_previous_action(
    tmp_path, capsys, monkeypatch
):
    env = NoProprioEnv(max_steps=5)
    script = ScriptedInput(lambda t: Command(np.array([0.5 + 0.1 * t, -0.2], np.float32)))
    summary = session(tmp_path, script, env=env).run()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    dataset = minari.load_dataset(summary["dataset_id"])
    assert "proprio" not in next(iter(dataset.iterate_episodes())).observations
    demos = load_demonstrations(summary["dataset_path"])
    assert "proprio" in capsys.readouterr().err.split("warning:")[1]
    assert len(demos) == 5 and demos.obs["proprio"].dtype == np.float32
    executed = np.stack(env.executed[0])
    expected = np.zeros((5, 4), np.float32)
    expected[1:, 2:] = executed[:-1]  # the previous action; none at the first step
    np.testing.assert_array_equal(demos.obs["proprio"], expected)
    np.testing.assert_array_equal(demos.actions, executed)


def test_a_dataset_recorded_with_proprio_loads_it_as_recorded(tmp_path, capsys):
    env = LoggingEnv(max_steps=4)
    summary = session(
        tmp_path, ScriptedInput([Command(np.array([1.0, 0.5], np.float32))]), env=env
    ).run()
    demos = load_demonstrations(summary["dataset_path"])
    assert "warning" not in capsys.readouterr().err
    seen = np.stack([o["proprio"] for o in env.seen[0][:-1]])
    np.testing.assert_array_equal(demos.obs["proprio"], seen)
    np.testing.assert_array_equal(seen[1:, 2:], np.tile([1.0, 0.5], (3, 1)))


def test_demos_of_another_kind_of_dataset_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="not a Minari dataset"):
        load_demonstrations(tmp_path / "nothing-here")
    with pytest.raises(ConfigError, match="no D_h"):
        from scppl.train import TrainConfig, Trainer

        _, summary = drive_two_episodes(tmp_path)
        Trainer(TrainConfig(method="moe", demos=summary["dataset_path"], **FAST_TRAIN_ARGS))


def test_a_dataset_id_is_never_overwritten(tmp_path):
    ids = []
    for _ in range(2):
        s = session(tmp_path, ScriptedInput([Command()]), max_steps=2)
        ids.append(s.run()["dataset_id"])
    assert ids == ["scppl/test-v0", "scppl/test-v1"]


# -- the run hash -------------------------------------------------------------------------
def test_demos_unset_leaves_run_hashes_as_they_were():
    from scppl.studies.runs import config_hash
    from scppl.train import TrainConfig

    kept = [f for f in dataclasses.fields(TrainConfig) if f.name != "demos"]
    Legacy = dataclasses.make_dataclass(
        "Legacy", [(f.name, f.type, dataclasses.field(default=f.default,
                    default_factory=f.default_factory)) for f in kept]
    )  # fmt: skip
    argv = ["--method", "ppl"]
    before = config_hash(argv, Legacy(method="ppl"))
    assert config_hash(argv, TrainConfig(method="ppl")) == before
    assert config_hash(argv, TrainConfig(method="ppl", demos="d")) != before


def test_a_slid_forecast_draws_the_positions_a_full_prediction_gives(tmp_path):
    from scppl.algorithms.intervention import PredictiveTakeover

    s = session(
        tmp_path,
        ScriptedInput([Command()]),
        mode="supervise",
        method="hg-dagger",
        train_overrides={"min_progress_mps": 0.0},  # an untrained novice barely moves
        max_steps=40,  # a forecast reaching the step limit is not kept
    )
    s._events()
    s._start_episode()
    full_rule = PredictiveTakeover(dataclasses.replace(s.rule.config, reuse_forecast=False))
    compared = 0
    for _ in range(8):
        sim, obs = s.env.unwrapped, s.obs
        reason = full_rule.predict_failure(sim, s.expert, s.novice(obs), s.novice)
        expected = np.array(full_rule.last_positions)
        slid_before = s.rule.rollouts["slid"]
        s.control_step()
        assert s.last["reason"] == reason
        if not reason:
            np.testing.assert_array_equal(s.last["rollout"], expected)
            compared += s.rule.rollouts["slid"] > slid_before
    assert compared >= 6  # the novice drove on, and the rule slid its forecast
    s.run()


@pytest.mark.skipif(not real_env_available(), reason="needs the built simulator")
def test_scppl_teleop_drive_headless_writes_a_dataset(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO / "python")}
    proc = subprocess.run(
        [sys.executable, "-m", "scppl.cli", "teleop", "--drive", "--headless",
         "--max-steps", "4", "--datasets-path", str(tmp_path), "--dataset-id", "me/drive-v3"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "4 steps" in proc.stdout and "me/drive-v3" in proc.stdout
    demos = load_demonstrations(tmp_path / "me" / "drive-v3")
    assert len(demos) == 4 and not demos.actions.any()  # no key pressed: standing still


def test_train_takes_demos_on_the_command_line():
    import argparse

    from scppl.train import add_train_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    assert config_from_args(parser.parse_args(["--demos", "me/drive-v3"])).demos == "me/drive-v3"
    assert config_from_args(parser.parse_args([])).demos is None


class HalfwayEnv(LoggingEnv):
    """Reports 37 % route completion and a waypoint event on every executed step."""

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, {**info, "event": "waypoint",
                                                    "route_completion": 0.37}  # fmt: skip


def test_the_drawn_hud_reports_the_last_step_and_the_takeover_share(tmp_path):
    script = ScriptedInput(lambda t: Command(np.array([1.0, 0.0], np.float32), takeover=t < 1))
    s = session(tmp_path, script, env=HalfwayEnv(), mode="supervise", method="hg-dagger")
    s._events()
    huds: list[list[str]] = []
    draw = s.view.draw
    s.view.draw = lambda f: (huds.append(list(f.hud)), draw(f))[1]
    for _ in range(4):
        s.control_step()
    assert "event: waypoint" not in huds[0]  # drawn before the first step
    for lines in huds[1:]:
        assert "event: waypoint" in lines and "route completion: 37%" in lines
    assert "takeover: 25% of steps, 1 interventions" in huds[3]
    assert "episode 1/1  step 3" in huds[3]
    s.run()


def test_importing_scppl_and_its_trainer_needs_neither_pygame_nor_minari():
    code = (
        "import sys, scppl, scppl.train, scppl.cli, scppl.datasets; "
        "scppl.cli.build_parser(); "
        "print(sorted(m for m in ('pygame', 'minari') if m in sys.modules))"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO / "python")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_default_rollout_horizon_is_the_lookahead_rule_s_in_training():
    # The window shows the H the learner's lookahead rule is trained with; the CLI agrees.
    from scppl.algorithms.intervention import TakeoverConfig
    from scppl.cli import build_parser
    from scppl.train import TrainConfig

    assert TeleopConfig().horizon == TakeoverConfig().lookahead == TrainConfig().lookahead
    ns = build_parser().parse_args(["teleop", "--drive"])
    assert ns.horizon == TeleopConfig().horizon
