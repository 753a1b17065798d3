"""The open-loop fit and the run diagnostics (scppl.fit) against values computed by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from scppl.fit import expert_states, open_loop_fit, training_routes, visited_routes
from scppl.heldout import EvalRoute, heldout_routes

ACTIONS = np.array([[0.5, 0.1], [1.0, -0.2], [1.5, 0.3], [0.0, 0.0]], np.float32)
OBS = {"goal": np.arange(8, dtype=np.float32).reshape(4, 2)}


def test_a_perfect_copy_fits_exactly_and_an_offset_shows_in_the_rms_only() -> None:
    exact = open_loop_fit(lambda o: ACTIONS[: len(o["goal"])], OBS, ACTIONS)
    assert exact["v_rms"] == 0.0 and exact["w_rms"] == 0.0
    assert exact["v_corr"] == pytest.approx(1.0) and exact["w_corr"] == pytest.approx(1.0)
    # v off by +0.2 everywhere, ω negated: RMS 0.2 and 2·rms(ω); correlations +1 and −1
    other = ACTIONS * np.array([1.0, -1.0], np.float32) + np.array([0.2, 0.0], np.float32)
    fit = open_loop_fit(lambda o: other, OBS, ACTIONS, chunk=4)
    assert fit["v_rms"] == pytest.approx(0.2, abs=1e-6)
    assert fit["w_rms"] == pytest.approx(2 * math.sqrt(np.mean(ACTIONS[:, 1] ** 2)), abs=1e-6)
    assert fit["v_corr"] == pytest.approx(1.0) and fit["w_corr"] == pytest.approx(-1.0)
    assert fit["states"] == 4.0


def test_the_fit_is_computed_in_chunks_without_changing_it() -> None:
    calls: list[int] = []

    def act(o):
        calls.append(len(o["goal"]))
        return ACTIONS[2 * len(calls) - 2 : 2 * len(calls)] if len(o["goal"]) == 2 else ACTIONS

    assert open_loop_fit(act, OBS, ACTIONS, chunk=2)["v_rms"] == 0.0 and calls == [2, 2]


def test_a_constant_policy_has_no_correlation() -> None:
    fit = open_loop_fit(lambda o: np.zeros((len(o["goal"]), 2)), OBS, ACTIONS)
    assert math.isnan(fit["v_corr"]) and math.isnan(fit["w_corr"])


def test_the_expert_states_are_its_episode_step_for_step() -> None:
    from scppl.rollout import Backend, ExpertAgent, run_episode

    backend, route = Backend(), heldout_routes()[0]
    obs, actions = expert_states([route], backend, max_steps=40)
    trace = run_episode(ExpertAgent(), route, backend=backend, max_steps=40)
    np.testing.assert_array_equal(actions, trace.actions)
    assert obs["camera"].shape == (40, 3, 64, 64) and obs["goal"].shape == (40, 2)
    env = backend.make_env(route, 40)
    first, _ = env.reset(seed=route.route_seed)
    for k in first:  # the first state is the reset observation the expert acted on
        np.testing.assert_array_equal(obs[k][0], first[k])


def test_a_runs_training_routes_come_from_its_config(tmp_path: Path) -> None:
    config = {"train_terrain_seeds": [3, 4], "train_route_seeds": [0, 1], "route_scale": "study"}
    assert training_routes(config) == [
        EvalRoute(3, 0, "study"),
        EvalRoute(3, 1, "study"),
        EvalRoute(4, 0, "study"),
        EvalRoute(4, 1, "study"),
    ]
    legacy = json.loads(
        (Path(__file__).parents[1] / "results/full/runs/bc-s0-98320e22a8/config.json").read_text()
    )
    assert {r.scale for r in training_routes(legacy)} == {legacy.get("route_scale") or "long"}
    # null: the env's default scale (a run trained since scales existed, at the default)
    default = {**config, "route_scale": None}
    assert {r.scale for r in training_routes(default)} == {"blocked"}
    older = {k: v for k, v in config.items() if k != "route_scale"}  # before route scales
    assert {r.scale for r in training_routes(older)} == {"long"}


def test_the_closed_loop_check_drives_routes_in_training_order() -> None:
    config = {"train_terrain_seeds": [3, 4, 5], "train_route_seeds": [0, 1], "route_scale": "study"}
    # the Trainer cycles route seed outer, terrain seed inner
    assert visited_routes(config, limit=4) == [
        EvalRoute(3, 0, "study"),
        EvalRoute(4, 0, "study"),
        EvalRoute(5, 0, "study"),
        EvalRoute(3, 1, "study"),
    ]
    assert len(visited_routes(config)) == 6  # fewer routes than the limit: all of them


def test_diagnostics_need_a_trained_run(tmp_path: Path) -> None:
    from scppl.evaluate import evaluate_run
    from scppl.rollout import AgentSpec

    with pytest.raises(ValueError, match="trained run"):
        evaluate_run(
            tmp_path,
            routes=heldout_routes()[:1],
            workers=1,
            progress=False,
            spec=AgentSpec(kind="blind"),
            diagnostics=True,
            log=None,
        )
