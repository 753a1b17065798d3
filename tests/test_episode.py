"""The one episode loop (:mod:`scppl.episode`): start, step, stop, replay, the seed rule."""

from __future__ import annotations

import numpy as np

from fake_env import FakeExpert, FakeTerrainNavEnv
from scppl.episode import (
    Episode,
    Observer,
    Replay,
    Step,
    episode_seed,
    run_episode,
    start_episode,
    step_episode,
)


class ExpertDriver:
    def __init__(self) -> None:
        self.resets = 0

    def reset(self, ep: Episode) -> None:
        self.resets += 1

    def act(self, ep: Episode) -> np.ndarray:
        return ep.expert.act(ep.sim.state())


class Log(Observer):
    def __init__(self, name: str, calls: list) -> None:
        self.name, self.calls, self.steps = name, calls, []

    def on_reset(self, ep: Episode) -> None:
        self.calls.append((self.name, "reset", ep.t))

    def on_step(self, ep: Episode, step: Step) -> None:
        assert ep.t == step.t + 1 and ep.obs is step.next_obs and ep.done == step.done
        self.calls.append((self.name, "step", step.t))
        self.steps.append(step)


def test_the_seed_rule():
    assert episode_seed(0, 5) == 5
    assert episode_seed(3, 2) == 3 * 1_000_003 + 2


def test_an_episode_runs_to_its_end_with_observers_in_order():
    calls: list = []
    a, b, driver = Log("a", calls), Log("b", calls), ExpertDriver()
    ep = start_episode(FakeTerrainNavEnv(max_steps=40), 7, FakeExpert, driver, [a, b])
    assert driver.resets == 1 and ep.seed == 7 and isinstance(ep.expert, FakeExpert)
    assert calls == [("a", "reset", 0), ("b", "reset", 0)]
    run_episode(ep, driver, [a, b])
    assert ep.done and ep.t == len(a.steps) == len(b.steps) <= 40
    assert calls[2:4] == [("a", "step", 0), ("b", "step", 0)]
    assert [s.t for s in a.steps] == list(range(ep.t))
    assert a.steps[-1].done and not any(s.done for s in a.steps[:-1])
    assert all(s.action.dtype == np.float32 for s in a.steps)
    for before, after in zip(a.steps, a.steps[1:], strict=False):
        assert after.obs is before.next_obs


def test_until_stops_before_a_step_and_a_later_call_goes_on():
    env, driver = FakeTerrainNavEnv(max_steps=30), ExpertDriver()
    straight = Log("s", [])
    run_episode(start_episode(env, 1, FakeExpert, driver, [straight]), driver, [straight])
    log = Log("p", [])
    ep = start_episode(env, 1, FakeExpert, driver, [log])
    run_episode(ep, driver, [log], until=lambda: ep.t == 5)
    assert ep.t == 5 and not ep.done
    step_episode(ep, driver, [log])
    run_episode(ep, driver, [log])
    assert ep.t == straight.steps[-1].t + 1
    for x, y in zip(straight.steps, log.steps, strict=True):
        np.testing.assert_array_equal(x.action, y.action)
        np.testing.assert_array_equal(x.info["pose"], y.info["pose"])
        assert x.info["event"] == y.info["event"]


def test_a_replay_rebuilds_the_episode_and_a_decision_carries_its_action():
    class Decides:
        def reset(self, ep: Episode) -> None:
            pass

        def act(self, ep: Episode) -> object:
            return type("Decision", (), {"action": [1.0, 0.25], "why": "constant"})()

    env, log = FakeTerrainNavEnv(max_steps=12), Log("d", [])
    ep = start_episode(env, 2, None, Decides(), [log])
    run_episode(ep, Decides(), [log])
    assert ep.expert is None and log.steps[0].decision.why == "constant"
    actions = [s.action for s in log.steps]
    assert actions[0].tolist() == [1.0, 0.25]
    again = start_episode(env, 2)
    run_episode(again, Replay(actions), until=lambda: again.t == len(actions) - 1)
    assert again.sim.state().position.tolist() == log.steps[-2].info["pose"][:3].tolist()
