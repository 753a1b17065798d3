"""The expert without the simulator: cost map, A*, smoothing, pursuit, unicycle closed loop."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from scppl import _native
from scppl.errors import PlanningError
from scppl.expert import (
    CostmapConfig,
    Expert,
    ExpertConfig,
    PursuitConfig,
    build_costmap,
    plan_path,
    plan_route,
)
from scppl.planning.planner import cost_at, resample, surface_height
from scppl.types import ACTION_HIGH, ACTION_LOW, RobotState, Route

CELL = 0.25
N = 161  # 40 m × 40 m


def grid_xy(n: int = N, cell: float = CELL) -> tuple[np.ndarray, np.ndarray]:
    """World x (cols) and y (rows) of every cell."""
    c = (np.arange(n) - (n - 1) / 2) * cell
    return np.meshgrid(c, c)  # X[row, col] = x(col), Y[row, col] = y(row)


def hill(height: float, sigma: float, cx: float = 0.0, cy: float = 0.0) -> np.ndarray:
    """A Gaussian hill; its steepest slope is height / (sigma · √e)."""
    x, y = grid_xy()
    return (height * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma**2))).astype(np.float32)


def state_at(
    x: float,
    y: float,
    yaw: float,
    wp: int = 0,
    v: float = 0.0,
    w: float = 0.0,
    z: float = 0.0,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> RobotState:
    return RobotState(
        position=np.array([x, y, z]),
        quaternion=np.array([0.0, 0.0, 0.0, 1.0]),
        rpy=np.array([roll, pitch, yaw]),
        lin_vel_body=np.array([v, 0.0, 0.0]),
        ang_vel_body=np.array([0.0, 0.0, w]),
        wheel_speeds=np.zeros(4),
        waypoint_index=wp,
        step=0,
    )


# ----------------------------------------------------------------------------- cost map


def test_costmap_flat_ground_costs_one_inside_and_blocks_the_border():
    cm = build_costmap(np.zeros((N, N), np.float32), CELL)
    assert cm.cost.dtype == np.float32 and cm.cost.shape == (N, N)
    inner = cm.cost[20:-20, 20:-20]
    np.testing.assert_allclose(inner, 1.0)
    assert np.all(np.isinf(cm.cost[0])) and np.all(np.isinf(cm.cost[:, -1]))
    assert cm.slope.max() == 0.0 and cm.roughness.max() < 1e-9


@pytest.mark.parametrize("deg, traversable", [(8.0, True), (15.0, True), (25.0, False)])
def test_costmap_slope_threshold(deg, traversable):
    x, _ = grid_xy()
    cm = build_costmap((np.tan(math.radians(deg)) * x).astype(np.float32), CELL)
    inner = slice(20, -20)
    np.testing.assert_allclose(np.degrees(cm.slope[inner, inner]), deg, atol=1e-3)
    assert bool(np.isfinite(cm.cost[inner, inner]).all()) is traversable
    assert cm.roughness[inner, inner].max() < 1e-5


def test_cost_grows_with_slope_and_roughness():
    x, _ = grid_xy()
    costs = [
        build_costmap((np.tan(math.radians(d)) * x).astype(np.float32), CELL).cost[80, 80]
        for d in (0, 5, 10, 15, 19)
    ]
    assert np.all(np.diff(costs) > 0)
    rng = np.random.default_rng(0)
    rough = rng.normal(0, 0.01, (N, N)).astype(np.float32)
    cm = build_costmap(rough, CELL)
    assert np.median(cm.roughness) > 0.005
    assert np.median(cm.cost[20:-20, 20:-20]) > 1.0


def test_step_is_untraversable_and_inflated():
    h = np.zeros((N, N), np.float32)
    h[:, 81:] = 0.3  # a 0.3 m cliff between cols 80 and 81
    cm = build_costmap(h, CELL, CostmapConfig(inflation_radius=0.5))
    assert np.isinf(cm.cost[80, 80]) and np.isinf(cm.cost[80, 81])
    assert np.isinf(cm.cost[80, 78])  # within the 0.5 m inflation
    assert np.isfinite(cm.cost[80, 70])
    assert cm.step[80, 80] >= 0.1  # the local plane explains at most half of the cliff


def test_a_small_rock_blocks_but_a_smooth_slope_has_no_step():
    x, _ = grid_xy()
    h = (np.tan(math.radians(15)) * x).astype(np.float32)
    assert build_costmap(h, CELL).step[20:-20, 20:-20].max() < 1e-4
    h[80, 80] += 0.08  # a rock taller than the chassis clearance (0.0635 m)
    cm = build_costmap(h, CELL)
    assert not cm.traversable[80, 80] and np.isfinite(cm.cost[80, 90])


def test_costmap_rejects_bad_heights():
    from scppl.errors import TerrainError

    with pytest.raises(TerrainError, match="2-D"):
        build_costmap(np.zeros(10), CELL)
    with pytest.raises(TerrainError, match="finite"):
        build_costmap(np.full((5, 5), np.nan), CELL)
    with pytest.raises(TerrainError, match="cell_size"):
        build_costmap(np.zeros((5, 5)), 0.0)


# ----------------------------------------------------------------------------- A*


def dijkstra(cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Reference shortest path over the same 8-connected move model."""
    cost = cost.astype(np.float64)
    rows, cols = cost.shape
    dist = {start: 0.0}
    pq = [(0.0, start)]
    while pq:
        d, (r, c) = heapq.heappop(pq)
        if (r, c) == goal:
            return d
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols and np.isfinite(cost[rr, cc]):
                    if dr and dc and not (np.isfinite(cost[rr, c]) and np.isfinite(cost[r, cc])):
                        continue
                    nd = d + math.hypot(dr, dc) * 0.5 * (cost[r, c] + cost[rr, cc])
                    if nd < dist.get((rr, cc), math.inf):
                        dist[(rr, cc)] = nd
                        heapq.heappush(pq, (nd, (rr, cc)))
    return math.inf


def test_astar_is_optimal_on_a_tiny_hand_made_grid():
    inf = np.inf
    cost = np.array(
        [
            [1, 1, 1, 1, 1, 1],
            [1, 5, 5, 5, 5, 1],
            [1, 5, inf, inf, 5, 1],
            [1, 1, 1, inf, 1, 1],
        ],
        dtype=np.float32,
    )
    cells, leg_ends, leg_costs = _native.plan_grid_path(cost, (3, 0), [(3, 5)])
    # Around the top: (3,0)→(2,0)→(1,0)→(0,1)…(0,4)→(1,5)→(2,5)→(3,5).
    expected = 4 * 1.0 + 2 * math.sqrt(2) + 3 * 1.0
    assert leg_costs[0] == pytest.approx(expected)
    assert leg_costs[0] == pytest.approx(dijkstra(cost, (3, 0), (3, 5)))
    assert (
        tuple(cells[0]) == (3, 0) and tuple(cells[-1]) == (3, 5) and leg_ends[0] == len(cells) - 1
    )
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and np.all(steps.sum(axis=1) >= 1)
    assert np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]]))


def test_astar_matches_dijkstra_on_random_grids():
    rng = np.random.default_rng(3)
    for _ in range(20):
        cost = rng.uniform(1.0, 4.0, (12, 15)).astype(np.float32)
        cost[rng.random(cost.shape) < 0.25] = np.inf
        cost[0, 0] = cost[-1, -1] = 1.0
        ref = dijkstra(cost, (0, 0), (11, 14))
        if math.isinf(ref):
            with pytest.raises(RuntimeError, match="unreachable"):
                _native.plan_grid_path(cost, (0, 0), [(11, 14)])
        else:
            _, _, leg_costs = _native.plan_grid_path(cost, (0, 0), [(11, 14)])
            assert leg_costs[0] == pytest.approx(ref, rel=1e-9)


def test_native_planner_rejects_bad_input():
    cost = np.ones((4, 4), np.float32)
    with pytest.raises(ValueError, match="outside"):
        _native.plan_grid_path(cost, (0, 0), [(9, 9)])
    with pytest.raises(ValueError, match="negative"):
        _native.plan_grid_path(cost, (-1, 0), [(1, 1)])
    bad = cost.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="row 1, col 2"):
        _native.plan_grid_path(bad, (0, 0), [(3, 3)])
    with pytest.raises(ValueError, match="at least one goal"):
        _native.plan_grid_path(cost, (0, 0), [])


def test_planner_failures_reach_python_as_planning_errors_with_the_goal_index():
    from scppl import ConfigError, PlanningError

    cost = np.ones((6, 6), np.float32)
    cost[:, 3] = np.inf  # a wall: the right half is unreachable from the left
    with pytest.raises(PlanningError) as caught:
        _native.plan_grid_path(cost, (0, 0), [(1, 1), (2, 2), (4, 5)])
    assert caught.value.goal_index == 2  # structured: nothing parses the message
    with pytest.raises(PlanningError) as caught:
        _native.plan_grid_path(cost, (0, 0), [(1, 1), (0, 3)])  # a goal on the wall
    assert caught.value.goal_index == 1
    with pytest.raises(PlanningError) as caught:
        _native.plan_grid_path(cost, (5, 3), [(1, 1)])  # the start on the wall
    assert caught.value.goal_index is None
    with pytest.raises(ConfigError):  # a bad argument is a ConfigError, not a PlanningError
        _native.plan_grid_path(cost, (0, 0), [(9, 9)])


def test_plan_route_names_the_unreachable_goalpoint():
    from scppl import PlanningError
    from scppl.planning import plan_route

    heights = np.zeros((81, 81), np.float32)
    heights[:, 50:53] = 30.0  # a cliff wall from top to bottom, x ≈ 2.5–3 m
    with pytest.raises(PlanningError) as caught:
        plan_route(heights, 0.25, np.array([-5.0, 0.0]), np.array([[-3.0, 2.0], [7.0, 0.0]]))
    assert caught.value.goal_index == 1
    assert "goalpoint 1" in str(caught.value)


# ----------------------------------------------------------------------------- planner


def ring_wall(radius: float, cx: float, cy: float) -> np.ndarray:
    """Flat ground with a 1 m high, steep circular wall around (cx, cy)."""
    x, y = grid_xy()
    r = np.hypot(x - cx, y - cy)
    return (1.0 * (np.abs(r - radius) < 0.5)).astype(np.float32)


def test_walled_off_goal_raises_planning_error_naming_it():
    h = ring_wall(3.0, 10.0, 0.0)
    goals = np.array([[-5.0, 5.0], [10.0, 0.0], [0.0, -10.0]])
    with pytest.raises(PlanningError, match="goalpoint 1"):
        plan_route(h, CELL, (-10.0, 0.0), goals)


def test_goal_outside_the_map_raises():
    with pytest.raises(PlanningError, match="goalpoint 0 .* outside the map"):
        plan_route(np.zeros((N, N), np.float32), CELL, (0.0, 0.0), [(50.0, 0.0)])


def test_goal_on_a_blocked_cell_is_snapped_or_refused():
    h = np.zeros((N, N), np.float32)
    h[80, 100] = 1.0  # a 1 m spike: its cell and the inflation around it are blocked
    goal = (5.0, 0.6)  # the spike is at (5, 0); this goal's cell is in its inflation
    assert not build_costmap(h, CELL).traversable[82, 100]
    path, legs = plan_route(h, CELL, (-10.0, 0.0), [goal])
    assert np.linalg.norm(path[legs[-1], :2] - goal) <= 0.5
    with pytest.raises(PlanningError, match="goalpoint 0 .* untraversable"):
        plan_route(h, CELL, (-10.0, 0.0), [goal], ExpertConfig(planner=_tight_snap()))


def _tight_snap():
    from scppl.expert import PlannerConfig

    return PlannerConfig(snap_radius=0.05)


def test_path_goes_around_a_steep_hill():
    h = hill(6.0, 4.0)  # max slope atan(6 / (4·√e)) ≈ 42° at 4 m from the top
    cm = build_costmap(h, CELL)
    assert not cm.traversable[80, 96]  # (4 m, 0): the flanks are untraversable
    path, legs = plan_route(h, CELL, (-15.0, 0.0), [(15.0, 0.0)])
    assert np.abs(path[:, 1]).max() > 5.0  # it swings wide of the straight line y = 0
    assert np.all(np.abs(path[np.abs(path[:, 0]) < 2.0, 1]) > 5.0)
    assert np.degrees(cm.slope[_cells(cm, path)]).max() <= 20.0 + 1e-3
    np.testing.assert_allclose(path[:, 2], surface_height(h, CELL, path[:, :2]), atol=1e-6)


def _cells(cm, path):
    rows, cols = cm.shape
    c = np.rint(path[:, 0] / CELL + (cols - 1) / 2).astype(int)
    r = np.rint(path[:, 1] / CELL + (rows - 1) / 2).astype(int)
    return r, c


def bumpy_terrain(seed: int) -> np.ndarray:
    """Rolling ground with scattered steep bumps (untraversable blobs)."""
    rng = np.random.default_rng(seed)
    x, y = grid_xy()
    h = 0.8 * np.sin(x / 5.0) * np.cos(y / 7.0)
    for _ in range(25):
        cx, cy = rng.uniform(-18, 18, 2)
        h += rng.uniform(0.5, 1.5) * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 0.8**2))
    return h.astype(np.float32)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_planned_path_never_crosses_an_untraversable_cell(seed):
    h = bumpy_terrain(seed)
    cm = build_costmap(h, CELL)
    assert (~cm.traversable[10:-10, 10:-10]).mean() > 0.02  # the map has obstacles
    goals = np.array([[15.0, 15.0], [-15.0, 12.0], [0.0, -16.0]])
    rng = np.random.default_rng(seed)
    goals = goals + rng.uniform(-1, 1, goals.shape)
    path, legs = plan_path(cm, h, np.array([-15.0, -15.0]), goals)
    dense = resample(path[:, :2], 0.01)
    assert np.all(np.isfinite(cost_at(cm, dense)))
    assert len(legs) == 3 and legs[0] > 0 and legs[-1] == len(path) - 1
    for m, g in enumerate(goals):
        assert np.linalg.norm(path[legs[m], :2] - g) < 0.6


def test_path_on_procedural_terrain_is_clear_and_fast_enough():
    terrain = _native.Terrain.generate(7, size=100.0, cell_size=0.25, difficulty=0.5)
    h = np.asarray(terrain.heights)
    cm = build_costmap(h, 0.25)
    free = np.argwhere(cm.traversable)
    rng = np.random.default_rng(0)
    for _ in range(20):  # find a connected pair of free cells ~40 m apart
        a, b = free[rng.integers(len(free), size=2)]
        xy = (np.array([a, b])[:, ::-1] - 200) * 0.25
        if 30 < np.linalg.norm(xy[0] - xy[1]) < 60:
            try:
                path, _ = plan_path(cm, h, xy[0], xy[1:])
            except PlanningError:
                continue
            assert np.all(np.isfinite(cost_at(cm, resample(path[:, :2], 0.01))))
            return
    pytest.fail("no plannable pair found")


# ----------------------------------------------------------------------------- pursuit


def test_act_is_deterministic_and_side_effect_free():
    h = bumpy_terrain(4)
    route = Route((-15.0, -15.0, 0.0), np.array([[15.0, 15.0], [-15.0, 12.0]]))
    ex = Expert.from_map(h, CELL, route)
    path = ex.plan().copy()
    s = state_at(-14.0, -14.5, 0.3, v=0.8, w=0.1)
    a = ex.act(s)
    assert a.dtype == np.float32 and a.shape == (2,)
    rng = np.random.default_rng(0)
    for _ in range(50):  # other queries in between change nothing
        ex.act(state_at(*rng.uniform(-15, 15, 2), rng.uniform(-3, 3), wp=int(rng.integers(0, 3))))
    np.testing.assert_array_equal(ex.act(s), a)
    np.testing.assert_array_equal(ex.path, path)
    np.testing.assert_array_equal(Expert.from_map(h, CELL, route).act(s), a)


def test_act_stays_in_bounds_and_rate_limits():
    h = bumpy_terrain(5)
    route = Route((-15.0, -15.0, 0.0), np.array([[15.0, 15.0], [-15.0, 12.0]]))
    ex = Expert.from_map(h, CELL, route)
    cfg = ex.config.pursuit
    rng = np.random.default_rng(1)
    for _ in range(300):
        v, w = rng.uniform(-2, 2), rng.uniform(-2, 2)
        x, y = rng.uniform(-19, 19, 2)
        roll, pitch = rng.uniform(-0.5, 0.5, 2)
        wp = int(rng.integers(0, 2))
        s = state_at(x, y, rng.uniform(-4, 4), wp=wp, v=v, w=w, roll=roll, pitch=pitch)
        a = ex.act(s)
        assert np.all(a >= ACTION_LOW) and np.all(a <= ACTION_HIGH)
        assert a[0] >= v - cfg.dv_max - 1e-5 and a[0] <= max(v, 0) + cfg.dv_max + 1e-5
        assert abs(a[1] - w) <= cfg.dw_max + 1e-5 or abs(a[1]) <= cfg.omega_max + 1e-6 < abs(w)
    assert np.all(ex.act(state_at(0, 0, 0, wp=2)) == 0)  # route finished


def test_leg_is_chosen_by_waypoint_index_on_a_self_crossing_route():
    h = np.zeros((N, N), np.float32)
    # A figure-eight-like route: leg 0 runs west→east along y = 0, leg 2 south→north along x = 0.
    route = Route((-12.0, 0.0, 0.0), np.array([[12.0, 0.0], [0.0, -12.0], [0.0, 12.0]]))
    ex = Expert.from_map(h, CELL, route)
    ex.plan()
    at_cross = dict(x=0.0, y=0.0, yaw=0.0, v=1.0)
    a0 = ex.act(state_at(**at_cross, wp=0))
    a2 = ex.act(state_at(**at_cross, wp=2))
    assert abs(a0[1]) < 0.2  # heading east along leg 0: keep straight
    assert a2[1] > 0.5  # leg 2 heads north: turn left


def test_cross_track_error():
    h = np.zeros((N, N), np.float32)
    route = Route((-10.0, 0.0, 0.0), np.array([[10.0, 0.0]]))
    ex = Expert.from_map(h, CELL, route)
    assert ex.cross_track_error([0.0, 0.0, 0.0]) == pytest.approx(0.0, abs=1e-9)
    assert ex.cross_track_error([0.0, 0.5, 0.2]) == pytest.approx(0.5, abs=1e-6)
    assert ex.cross_track_error([0.0, 0.5, 0.2], on_surface=False) == pytest.approx(
        math.hypot(0.5, 0.2), abs=1e-6
    )


def unicycle_rollout(
    h: np.ndarray, route: Route, max_steps: int = 2000, config: ExpertConfig | None = None
) -> tuple[int, float]:
    """Closed loop on a kinematic unicycle with velocity lag and skid-steer understeer.

    Returns (goalpoints reached, max cross-track error).
    """
    ex = Expert.from_map(h, CELL, route, config)
    x, y, yaw = route.start_pose
    v = w = 0.0
    wp, worst, dt = 0, 0.0, 0.1
    for step in range(max_steps):
        z = surface_height(h, CELL, np.array([[x, y]]))[0]
        e = 0.05
        gx = (surface_height(h, CELL, np.array([[x + e, y]]))[0] - z) / e
        gy = (surface_height(h, CELL, np.array([[x, y + e]]))[0] - z) / e
        pitch = -math.atan(gx * math.cos(yaw) + gy * math.sin(yaw))
        roll = math.atan(-gx * math.sin(yaw) + gy * math.cos(yaw))
        s = RobotState(
            np.array([x, y, z + 0.1]),
            np.array([0, 0, 0, 1.0]),
            np.array([roll, pitch, yaw]),
            np.array([v, 0, 0]),
            np.array([0, 0, w]),
            np.zeros(4),
            wp,
            step,
        )
        cmd = ex.act(s)
        v += (float(cmd[0]) - v) * 0.5  # first-order lag, τ ≈ 0.15 s
        w += (0.8 * float(cmd[1]) - w) * 0.5  # skid-steer achieves 80 % of the yaw rate
        yaw += w * dt
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        worst = max(worst, ex.cross_track_error([x, y, 0.0]))
        if (
            math.hypot(x - route.goalpoints[wp, 0], y - route.goalpoints[wp, 1])
            <= route.reach_radius
        ):
            wp += 1
            if wp == len(route.goalpoints):
                break
    return wp, worst


GOALS = np.array([[10.0, -8.0], [12.0, 10.0], [-10.0, 12.0], [-12.0, -12.0], [0.0, 0.0]])


def test_unicycle_closed_loop_on_flat_ground_reaches_every_goalpoint():
    route = Route((-15.0, -15.0, 1.0), GOALS)
    reached, worst = unicycle_rollout(np.zeros((N, N), np.float32), route)
    assert reached == len(GOALS)
    assert worst < 1.0


def test_unicycle_closed_loop_on_gentle_slopes_reaches_every_goalpoint():
    x, y = grid_xy()
    h = (np.tan(math.radians(8)) * x + 1.0 * np.sin(y / 4.0) * np.cos(x / 6.0)).astype(np.float32)
    route = Route((-15.0, -15.0, -2.0), GOALS)
    reached, worst = unicycle_rollout(h, route)
    assert reached == len(GOALS)
    assert worst < 1.0


def test_slowdowns_on_slope_tilt_and_near_the_final_goal():
    h = np.zeros((N, N), np.float32)
    route = Route((-15.0, 0.0, 0.0), np.array([[15.0, 0.0]]))
    ex = Expert.from_map(h, CELL, route, ExpertConfig(pursuit=PursuitConfig(dv_max=5.0)))
    cruise = ex.act(state_at(-5.0, 0.0, 0.0, v=1.5))[0]
    tilted = ex.act(state_at(-5.0, 0.0, 0.0, v=1.5, roll=math.radians(20)))[0]
    near_goal = ex.act(state_at(14.0, 0.0, 0.0, v=1.5))[0]
    assert cruise == pytest.approx(1.5)
    assert tilted < cruise and near_goal < cruise
    x, _ = grid_xy()
    sloped = Expert.from_map(
        (np.tan(math.radians(15)) * x).astype(np.float32),
        CELL,
        route,
        ExpertConfig(pursuit=PursuitConfig(dv_max=5.0)),
    )
    assert sloped.act(state_at(-5.0, 0.0, 0.0, v=1.5))[0] < cruise


def test_smoothing_never_cuts_a_corner_into_blocked_ground():
    # A 1 m high block; the route wraps tightly round its corner at (0, 0).
    x, y = grid_xy()
    h = ((x < 0) & (y < 0) & (x > -15) & (y > -15)).astype(np.float32)
    cm = build_costmap(h, CELL)
    path, _ = plan_path(cm, h, np.array([-10.0, 2.0]), np.array([[2.0, -10.0]]))
    assert np.all(np.isfinite(cost_at(cm, resample(path[:, :2], 0.01))))
    # It hugs the block (no needless detour), so the smoothing is the part that is tested.
    assert np.hypot(path[:, 0], path[:, 1]).min() < 1.5


def test_plan_route_cache_follows_the_heights():
    flat = np.zeros((N, N), np.float32)
    steep = hill(6.0, 4.0)
    straight, _ = plan_route(flat, CELL, (-15.0, 0.0), [(15.0, 0.0)])
    around, _ = plan_route(steep, CELL, (-15.0, 0.0), [(15.0, 0.0)])
    again, _ = plan_route(flat, CELL, (-15.0, 0.0), [(15.0, 0.0)])
    assert np.abs(straight[:, 1]).max() < 1e-6 and np.abs(around[:, 1]).max() > 5.0
    np.testing.assert_array_equal(straight, again)
