"""The perception benchmark: walls, the leg-blocking criterion, and the ``blocked`` preset.

Hand truth: on a flat map a wall across a leg blocks it (the cost map rejects the wall,
the blind rule cannot drive through it at any speed), the same leg without the wall is
open, and a leg that passes beside a wall is open too. Routes of the preset are a pure
function of their seeds, and every leg of a generated route meets the criterion.
"""

from __future__ import annotations

import numpy as np
import pytest

from scppl import _native
from scppl.blocking import (
    BLIND_SPEEDS,
    LegCheck,
    barrier_mask,
    blind_action,
    check_leg,
    leave_distance,
    line_blocks,
)
from scppl.env import _cached_route, procedural_terrain
from scppl.errors import ConfigError
from scppl.heldout import (
    HELDOUT_TERRAIN_SEEDS,
    TRAINING_TERRAIN_SEEDS,
    VALIDATION_TERRAIN_SEEDS,
    heldout_routes,
    validation_routes,
)
from scppl.planning import cached_costmap, plan_route
from scppl.routes import DEFAULT_ROUTE_SCALE, ROUTE_SCALES
from scppl.walls import as_tuples, terrain_walls

CS = 0.25


def _flat_with_wall(wall: tuple[float, float, float, float, float] | None) -> _native.Terrain:
    """A flat 40 m map (zeros) with an optional wall ``(x0, y0, x1, y1, height)`` shaped
    as the core shapes them (a 0.3 m half-top and 0.45 m cosine flanks)."""
    n = 161
    heights = np.zeros((n, n), np.float32)
    if wall is not None:
        x = (np.arange(n) - (n - 1) / 2) * CS
        xx, yy = np.meshgrid(x, x)
        a, b, h = np.array(wall[:2]), np.array(wall[2:4]), wall[4]
        ab = b - a
        t = np.clip(((xx - a[0]) * ab[0] + (yy - a[1]) * ab[1]) / (ab @ ab), 0, 1)
        d = np.hypot(xx - a[0] - t * ab[0], yy - a[1] - t * ab[1])
        prof = np.where(
            d <= 0.3, h, np.where(d < 0.75, h * 0.5 * (1 + np.cos(np.pi * (d - 0.3) / 0.45)), 0)
        )
        heights += prof.astype(np.float32)
    return _native.Terrain.from_array(heights, CS)


def _check(terrain: _native.Terrain, a, b) -> LegCheck:
    free = np.isfinite(cached_costmap(terrain.heights, CS, None).cost)
    path = plan_route(terrain.heights, CS, np.asarray(a), np.asarray([b])).path
    return check_leg(terrain, free, np.asarray(a), np.asarray(b), path_xy=path)


def test_blind_rule_by_hand() -> None:
    assert blind_action(0.0, 1.0) == (1.0, 0.0)
    assert blind_action(0.5, 0.6) == (0.6, 1.0)
    assert blind_action(-0.5, 0.6) == (0.6, -1.0)
    assert blind_action(1.5, 1.5) == (0.2, 2.0)  # 86° off: slow, and ω saturates
    assert blind_action(-1.5, 1.5) == (0.2, -2.0)


def test_a_wall_across_a_leg_blocks_it_and_the_open_leg_is_open() -> None:
    a, b = (-8.0, 0.0), (8.0, 0.0)
    walled = _check(_flat_with_wall((0.0, -6.0, 0.0, 6.0, 1.0)), a, b)
    # The cost map rejects the wall (and its inflation) around x = 0.
    assert walled.block_m is not None and 6.5 < walled.block_m < 8.0
    assert walled.on_costmap and walled.in_sight
    assert len(walled.blind_events) == len(BLIND_SPEEDS)
    assert "success" not in walled.blind_events
    assert walled.blocked
    # The expert goes round the wall: it leaves the line before the wall.
    assert walled.leave_m is not None and walled.leave_m < walled.block_m
    open_leg = _check(_flat_with_wall(None), a, b)
    assert open_leg.block_m is None and not open_leg.on_costmap and not open_leg.blocked


def test_a_leg_beside_a_wall_is_not_blocked() -> None:
    # The wall stands 3 m to the side of the line: nothing on the line, nothing stops it.
    check = _check(_flat_with_wall((-4.0, 3.0, 4.0, 3.0, 1.0)), (-8.0, 0.0), (8.0, 0.0))
    assert check.block_m is None and not check.blocked


def test_line_blocks_and_leave_distance_by_hand() -> None:
    free = np.ones((41, 41), bool)  # 10 m at 0.25 m, centre at the origin
    free[:, 24] = False  # the column at x = 1.0 m
    first, last = line_blocks(free, CS, np.array([-4.0, 0.0]), np.array([4.0, 0.0]))
    assert first == pytest.approx(5.0, abs=0.13) and last == pytest.approx(5.0, abs=0.13)
    assert line_blocks(free, CS, np.array([-4.0, 0.0]), np.array([0.0, 0.0])) == (None, None)
    path = np.array([[-4.0, 0.0], [-2.0, 0.2], [0.0, 1.0], [4.0, 0.0]])
    assert leave_distance(path, np.array([-4.0, 0.0]), np.array([4.0, 0.0])) == 4.0


def test_barrier_mask_finds_the_wall_and_not_a_smooth_slope() -> None:
    walled = _flat_with_wall((0.0, -6.0, 0.0, 6.0, 1.0)).heights
    mask = barrier_mask(walled, CS)
    assert mask[80, 78] and not mask[80, 60]  # at the wall's foot; 5 m away
    slope = np.tile(np.arange(161, dtype=np.float32) * CS * 0.4, (161, 1))  # 22° ramp
    assert not barrier_mask(slope, CS).any()


def test_walls_are_a_pure_function_of_the_seed_and_change_only_their_footprint() -> None:
    w = terrain_walls(2000, 81, 100.0)
    assert w.shape == (81, 5) and np.array_equal(w, terrain_walls(2000, 81, 100.0))
    assert not np.array_equal(w, terrain_walls(2001, 81, 100.0))
    lengths = np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1])
    assert lengths.min() >= 6.0 and lengths.max() <= 10.0
    # One wall per cell of the 9 × 9 grid over the 90 m interior (pitch 10 m).
    centre = 0.5 * (w[:, 0:2] + w[:, 2:4])
    cells = {tuple(c) for c in np.floor((centre + 45.0) / 10.0).astype(int)}
    assert cells == {(i, j) for i in range(9) for j in range(9)}
    assert w[:, 4].min() >= 0.9 and w[:, 4].max() <= 1.4
    bare = _native.Terrain.generate(3, size=40.0)
    assert np.array_equal(bare.heights, _native.Terrain.generate(3, size=40.0, walls=[]).heights)
    walled = _native.Terrain.generate(3, size=40.0, walls=as_tuples(terrain_walls(3, 4, 40.0)))
    again = _native.Terrain.generate(3, size=40.0, walls=as_tuples(terrain_walls(3, 4, 40.0)))
    assert np.array_equal(walled.heights, again.heights)
    assert (walled.heights >= bare.heights).all() and (walled.heights > bare.heights + 0.5).any()
    assert (walled.surface[walled.heights > bare.heights + 0.5] == 3).all()  # rock


def test_bad_walls_raise_config_error_naming_them() -> None:
    with pytest.raises(ConfigError, match="walls"):
        _native.Terrain.generate(0, size=20.0, walls=[(0.0, 0.0, 1.0, float("nan"), 1.0)])
    with pytest.raises(ConfigError, match="walls"):
        _native.Terrain.generate(0, size=20.0, walls=[(0.0, 0.0, 1.0, 1.0, -1.0)])


def test_the_blocked_preset_is_the_default_and_the_older_ones_have_no_walls() -> None:
    assert DEFAULT_ROUTE_SCALE == "blocked"
    assert ROUTE_SCALES["blocked"].walls > 0 and ROUTE_SCALES["blocked"].blocked
    for name in ("study", "long"):
        assert ROUTE_SCALES[name].walls == 0 and not ROUTE_SCALES[name].blocked
    assert {r.scale for r in heldout_routes() + validation_routes()} == {"blocked"}
    # The older presets' terrain is the bare generator's, bit for bit.
    bare = _native.Terrain.generate(1000)
    assert np.array_equal(procedural_terrain(1000, 100.0, 0.25, 1.0, 0).heights, bare.heights)


@pytest.mark.parametrize("terrain_seed,route_seed", [(2000, 0), (1000, 1), (3, 2)])
def test_generated_routes_are_deterministic_at_scale_and_every_leg_is_blocked(
    terrain_seed: int, route_seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SCPPL_ROUTE_CACHE", "0")  # search afresh both times
    route = _cached_route(terrain_seed, 100.0, 0.25, 1.0, route_seed, None, 1.0, "blocked")
    _cached_route.cache_clear()
    again = _cached_route(terrain_seed, 100.0, 0.25, 1.0, route_seed, None, 1.0, "blocked")
    _cached_route.cache_clear()
    assert np.array_equal(route.goalpoints, again.goalpoints)
    assert route.start_pose == again.start_pose and route.meta == again.meta
    assert 3 <= len(route.goalpoints) <= 5
    assert 45.0 <= route.meta["path_length"] <= 55.0
    terrain = procedural_terrain(terrain_seed, 100.0, 0.25, 1.0, ROUTE_SCALES["blocked"].walls)
    heights = terrain.heights
    free = np.isfinite(cached_costmap(heights, CS, None).cost)
    planned = plan_route(heights, CS, np.asarray(route.start_pose[:2]), route.goalpoints)
    points = [np.asarray(route.start_pose[:2])] + list(route.goalpoints)
    bounds = [0, *planned.leg_ends]
    for k in range(len(route.goalpoints)):
        leg_path = planned.path[bounds[k] : bounds[k + 1] + 1]
        check = check_leg(terrain, free, points[k], points[k + 1], path_xy=leg_path)
        assert check.blocked, (k, check)


def test_the_three_seed_sets_stay_disjoint() -> None:
    train, valid, held = map(
        set, (TRAINING_TERRAIN_SEEDS, VALIDATION_TERRAIN_SEEDS, HELDOUT_TERRAIN_SEEDS)
    )
    assert not train & valid and not train & held and not valid & held
    assert {r.terrain_seed for r in heldout_routes()} == held
    assert {r.terrain_seed for r in validation_routes()} == valid


def test_the_route_cache_returns_the_searched_route_bit_for_bit(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from scppl import route_cache
    from scppl.routes import sample_route

    terrain = procedural_terrain(2001, 100.0, 0.25, 1.0, ROUTE_SCALES["blocked"].walls)
    walls = terrain_walls(2001, ROUTE_SCALES["blocked"].walls, 100.0)
    monkeypatch.setenv("SCPPL_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SCPPL_ROUTE_CACHE", "0")
    fresh = sample_route(terrain.heights, CS, 1, walls=walls)
    assert not (tmp_path / "routes").exists()  # off: nothing written
    monkeypatch.setenv("SCPPL_ROUTE_CACHE", "1")
    stored = sample_route(terrain.heights, CS, 1, walls=walls)
    (entry,) = (tmp_path / "routes").glob("*.json")
    loaded = sample_route(terrain.heights, CS, 1, walls=walls)
    for r in (stored, loaded):
        assert r.start_pose == fresh.start_pose and r.meta == fresh.meta
        assert np.array_equal(r.goalpoints, fresh.goalpoints) and r.goalpoints.dtype == np.float64
    # Another route seed is another entry; a corrupt entry is searched for again.
    key = route_cache.key(terrain.heights, CS, 1, None, 1.0, "blocked", walls)
    assert entry.stem == key != route_cache.key(terrain.heights, CS, 2, None, 1.0, "blocked", walls)
    entry.write_text("{not json")
    assert route_cache.load(key) is None
    again = sample_route(terrain.heights, CS, 1, walls=walls)
    assert np.array_equal(again.goalpoints, fresh.goalpoints)


@pytest.mark.parametrize(
    "results,route",
    [
        ("results/full/runs/expert-24492ebe6d", ("t1000-r0", 1000, 0, "study")),
        ("results/benchmark/validation/expert-path", ("t2000-r0", 2000, 0, "blocked")),
    ],
)
def test_the_presets_drive_as_committed(results: str, route: tuple) -> None:
    """Each preset is kept bit for bit: the expert's episode on a route matches the
    committed evaluation to the last digit (the simulator and the expert are deterministic
    across CPUs, docs/architecture.md): `study` as in results/full, `blocked` as in
    results/benchmark. Both were made with the path expert, the default then."""
    import csv
    from pathlib import Path

    from scppl.heldout import EvalRoute
    from scppl.rollout import Backend, ExpertAgent, run_episode

    name, terrain_seed, route_seed, scale = route
    committed = Path(__file__).resolve().parents[1] / results
    with open(committed / "eval_episodes.csv") as fh:
        row = next(r for r in csv.DictReader(fh) if r["route"] == name)
    route = EvalRoute(terrain_seed, route_seed, scale)
    trace = run_episode(ExpertAgent(), route, backend=Backend(expert="path"))
    assert len(trace.actions) == int(row["steps"]) and trace.final_event == row["final_event"]
    for metric in ("distance", "mean_cte", "max_pitch", "w_jitter"):
        assert trace.metrics[metric] == float(row[metric]), metric
