"""The cost-to-go field per goalpoint (scppl.planning.field, crates/planning/src/field.rs)
against hand truth: octile distances on flat ground, the gap in a wall, every start on a map
with an untraversable block, the untraversable goal, and bit-for-bit repeatability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scppl import ConfigError, PlanningError, _native
from scppl.planning import CostMap, CostToGo, build_costmap, cost_to_go
from scppl.planning.planner import cell_to_world, world_to_cell

SQRT2 = math.sqrt(2.0)
CELL = 0.25
U = _native.DEFAULT_UNTRAVERSABLE_COST


def _costmap(cost: np.ndarray, cell_size: float = CELL) -> CostMap:
    cost = np.asarray(cost, dtype=np.float32)
    zero = np.zeros_like(cost)
    return CostMap(cost=cost, slope=zero, roughness=zero, step=zero, cell_size=cell_size)


def _xy(cm: CostMap, rc: tuple[int, int]) -> np.ndarray:
    return cell_to_world([rc], cm.shape, cm.cell_size)[0]


def _cells(cm: CostMap, pts: np.ndarray) -> list[tuple[int, int]]:
    rc = np.rint(world_to_cell(pts, cm.shape, cm.cell_size)).astype(int)
    return [(int(r), int(c)) for r, c in rc]


def _octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


def _path_cost(cm: CostMap, cells: list[tuple[int, int]]) -> float:
    c = np.where(np.isfinite(cm.cost), cm.cost, U).astype(np.float64)
    total = 0.0
    for (r0, c0), (r1, c1) in zip(cells[:-1], cells[1:], strict=True):
        step = SQRT2 if r0 != r1 and c0 != c1 else 1.0
        total += step * 0.5 * (c[r0, c0] + c[r1, c1])
    return total


def _assert_falls(ctg: CostToGo, cells: list[tuple[int, int]]) -> None:
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1
        assert ctg.field[b] < ctg.field[a], cells


# --- flat ground ---------------------------------------------------------------------


def test_flat_field_is_the_octile_distance():
    cm = _costmap(np.ones((9, 13)))
    goal = (2, 9)
    ctg = cost_to_go(cm, _xy(cm, goal))
    assert ctg.goal_cell == goal and ctg.field.dtype == np.float64
    rr, cc = np.mgrid[0:9, 0:13]
    dr, dc = np.abs(rr - goal[0]), np.abs(cc - goal[1])
    octile = np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)
    assert np.abs(ctg.field - octile).max() < 1e-9
    assert ctg.field[goal] == 0.0
    # value_at: the field at cell centres, linear between them.
    centres = cell_to_world(np.stack([rr.ravel(), cc.ravel()], axis=1), cm.shape, CELL)
    np.testing.assert_allclose(ctg.value_at(centres), ctg.field.ravel(), rtol=0, atol=1e-12)
    mid = (_xy(cm, (5, 3)) + _xy(cm, (5, 4))) / 2
    assert ctg.value_at(mid)[0] == pytest.approx((ctg.field[5, 3] + ctg.field[5, 4]) / 2)


def test_flat_descent_is_the_staircase_to_the_goal():
    cm = _costmap(np.ones((9, 13)))
    goal = (2, 9)
    ctg = cost_to_go(cm, _xy(cm, goal))
    for r in range(9):
        for c in range(13):
            pts = ctg.descent(_xy(cm, (r, c)))
            assert pts.shape[1] == 2
            cells = _cells(cm, pts)
            np.testing.assert_allclose(pts, cell_to_world(cells, cm.shape, CELL), atol=1e-12)
            assert cells[0] == (r, c) and cells[-1] == goal
            assert len(cells) - 1 == max(abs(r - goal[0]), abs(c - goal[1]))
            for a, b in zip(cells[:-1], cells[1:], strict=True):
                drop = _octile(a, goal) - _octile(b, goal)
                step = SQRT2 if a[0] != b[0] and a[1] != b[1] else 1.0
                assert drop == pytest.approx(step, abs=1e-9), cells
    # The diagonal first, then straight on.
    pts = ctg.descent(_xy(cm, (7, 2)))
    assert _cells(cm, pts) == [(7, 2), (6, 3), (5, 4), (4, 5), (3, 6), (2, 7), (2, 8), (2, 9)]
    assert len(ctg.descent(_xy(cm, (7, 2)), max_steps=2)) == 3


# --- a wall with a gap -----------------------------------------------------------------


def _wall(gaps: list[int]) -> CostMap:
    """11 × 15 ones, a one-cell wall down column 7 open at rows ``gaps``."""
    cost = np.ones((11, 15))
    cost[[r for r in range(11) if r not in gaps], 7] = np.inf
    return _costmap(cost)


def _via_gap(start: tuple[int, int], g: int, goal: tuple[int, int]) -> float:
    """Through the gap at row ``g``: into it and out of it straight across (a diagonal would
    squeeze past a wall cell)."""
    return _octile(start, (g, 6)) + 2.0 + _octile((g, 8), goal)


def test_descent_goes_through_the_gap():
    cm = _wall([2])
    start, goal = (5, 2), (5, 12)
    ctg = cost_to_go(cm, _xy(cm, goal))
    # 3 rows up while 4 columns across, each side: 2·(4 + 3(√2 − 1)) + 2 = 4 + 6√2.
    want = 4.0 + 6.0 * SQRT2
    assert _via_gap(start, 2, goal) == pytest.approx(want, abs=1e-12)
    assert ctg.field[start] == pytest.approx(want, abs=1e-9)
    cells = _cells(cm, ctg.descent(_xy(cm, start)))
    assert cells[-1] == goal
    _assert_falls(ctg, cells)
    assert {(2, 6), (2, 7), (2, 8)} <= set(cells)
    assert all(np.isfinite(cm.cost[c]) for c in cells)
    assert _path_cost(cm, cells) == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize(
    ("start", "gap", "short", "long"),
    [
        # via row 2: 2·(2 + 2√2) + 2; via row 9: 2·(1 + 4√2) + 2.
        ((4, 2), 2, 6.0 + 4.0 * SQRT2, 4.0 + 8.0 * SQRT2),
        # via row 9: 5 + 2 + (1 + 4√2); via row 2: (2 + 5√2) + 2 + (2 + 2√2).
        ((9, 1), 9, 8.0 + 4.0 * SQRT2, 6.0 + 7.0 * SQRT2),
    ],
)
def test_descent_takes_the_gap_on_the_shorter_side(start, gap, short, long):
    cm = _wall([2, 9])  # two off-centre gaps: each start has a nearer one
    goal = (4, 12)
    other = 9 if gap == 2 else 2
    assert _via_gap(start, gap, goal) == pytest.approx(short, abs=1e-12)
    assert _via_gap(start, other, goal) == pytest.approx(long, abs=1e-12)
    ctg = cost_to_go(cm, _xy(cm, goal))
    assert ctg.field[start] == pytest.approx(short, abs=1e-9)
    cells = _cells(cm, ctg.descent(_xy(cm, start)))
    assert (gap, 7) in cells and (other, 7) not in cells
    assert _path_cost(cm, cells) == pytest.approx(short, abs=1e-9)


# --- untraversable ground --------------------------------------------------------------

BLOCK = (2, 6, 3, 7)  # rows 2..6, cols 3..7 untraversable


def _block_map() -> CostMap:
    cost = np.where(np.arange(12) % 3 == 0, 2.0, 1.0)[None, :].repeat(10, axis=0)
    r0, r1, c0, c1 = BLOCK
    cost[r0 : r1 + 1, c0 : c1 + 1] = np.inf
    return _costmap(cost)


def test_descent_reaches_the_goal_from_every_cell_and_leaves_blocked_ground_the_shortest_way():
    cm = _block_map()
    goal = (4, 10)
    ctg = cost_to_go(cm, _xy(cm, goal))
    assert np.isfinite(ctg.field).all()
    r0, r1, c0, c1 = BLOCK
    for r in range(10):
        for c in range(12):
            cells = _cells(cm, ctg.descent(_xy(cm, (r, c))))
            assert cells[-1] == goal, (r, c, cells)
            _assert_falls(ctg, cells)
            blocked = [p for p in cells if not np.isfinite(cm.cost[p])]
            if np.isfinite(cm.cost[r, c]):
                assert blocked == [], (r, c, cells)
            else:
                # Straight out through the block's nearest side, the start included.
                depth = 1 + min(r - r0, r1 - r, c - c0, c1 - c)
                assert len(blocked) == depth and cells[:depth] == blocked, (r, c, cells)
            assert _path_cost(cm, cells) == pytest.approx(ctg.field[r, c], abs=1e-9)


def test_the_field_agrees_with_astar_where_it_finds_a_path():
    cm = _block_map()
    goal = (4, 10)
    ctg = cost_to_go(cm, _xy(cm, goal))
    for start in [(0, 0), (9, 0), (4, 0), (8, 5), (0, 11)]:
        _, _, leg_costs = _native.plan_grid_path(cm.cost, start, [goal])
        assert ctg.field[start] == pytest.approx(leg_costs[0], abs=1e-9)


def test_an_untraversable_goalpoint_raises_planning_error_naming_it():
    cost = np.ones((15, 15))
    cost[3:12, 3:12] = np.inf  # 9 cells (2.25 m) across: its centre is 1.25 m from ground
    cm = _costmap(cost)
    xy = _xy(cm, (7, 7))
    with pytest.raises(PlanningError, match=r"goalpoint 3 at \(0\.00, 0\.00\) m") as err:
        cost_to_go(cm, xy, goal_index=3)
    assert err.value.goal_index == 3
    assert "untraversable" in str(err.value)
    with pytest.raises(PlanningError, match=r"goalpoint at \(0\.00, 0\.00\)") as err:
        cost_to_go(cm, xy)
    assert err.value.goal_index is None
    with pytest.raises(PlanningError, match="outside the map") as err:
        cost_to_go(cm, [10.0, 0.0], goal_index=1)
    assert err.value.goal_index == 1
    # One cell inside the block it snaps out (within 0.5 m), as plan_path's goalpoints do;
    # with no snapping it is refused.
    edge = _xy(cm, (7, 3))
    assert cost_to_go(cm, edge, goal_index=0).goal_cell == (7, 2)
    with pytest.raises(PlanningError, match="goalpoint 0"):
        cost_to_go(cm, edge, goal_index=0, snap_radius=0.0)
    # The binding itself: its only goal is number 0.
    with pytest.raises(PlanningError, match=r"goal 0 at cell \(7, 7\) is untraversable") as err:
        _native.cost_to_go_field(cm.cost, (7, 7))
    assert err.value.goal_index == 0


def test_bad_input_is_a_config_error():
    cm = _costmap(np.ones((4, 5)))
    with pytest.raises(ConfigError, match="goal_xy"):
        cost_to_go(cm, [np.nan, 0.0])
    with pytest.raises(ConfigError, match="untraversable_cost"):
        cost_to_go(cm, [0.0, 0.0], untraversable_cost=0.0)
    with pytest.raises(ConfigError, match="untraversable_cost"):
        cost_to_go(cm, [0.0, 0.0], untraversable_cost=math.inf)
    zero = np.ones((4, 5), dtype=np.float32)
    zero[1, 1] = 0.0
    with pytest.raises(ConfigError, match="row 1, col 1 is 0"):
        cost_to_go(_costmap(zero), [0.0, 0.0])
    with pytest.raises(ConfigError, match="goal cell"):
        _native.cost_to_go_field(cm.cost, (-1, 0))
    nan = np.ones((4, 5), dtype=np.float32)
    nan[0, 0] = np.nan
    with pytest.raises(ConfigError, match="cost at row 0"):
        _native.cost_to_go_field(nan, (1, 1))
    field = _native.cost_to_go_field(cm.cost, (1, 1))
    with pytest.raises(ConfigError, match="field has shape"):
        _native.descend_field(cm.cost, field[:2], (0, 0), 10)
    with pytest.raises(ConfigError, match="max_steps"):
        _native.descend_field(cm.cost, field, (0, 0), -1)
    with pytest.raises(ConfigError, match="start cell"):
        _native.descend_field(cm.cost, field, (4, 0), 10)


# --- repeatability -----------------------------------------------------------------------


def test_the_same_inputs_give_the_same_field_bit_for_bit():
    terrain = _native.Terrain.generate(7, size=20.0, cell_size=CELL)
    cm = build_costmap(terrain.heights, CELL)
    free = np.argwhere(np.isfinite(cm.cost))
    goal = tuple(int(v) for v in free[len(free) // 2])
    a = cost_to_go(cm, _xy(cm, goal))
    b = cost_to_go(cm, _xy(cm, goal))
    assert a.field is not b.field
    assert np.array_equal(a.field, b.field) and a.field.tobytes() == b.field.tobytes()
    assert np.isfinite(a.field).all() and a.field[goal] == 0.0
    assert not a.field.flags.writeable
    start = _xy(cm, tuple(int(v) for v in free[0]))
    assert np.array_equal(a.descent(start), b.descent(start))
    assert _cells(cm, a.descent(start))[-1] == goal


def test_per_cell_escape_costs_lead_out_the_mildest_way_not_the_shortest():
    # A 3-cell-thick untraversable ring round a pocket; the goal outside, to the east.
    # East of column 20 the ring is a wall (escape cost 10 U a cell), west a mild slope (U).
    n = 41
    cost = np.ones((n, n), np.float32)
    rr, cc = np.mgrid[0:n, 0:n]
    ring = (np.maximum(abs(rr - 20), abs(cc - 20)) >= 5) & (
        np.maximum(abs(rr - 20), abs(cc - 20)) <= 7
    )
    cost[ring] = np.inf
    escape = np.full((n, n), 10 * U, np.float32)
    escape[:, :20] = U  # the western half of the ring is mild
    cm = _costmap(cost)
    goal = _xy(cm, (20, 38))
    start = _xy(cm, (20, 24))  # inside the pocket, near its eastern wall
    plain = cost_to_go(cm, goal)
    graded = cost_to_go(cm, goal, escape=escape)
    east = _cells(cm, plain.descent(start))
    west = _cells(cm, graded.descent(start))
    # plain: straight out east, across 3 wall cells; graded: across 3 mild cells only
    crossed = [escape[r, c] for r, c in east if ring[r, c]]
    assert len(crossed) == 3 and all(e == 10 * U for e in crossed)
    crossed = [escape[r, c] for r, c in west if ring[r, c]]
    assert len(crossed) == 3 and all(e == U for e in crossed)
    assert len(west) > len(east) + 4  # the longer way round
    assert west[-1] == graded.goal_cell
    # the escape costs exactly replace the scalar on the ring: the field value at the
    # start is the cost of its own descent, move by move
    g = graded.grid
    total = sum(
        math.dist(a, b) * 0.5 * (float(g[a]) + float(g[b]))
        for a, b in zip(west[:-1], west[1:], strict=True)
    )
    assert graded.field[_cells(cm, start[None])[0]] == pytest.approx(total, rel=1e-9)
    with pytest.raises(ConfigError, match="escape"):
        cost_to_go(cm, goal, escape=np.zeros((n, n), np.float32))
    with pytest.raises(ConfigError, match="shape"):
        cost_to_go(cm, goal, escape=escape[:-1])


def test_a_short_descent_is_the_same_walk_as_on_the_whole_grid():
    # CostToGo.descent walks a window of max_steps + 1 cells round its start; every walk
    # must equal the binding's walk over the whole grid, edges and blocked ground included.
    rng = np.random.default_rng(7)
    n = 61
    cost = rng.uniform(1.0, 5.0, (n, n)).astype(np.float32)
    cost[rng.uniform(size=(n, n)) < 0.15] = np.inf
    cm = _costmap(cost)
    ctg = cost_to_go(cm, _xy(cm, (30, 30)))
    for _ in range(200):
        rc = (int(rng.integers(n)), int(rng.integers(n)))
        steps = int(rng.integers(0, 12))
        whole = _native.descend_field(
            np.ascontiguousarray(cm.cost), ctg.field, rc, steps, ctg.untraversable_cost
        )
        walked = _cells(cm, ctg.descent(_xy(cm, rc), steps))
        assert walked == [tuple(map(int, c)) for c in whole], (rc, steps)


def test_cell_of_is_world_to_cell_rounded_and_clamped():
    cm = _costmap(np.ones((41, 61), np.float32))
    ctg = cost_to_go(cm, _xy(cm, (20, 30)))
    rng = np.random.default_rng(3)
    pts = rng.uniform(-12.0, 12.0, (500, 2))
    pts[:50] = np.round(pts[:50] / (0.5 * CELL)) * (0.5 * CELL)  # exact half-cell ties
    want = np.rint(world_to_cell(pts, cm.shape, cm.cell_size))
    want = np.clip(want, 0, np.array(cm.shape) - 1).astype(int)
    got = np.array([ctg.cell_of(p) for p in pts])
    assert np.array_equal(got, want)
