"""The field expert (issue #29, part 2) against hand truth, on small constructed maps in the
real simulator: straight on flat ground, through a wall's gap, out of untraversable ground,
deterministic, and a pure function of (predicted) states."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scppl
from scppl.errors import PlanningError
from scppl.expert import Expert, ExpertConfig, FieldExpert, make_expert
from scppl.rollout import Backend
from scppl.types import ACTION_HIGH, ACTION_LOW, RobotState

CELL = 0.25
N = 121  # 30 m × 30 m


def grid_xy(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    c = (np.arange(n) - (n - 1) / 2) * CELL
    return np.meshgrid(c, c)  # X[row, col] = x(col), Y[row, col] = y(row)


def wall(x0: float, x1: float, y0: float, y1: float, h: np.ndarray | None = None) -> np.ndarray:
    """A 1 m high block over ``x0 ≤ x ≤ x1, y0 ≤ y ≤ y1`` (added to ``h``)."""
    x, y = grid_xy()
    out = np.zeros((N, N), np.float32) if h is None else h.copy()
    out[(x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)] += 1.0
    return out


def drive(heights, start, goals, expert_cls=FieldExpert, max_steps=600):
    """Close the loop in the simulator: ``(expert, positions (T, 3), final event)``."""
    env = scppl.TerrainNavEnv(
        heightfield=heights,
        cell_size=CELL,
        start_pose=start,
        goalpoints=goals,
        max_steps=max_steps,
    )
    env.reset(seed=0)
    u = env.unwrapped
    expert = expert_cls(env)
    positions, event, done = [], "running", False
    while not done:
        _, _, term, trunc, info = env.step(expert.act(u.state()))
        positions.append(np.asarray(info["pose"][:3]))
        event, done = str(info["event"]), bool(term or trunc)
    env.close()
    return expert, np.array(positions), event


def state_at(x: float, y: float, yaw: float, wp: int = 0, v: float = 0.0) -> RobotState:
    return RobotState(
        position=np.array([x, y, 0.0]),
        quaternion=np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]),
        rpy=np.array([0.0, 0.0, yaw]),
        lin_vel_body=np.array([v, 0.0, 0.0]),
        ang_vel_body=np.zeros(3),
        wheel_speeds=np.zeros(4),
        waypoint_index=wp,
        step=0,
    )


def test_flat_map_descent_is_the_straight_line_to_the_goal():
    a, b = np.array([-10.0, -3.0]), np.array([10.0, 3.0])
    flat = np.zeros((N, N), np.float32)
    expert, pos, event = drive(flat, (*a, 0.0), [b.tolist()])
    assert event == "success"
    # where A* plans, the reference path is A*'s (an optimal descent, A*'s tie-break)
    path_expert = Expert.from_map(flat, CELL, scppl.types.Route((*a, 0.0), b[None], 1.0))
    assert expert.reference == "astar"
    assert np.array_equal(expert.path, path_expert.path)
    assert np.allclose(expert.path[0, :2], a) and np.allclose(expert.path[-1, :2], b)
    # off track, the local descent from a cell 12 m from the goal is the straight line to it
    for p in ([-2.0, 0.0], [0.0, -6.0], [4.0, 9.0]):
        track = expert._local_track(0, np.array(p))
        q = track.xy[0]
        d = (b - q) / np.linalg.norm(b - q)
        off = np.abs((track.xy - q) @ np.array([-d[1], d[0]]))
        assert off.max() < 0.05, (p, off.max())  # not the octile detour (~2 m)
        assert np.allclose(track.xy[-1], b)


def test_the_field_and_astar_agree_on_the_optimal_cost():
    # A*'s path is a descent of the exact field: its cost is the field's value at the start
    from scppl import _native
    from scppl.planning.planner import _snap

    h = wall(0.0, 0.5, -15.0, 3.0)
    h = wall(-6.0, -5.5, -2.0, 12.0, h)
    route = scppl.types.Route((-9.0, 0.0, 0.0), np.array([[6.0, 0.0]]), 1.0)
    expert = FieldExpert.from_map(h, CELL, route)
    cm = expert.costmap
    s = _snap(cm, np.array([-9.0, 0.0]), "start", 0.5)
    cost = np.ascontiguousarray(cm.cost, np.float32)
    _, _, leg_costs = _native.plan_grid_path(cost, s, [expert.fields[0].goal_cell])
    assert leg_costs[0] == pytest.approx(expert.fields[0].field[s], rel=1e-9)
    assert leg_costs[0] > 1.05 * np.hypot(15.0, 0.0) / CELL  # it does detour round the walls


def test_goes_through_the_gap_in_a_wall():
    # a wall along x ∈ [0, 0.5] with a 3 m gap at y ∈ [3, 6]
    h = wall(0.0, 0.5, -15.0, 3.0)
    h = wall(0.0, 0.5, 6.0, 15.0, h)
    expert, pos, event = drive(h, (-6.0, 0.0, 0.0), [[6.0, 0.0]])
    assert event == "success"
    i = int(np.argmax(pos[:, 0] > 0.25))  # where it crosses the wall's line
    assert 3.0 < pos[i, 1] < 6.0, pos[i]
    assert not np.isfinite(expert.costmap.cost[expert.fields[0].cell_of(np.array([0.25, 0.0]))])


def test_facing_a_wall_it_backs_out_and_completes():
    # the nose 0.3 m from a wall between it and the goal: turning on the spot is blocked
    h = wall(0.0, 0.5, -3.0, 3.0)
    start = (-0.55, 0.0, 0.0)
    expert = FieldExpert.from_map(h, CELL, scppl.types.Route(start, np.array([[5.0, 0.0]]), 1.0))
    assert expert.blocked(state_at(*start))
    v, _ = expert.act(state_at(*start))
    assert v < 0  # it backs up first
    _, pos, event = drive(h, start, [[5.0, 0.0]])
    assert event == "success"
    assert pos[:20, 0].min() < start[0] - 0.1  # it did drive backwards


def test_started_on_untraversable_ground_it_drives_out_and_completes():
    rng = np.random.default_rng(0)
    x, y = grid_xy()
    h = np.where((np.abs(x + 6) < 1.0) & (np.abs(y) < 1.0), rng.uniform(0, 0.25, (N, N)), 0.0)
    h = h.astype(np.float32)
    start, goal = (-6.0, 0.0, 0.0), [[6.0, 0.0]]
    expert = FieldExpert(
        scppl.TerrainNavEnv(heightfield=h, cell_size=CELL, start_pose=start, goalpoints=goal)
    )
    cell = expert.fields[0].cell_of(np.array(start[:2]))
    assert not np.isfinite(expert.costmap.cost[cell])  # the start is untraversable
    with pytest.raises(PlanningError):  # so the path expert cannot even plan
        Expert(
            scppl.TerrainNavEnv(heightfield=h, cell_size=CELL, start_pose=start, goalpoints=goal)
        ).plan()
    _, _, event = drive(h, start, goal)
    assert event == "success"


def test_same_inputs_give_the_same_actions_bit_for_bit():
    h = wall(0.0, 0.5, -15.0, 3.0)
    route = scppl.types.Route((-6.0, 0.0, 0.3), np.array([[6.0, 0.0], [0.0, 8.0]]), 1.0)
    states = [
        state_at(x, y, yaw, wp, v)
        for x, y, yaw, wp, v in [
            (-6.0, 0.0, 0.3, 0, 0.0),
            (-2.0, 1.0, 2.5, 0, 0.8),
            (-0.4, -1.0, 0.0, 0, -0.3),
            (3.0, 4.0, -1.0, 1, 1.2),
            (0.2, 0.0, 1.0, 0, 0.0),  # inside the wall
        ]
    ]
    a = FieldExpert.from_map(h, CELL, route)
    b = FieldExpert.from_map(h.copy(), CELL, route)
    first = np.stack([a.act(s) for s in states])
    again = np.stack([a.act(s) for s in reversed(states)])[::-1]  # any order, memo warm
    other = np.stack([b.act(s) for s in states])
    assert first.tobytes() == again.tobytes() == other.tobytes()
    assert np.array_equal(a.path, b.path)


def test_act_on_predicted_states_is_bounded_and_pure():
    route = scppl.types.Route((-8.0, 0.0, 0.0), np.array([[8.0, 0.0]]), 1.0)
    expert = FieldExpert.from_map(np.zeros((N, N), np.float32), CELL, route)
    ahead = expert.act(state_at(-4.0, 0.0, 0.0, v=1.0))
    assert ahead[0] > 0.5 and abs(ahead[1]) < 0.1  # on the line, facing the goal: cruise
    behind = expert.act(state_at(-4.0, 0.0, math.pi))
    assert behind[0] == 0 and abs(behind[1]) > 0.5  # on track, goal behind: turn on the spot
    away = expert.act(state_at(-4.0, 2.0, math.pi))
    assert away[0] < 0  # off track (2 m), the way behind: back up, nose coming round
    assert np.all(expert.act(state_at(-4.0, 0.0, 0.0, wp=1)) == 0)  # route done
    for x in np.linspace(-12, 12, 7):
        for yaw in np.linspace(-3, 3, 5):
            act = expert.act(state_at(x, 3.0, yaw, v=0.5))
            assert act.dtype == np.float32 and act.shape == (2,)
            assert np.all(act >= ACTION_LOW) and np.all(act <= ACTION_HIGH)


def test_the_field_expert_is_the_default_and_the_path_expert_a_choice():
    env = scppl.TerrainNavEnv(
        heightfield=np.zeros((N, N), np.float32),
        cell_size=CELL,
        start_pose=(-5.0, 0.0, 0.0),
        goalpoints=[[5.0, 0.0]],
    )
    assert ExpertConfig().kind == "field"
    assert type(make_expert(env)) is FieldExpert
    assert type(make_expert(env, ExpertConfig(kind="path"))) is Expert
    assert type(Backend().make_expert(env)) is FieldExpert
    assert type(Backend(expert="path").make_expert(env)) is Expert
    with pytest.raises(ValueError):
        Backend(expert="nope")
