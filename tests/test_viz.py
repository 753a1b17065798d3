"""Rerun recordings: write an episode, read it back with rerun's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scppl import viz
from scppl.evaluate import AgentSpec, EvalRoute
from test_evaluate import FakeBackend, FakeEnv

ROUTE = EvalRoute(1000, 0)


def test_terrain_mesh_downsamples_and_colours_by_class():
    env = FakeEnv()
    verts, tris, cols = viz.terrain_mesh(env.heightfield, env.surface, env.cell_size, max_side=20)
    rows, ncols = env.heightfield.shape
    assert verts.shape[1] == 3 and len(verts) <= 22 * 22
    assert tris.max() < len(verts) and tris.dtype == np.uint32
    # corners span the whole grid, centred on the origin
    half = (ncols - 1) / 2 * env.cell_size
    assert verts[:, 0].min() == pytest.approx(-half) and verts[:, 0].max() == pytest.approx(half)
    assert {tuple(c) for c in cols} <= {tuple(c) for c in viz.SURFACE_COLORS}
    assert len({tuple(c) for c in cols}) > 1


def test_lidar_points_geometry():
    ranges = np.ones(675, np.float32)
    ranges[337] = 0.1  # straight ahead, 3 m
    ranges[0] = 0.5  # rightmost ray, -135°, 15 m
    pts = viz.lidar_points(ranges)
    assert len(pts) == 2
    np.testing.assert_allclose(pts[1], [3.0, 0.0, 0.0], atol=1e-5)
    ang = np.deg2rad(-135.0)
    np.testing.assert_allclose(pts[0], [15 * np.cos(ang), 15 * np.sin(ang), 0.0], atol=1e-4)


def test_quaternion_of_pure_yaw():
    q = viz.quat_from_rpy(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(q, [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)], atol=1e-12)


def test_recording_reads_back_with_every_entity(tmp_path: Path):
    out = tmp_path / "episode.rrd"
    trace = viz.record_episode(AgentSpec(kind="expert").build(), ROUTE, out, backend=FakeBackend())
    assert out.stat().st_size > 10_000
    entities = viz.read_entities(out)
    missing = [e for e in viz.expected_entities() if e not in entities]
    assert not missing, f"missing {missing} in {sorted(entities)}"
    assert "/world/expert_path" in entities and "/world/start" in entities
    assert entities["/world/robot"] == len(trace.actions) + 1  # reset pose + every step
    assert entities["/camera"] == len(trace.actions) + 1
    assert "/world/predicted" not in entities  # no monitor, no rollouts


def test_monitor_marks_interventions_and_predicted_rollouts(tmp_path: Path):
    from scppl.algorithms.intervention import TakeoverConfig

    out = tmp_path / "ppl.rrd"
    monitor = viz.PredictiveMonitor(TakeoverConfig(lookahead=3, corridor_m=0.05))  # it fires
    trace = viz.record_episode(
        AgentSpec(kind="expert").build(), ROUTE, out, backend=FakeBackend(), monitor=monitor
    )
    entities = viz.read_entities(out)
    for e in viz.expected_entities(with_monitor=True):
        assert e in entities, e
    assert entities["/world/predicted"] == len(trace.actions)
    assert entities.get("/world/interventions", 0) > 0
    assert entities["/world/intervention_sites"] == 1  # one static batch of every site


def test_monitor_judges_the_closed_loop_rollout():
    from scppl.algorithms.intervention import TakeoverConfig

    backend = FakeBackend()
    env = backend.make_env(ROUTE)
    env.reset()
    expert = backend.make_expert(env)
    monitor = viz.PredictiveMonitor(TakeoverConfig(lookahead=4, corridor_m=1.5, latch_steps=3))
    straight = lambda obs: np.array([1.0, 0.0], np.float32)  # noqa: E731
    pos, reason = monitor.check(env, np.array([1.0, 0.0]), expert, straight)
    assert pos.shape == (4, 3) and reason == ""
    assert env.x == 0.0 and env.t == 0  # the world is unchanged
    # spinning away from the path leaves the corridor within the look-ahead
    away = lambda obs: np.array([2.0, 2.0], np.float32)  # noqa: E731
    monitor = viz.PredictiveMonitor(TakeoverConfig(lookahead=10, corridor_m=0.3, latch_steps=3))
    _, reason = monitor.check(env, np.array([2.0, 2.0]), expert, away)
    assert reason == "corridor"
    assert [monitor.check(env, np.zeros(2), expert, straight)[1] for _ in range(2)] == [
        "latched",
        "latched",
    ]
    assert monitor.check(env, np.zeros(2), expert, straight)[1] == ""


def test_monitor_flags_a_stalling_novice_as_training_does():
    from scppl.algorithms.intervention import TakeoverConfig

    backend = FakeBackend()
    env = backend.make_env(ROUTE)
    env.reset()
    expert = backend.make_expert(env)
    parked = lambda obs: np.zeros(2, np.float32)  # noqa: E731
    monitor = viz.PredictiveMonitor(TakeoverConfig(lookahead=4, corridor_m=1.5))
    pos, reason = monitor.check(env, np.zeros(2), expert, parked)
    assert reason == "stall" and pos.shape == (4, 3)


def test_record_cli_on_the_real_env(tmp_path: Path):
    scppl = pytest.importorskip("scppl")
    if not hasattr(scppl, "TerrainNavEnv"):
        pytest.skip("scppl.TerrainNavEnv is not built yet")
    from scppl.cli import main

    out = tmp_path / "episode.rrd"
    assert (
        main(
            [
                "record",
                "--terrain-seed",
                "0",
                "--route-seed",
                "0",
                "--policy",
                "random",
                "--max-steps",
                "30",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    entities = viz.read_entities(out)
    for e in viz.expected_entities():
        assert e in entities, e
