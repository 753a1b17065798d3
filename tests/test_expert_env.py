"""The expert in the real simulator: fixed routes succeed, act leaves the world alone."""

from __future__ import annotations

import numpy as np
import pytest

import scppl
from scppl.expert import Expert, build_costmap
from scppl.planning.planner import cost_at, resample

FIXED_ROUTES = [
    (0, 0),
    (1, 1),
    (2, 2),
    (3, 3),
    (4, 4),
]  # (terrain_seed, route_seed), at the default difficulty


def drive(env: scppl.TerrainNavEnv, expert: Expert) -> tuple[str, list[float], float]:
    """Expert closed loop to the end of the episode: final event, CTEs, max tilt."""
    u = env.unwrapped
    cte, tilt = [], 0.0
    while True:
        _, _, term, trunc, info = env.step(expert.act(u.state()))
        pose = info["pose"]
        cte.append(expert.cross_track_error(pose[:3]))
        tilt = max(tilt, float(np.abs(pose[3:5]).max()))
        if term or trunc:
            return str(info["event"]), cte, tilt


@pytest.mark.parametrize("terrain_seed, route_seed", FIXED_ROUTES)
def test_expert_succeeds_on_fixed_routes(terrain_seed, route_seed):
    env = scppl.TerrainNavEnv(terrain_seed=terrain_seed, route_seed=route_seed)
    expert = scppl.Expert(env)
    env.reset(seed=0)
    event, cte, tilt = drive(env, expert)
    assert event == "success"
    assert np.mean(cte) < 0.3
    assert tilt < np.radians(35)


def test_planned_path_on_env_terrain_is_clear():
    env = scppl.TerrainNavEnv(terrain_seed=11, route_seed=3)
    u = env.unwrapped
    expert = Expert(u)
    path = expert.plan()
    assert path.ndim == 2 and path.shape[1] == 3
    cm = build_costmap(u.heightfield, u.cell_size)
    assert np.all(np.isfinite(cost_at(cm, resample(path[:, :2], 0.02))))
    for m, g in enumerate(u.route.goalpoints):
        assert np.linalg.norm(path[expert.leg_ends[m], :2] - g) < 0.6


def test_act_is_pure_and_leaves_the_env_unchanged():
    env = scppl.TerrainNavEnv(terrain_seed=0, route_seed=0, imu_noise=0.01)
    u = env.unwrapped
    expert = Expert(u)
    env.reset(seed=3)
    for _ in range(20):
        env.step(expert.act(u.state()))
    snap = u.snapshot()
    state = u.state()
    first = expert.act(state)
    future = u.predict(np.array([1.0, 0.5], np.float32), horizon=2)
    for _, s in future:  # the SC-PPL use: label predicted states
        expert.act(s)
    for _ in range(10):
        np.testing.assert_array_equal(expert.act(state), first)
    after = u.state()
    np.testing.assert_array_equal(after.position, state.position)
    np.testing.assert_array_equal(after.lin_vel_body, state.lin_vel_body)
    # Stepping now replays exactly what stepping from the snapshot does.
    obs_a, *_ = env.step(first)
    u.restore(snap)
    obs_b, *_ = env.step(first)
    for k in obs_a:
        np.testing.assert_array_equal(obs_a[k], obs_b[k])


def test_expert_follows_the_env_to_a_new_route():
    env = scppl.TerrainNavEnv(terrain_seed=0, route_seed=0)
    expert = Expert(env)
    first = expert.plan().copy()
    env.reset(options={"route_seed": 5})
    second = expert.plan()
    assert not np.array_equal(first, second)
    start = np.asarray(env.unwrapped.route.start_pose[:2])
    assert np.linalg.norm(second[0, :2] - start) < 0.5
