"""Routes: a start pose and goalpoints on traversable ground, at one of two scales.

A route is a pure function of ``(heights, cell_size, route_seed, num_goalpoints, scale)``.
Every generated route is checked with the expert's planner, and resampled when the
planner cannot connect it, so the expert can always drive what we generate.

The scale (:data:`ROUTE_SCALES`) is controlled by the **expert's planned path length**, not
by the straight line between goalpoints: on hilly ground the planner's detours make the
driven path 1.5–1.7× the straight line, and it is the driven length that sets how many
chances a policy gets to fail. ``"study"`` (the default) matches the study's scale, an
expert path of 45–55 m over 3–5 goalpoints; ``"long"`` is the earlier generator (40–70 m of
straight line over 3–8 goalpoints, expert paths of about 90 m), kept bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from scppl import route_cache
from scppl.errors import PlanningError, TerrainError
from scppl.types import Route

MARGIN_M = 8.0
"""Goalpoints and starts keep this far from the map edge (m)."""
MIN_LEG_M = 6.0
"""Shortest distance between consecutive goalpoints (m)."""
MAX_ATTEMPTS = 128
"""Routes tried before giving up on a terrain."""


@dataclass(frozen=True)
class RouteScale:
    """How long a generated route is.

    Attributes:
        goalpoints: (min, max) goalpoint count drawn when the env does not fix it.
        straight_m: range of the drawn straight-line length (m) the goalpoints are laid on
            (with ``path_m``, of the 8-goalpoint candidate that is cut back to fit); with
            ``blocked``, the range of each leg's length instead.
        path_m: accepted range of the expert's planned path length (m); None accepts any.
        walls: rock walls laid over the procedural terrain (``Terrain.generate(walls=…)``).
        blocked: every leg must be blocked (:func:`scppl.blocking.check_leg`).
    """

    goalpoints: tuple[int, int]
    straight_m: tuple[float, float]
    path_m: tuple[float, float] | None
    walls: int = 0
    blocked: bool = False


ROUTE_SCALES: dict[str, RouteScale] = {
    "blocked": RouteScale(
        goalpoints=(3, 5), straight_m=(7.0, 13.0), path_m=(45.0, 55.0), walls=81, blocked=True
    ),
    "study": RouteScale(goalpoints=(3, 5), straight_m=(55.0, 75.0), path_m=(45.0, 55.0)),
    "long": RouteScale(goalpoints=(3, 8), straight_m=(40.0, 70.0), path_m=None),
}
"""The named route presets (``EnvConfig.route_scale``): ``"blocked"`` the perception
benchmark (rock walls on the terrain, every leg blocked, expert paths of 45–55 m over 3–5
goalpoints; docs/benchmark.md); ``"study"`` the earlier default at the same scale on the
bare terrain; ``"long"`` the first generator. The older two are kept bit for bit."""
DEFAULT_ROUTE_SCALE = "blocked"
LEGACY_ROUTE_SCALE = "long"
"""The scale of every route made before scales existed: run hashes and evaluation files from
then name no scale, and mean this one."""


def sample_route(
    heights: np.ndarray,
    cell_size: float,
    route_seed: int,
    *,
    num_goalpoints: int | None = None,
    reach_radius: float = 1.0,
    scale: str = DEFAULT_ROUTE_SCALE,
    walls: np.ndarray | None = None,
) -> Route:
    """Draws a feasible route on a heightfield.

    Args:
        heights: ``(rows, cols)`` heights in metres (row ↔ y, col ↔ x, origin at the centre).
        cell_size: grid spacing in metres.
        route_seed: seed of the draw; the same inputs give the same route.
        num_goalpoints: 3–8, or None to draw it from the seed within the scale's range.
        reach_radius: goalpoint reach radius in metres, stored on the route.
        scale: a name in :data:`ROUTE_SCALES`.
        walls: the rock walls on the terrain (:func:`scppl.walls.terrain_walls`), which a
            ``blocked`` preset aims its legs across; without them it aims at any step
            the robot cannot climb (:func:`scppl.blocking.barrier_mask`).

    Raises:
        TerrainError: when no feasible route (planned, and within the scale's path length)
            is found in ``MAX_ATTEMPTS`` draws.
    """
    from scppl.planning import cached_costmap, plan_route

    if scale not in ROUTE_SCALES:
        raise ValueError(f"scale must be one of {sorted(ROUTE_SCALES)}, got {scale!r}")
    spec = ROUTE_SCALES[scale]
    rng = np.random.default_rng(route_seed)
    # The same cached map plan_route uses below, so each terrain pays for it once.
    free = np.isfinite(cached_costmap(heights, cell_size, None).cost)
    if spec.blocked:
        key = route_cache.key(
            heights, cell_size, route_seed, num_goalpoints, reach_radius, scale, walls
        )
        cached = route_cache.load(key)
        if cached is not None:
            return cached
        route = _sample_blocked(
            heights,
            cell_size,
            rng,
            free,
            spec,
            route_seed,
            num_goalpoints,
            reach_radius,
            scale,
            walls,
        )
        route_cache.store(key, route)
        return route
    last_error: Exception | None = None
    for _ in range(MAX_ATTEMPTS):
        if spec.path_m is None:
            lo_n, hi_n = spec.goalpoints
            n = num_goalpoints if num_goalpoints is not None else rng.integers(lo_n, hi_n + 1)
        else:
            n = CANDIDATE_GOALPOINTS  # the route is the prefix whose planned path fits
        candidate = _draw(rng, free, heights.shape, cell_size, int(n), spec.straight_m)
        if candidate is None:
            continue
        start, goals = candidate
        try:
            if spec.path_m is None:
                planned = plan_route(heights, cell_size, start[:2], goals)
            else:
                goals, planned = _fitting_prefix(
                    heights, cell_size, start, goals, spec, num_goalpoints
                )
        except (PlanningError, _NoFit) as exc:
            last_error = exc
            continue
        return _route(start, goals, planned, reach_radius, route_seed, scale)
    raise TerrainError(
        f"no feasible route found on this terrain after {MAX_ATTEMPTS} draws "
        f"(route_seed={route_seed}, scale={scale!r}; last rejection: {last_error})"
    )


def _route(
    start: tuple[float, float, float],
    goals: list[tuple[float, float]],
    planned: Any,
    reach_radius: float,
    route_seed: int,
    scale: str,
) -> Route:
    """The accepted route, with its planned path length and how it was drawn in ``meta``."""
    return Route(
        start_pose=start,
        goalpoints=np.asarray(goals, dtype=np.float64),
        reach_radius=reach_radius,
        meta={"route_seed": route_seed, "path_length": path_length(planned.path), "scale": scale},
    )


CANDIDATE_GOALPOINTS = 8
"""Goalpoints of a path-length-targeted candidate, cut back to the prefix that fits."""


class _NoFit(ValueError):
    """No prefix of a candidate has an expert path within the scale's range."""


def _fitting_prefix(
    heights: np.ndarray,
    cell_size: float,
    start: tuple[float, float, float],
    goals: list[tuple[float, float]],
    spec: RouteScale,
    num_goalpoints: int | None,
) -> tuple[list[tuple[float, float]], Any]:
    """The longest prefix of ``goals`` (within the scale's count) whose planned path fits.

    Cutting a candidate back, rather than redrawing until a whole route fits, keeps most
    draws: the planner's detours make the path 1.1–3.5× the straight line, so a fixed
    straight-line draw seldom lands in a 10 m window, but one of its prefixes usually does.
    """
    from scppl.planning import plan_route

    assert spec.path_m is not None
    try:
        planned = plan_route(heights, cell_size, start[:2], goals)
    except PlanningError as exc:
        # Goalpoints before the unreachable one still make a route.
        if not exc.goal_index:
            raise
        goals = goals[: exc.goal_index]
        planned = plan_route(heights, cell_size, start[:2], goals)
    steps = np.linalg.norm(np.diff(planned.path, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(steps)])[planned.leg_ends]
    lo_n, hi_n = spec.goalpoints
    counts = [num_goalpoints] if num_goalpoints is not None else range(hi_n, lo_n - 1, -1)
    lo, hi = spec.path_m
    for k in counts:
        if k <= len(goals) and lo <= ends[k - 1] <= hi:
            prefix = goals[:k]
            return prefix, planned._replace(
                path=planned.path[: planned.leg_ends[k - 1] + 1],
                leg_ends=planned.leg_ends[:k],
            )
    raise _NoFit(f"no prefix of {len(goals)} goalpoints has an expert path in {spec.path_m} m")


def _draw(
    rng: np.random.Generator,
    free: np.ndarray,
    shape: tuple[int, int],
    cell_size: float,
    n: int,
    length_range: tuple[float, float],
) -> tuple[tuple[float, float, float], list[tuple[float, float]]] | None:
    """One candidate route: a random walk of ``n`` legs over free cells, or None."""
    rows, cols = shape
    half_x, half_y = 0.5 * (cols - 1) * cell_size, 0.5 * (rows - 1) * cell_size
    lo_x, hi_x = -half_x + MARGIN_M, half_x - MARGIN_M
    lo_y, hi_y = -half_y + MARGIN_M, half_y - MARGIN_M
    if lo_x >= hi_x or lo_y >= hi_y:
        raise TerrainError(
            f"terrain is too small for routes: needs more than {2 * MARGIN_M} m a side"
        )

    def is_free(x: float, y: float) -> bool:
        if not (lo_x <= x <= hi_x and lo_y <= y <= hi_y):
            return False
        c = int(round((x + half_x) / cell_size))
        r = int(round((y + half_y) / cell_size))
        return bool(free[r, c])

    total = rng.uniform(*length_range)
    leg = max(MIN_LEG_M, total / n)
    for _ in range(32):
        x, y = rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)
        if is_free(x, y):
            break
    else:
        return None
    heading = rng.uniform(-math.pi, math.pi)
    goals: list[tuple[float, float]] = []
    px, py = x, y
    for _ in range(n):
        for _ in range(32):
            h = heading + rng.uniform(-0.5 * math.pi, 0.5 * math.pi)
            gx, gy = px + leg * math.cos(h), py + leg * math.sin(h)
            if is_free(gx, gy):
                break
        else:
            return None
        goals.append((float(gx), float(gy)))
        heading, px, py = h, gx, gy
    yaw = math.atan2(goals[0][1] - y, goals[0][0] - x)
    return (float(x), float(y), float(yaw)), goals


def route_length(route: Route) -> float:
    """Length of a route (m): its planned path when sampled, else the straight line.

    Routes from :func:`sample_route` carry the expert's planned 3-D path length in
    ``meta["path_length"]``; detours round hills make it longer than the straight line,
    and step limits derived from the straight line time out the expert on hard terrain.
    Explicit goalpoints have no plan, so their straight-line length is used.
    """
    pts = np.vstack([np.asarray(route.start_pose[:2])[None], route.goalpoints])
    straight = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    return max(straight, float(route.meta.get("path_length", 0.0)))


def path_length(path: np.ndarray) -> float:
    """Length of a polyline ``(N, 3)`` in metres."""
    return float(np.linalg.norm(np.diff(np.asarray(path), axis=0), axis=1).sum())


BLOCKED_ATTEMPTS = 4096
"""Candidate routes tried on one terrain by the ``"blocked"`` preset."""
LEG_TRIES = 96
"""Directions tried for each leg of a ``"blocked"`` candidate."""


def _sample_blocked(
    heights: np.ndarray,
    cell_size: float,
    rng: np.random.Generator,
    free: np.ndarray,
    spec: RouteScale,
    route_seed: int,
    num_goalpoints: int | None,
    reach_radius: float,
    scale: str,
    walls: np.ndarray | None,
) -> Route:
    """A route whose every leg is blocked (:func:`scppl.blocking.check_leg`).

    Each candidate is a random walk whose legs cross untraversable ground on the cost map
    (cheap, so tried first), cut back to the prefix whose planned path fits the scale; its
    legs are then driven by the blind rule in the simulator and checked against the
    expert's path, and the candidate is dropped at the first leg that is not blocked.
    """
    from scppl import _native
    from scppl.blocking import barrier_mask, check_leg

    terrain = _native.Terrain.from_array(np.ascontiguousarray(heights, np.float32), cell_size)
    aim = free & ~barrier_mask(heights, cell_size)  # legs are aimed across barriers
    rejected = {"draw": 0, "plan": 0, "blind": 0, "sight": 0}
    for _ in range(BLOCKED_ATTEMPTS):
        candidate = _draw_blocked(rng, heights, free, aim, cell_size, spec, walls)
        if candidate is None:
            rejected["draw"] += 1
            continue
        start, goals = candidate
        try:
            goals, planned = _fitting_prefix(heights, cell_size, start, goals, spec, num_goalpoints)
        except (PlanningError, _NoFit):
            rejected["plan"] += 1
            continue
        points = [np.asarray(start[:2])] + [np.asarray(g) for g in goals]
        bounds = [0, *planned.leg_ends]
        ok = True
        for k in range(len(goals)):
            leg_path = planned.path[bounds[k] : bounds[k + 1] + 1]
            check = check_leg(
                terrain,
                free,
                points[k],
                points[k + 1],
                path_xy=leg_path,
                reach_radius=reach_radius,
            )
            if not check.blocked:
                rejected["blind" if check.on_costmap and check.in_sight else "sight"] += 1
                ok = False
                break
        if not ok:
            continue
        return _route(start, goals, planned, reach_radius, route_seed, scale)
    raise TerrainError(
        f"no route with every leg blocked found after {BLOCKED_ATTEMPTS} draws "
        f"(route_seed={route_seed}, scale={scale!r}; rejected: {rejected})"
    )


def _draw_blocked(
    rng: np.random.Generator,
    heights: np.ndarray,
    free: np.ndarray,
    aim: np.ndarray,
    cell_size: float,
    spec: RouteScale,
    walls: np.ndarray | None,
) -> tuple[tuple[float, float, float], list[tuple[float, float]]] | None:
    """A random walk of up to ``spec.goalpoints[1]`` legs (at least ``[0]``), each
    crossing a barrier (``aim`` false) away from its ends, with every goalpoint on free
    ground; the walk stops early when no direction gives such a leg. With ``walls``, each
    leg is proposed across the middle of a wall (:func:`_across_wall`), else at random.

    Each accepted leg is planned on its own as it is drawn, so a goalpoint the expert
    cannot reach is never kept, and the walk ends as soon as its planned length lies in
    ``spec.path_m`` with enough goalpoints (a leg that would overshoot it is redrawn).
    """
    from scppl.blocking import MIN_BLOCK_GAP_M, line_blocks
    from scppl.planning import plan_route

    assert spec.path_m is not None
    lo_m, hi_m = spec.path_m
    planned_m = 0.0

    rows, cols = free.shape
    half_x, half_y = 0.5 * (cols - 1) * cell_size, 0.5 * (rows - 1) * cell_size
    lo_x, hi_x = -half_x + MARGIN_M, half_x - MARGIN_M
    lo_y, hi_y = -half_y + MARGIN_M, half_y - MARGIN_M

    def is_free(x: float, y: float) -> bool:
        if not (lo_x <= x <= hi_x and lo_y <= y <= hi_y):
            return False
        c = int(round((x + half_x) / cell_size))
        r = int(round((y + half_y) / cell_size))
        return bool(free[r, c])

    for _ in range(32):
        x, y = rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)
        if is_free(x, y):
            break
    else:
        return None
    heading = rng.uniform(-math.pi, math.pi)
    goals: list[tuple[float, float]] = []
    p = np.array([x, y])
    lo_n, hi_n = spec.goalpoints
    for _ in range(hi_n):
        for _ in range(LEG_TRIES):
            if walls is not None and len(walls):
                found = _across_wall(rng, p, walls, spec.straight_m, heading if goals else None)
                if found is None:
                    continue
                g, _ = found
                h, leg = math.atan2(g[1] - p[1], g[0] - p[0]), float(np.hypot(*(g - p)))
            else:
                h = heading + rng.uniform(-0.75 * math.pi, 0.75 * math.pi)
                leg = rng.uniform(*spec.straight_m)
                g = p + leg * np.array([math.cos(h), math.sin(h)])
            if not is_free(float(g[0]), float(g[1])):
                continue
            if min(math.dist(g, q) for q in [(x, y), *goals]) < MIN_SEPARATION_M:
                continue  # the route moves on, not back and forth over one wall
            first, last = line_blocks(aim, cell_size, p, g)
            if first is None or first < MIN_BLOCK_GAP_M or last > leg - MIN_BLOCK_GAP_M:
                continue
            try:
                leg_m = path_length(plan_route(heights, cell_size, p, g[None]).path)
            except PlanningError:
                continue
            if planned_m + leg_m <= hi_m:
                break
        else:
            return None
        goals.append((float(g[0]), float(g[1])))
        heading, p = h, g
        planned_m += leg_m
        if len(goals) >= lo_n and planned_m >= lo_m:
            break
    if planned_m < lo_m:
        return None
    yaw = math.atan2(goals[0][1] - y, goals[0][0] - x)
    return (float(x), float(y), float(yaw)), goals


WALL_SPAN = (0.25, 0.75)
"""A leg crosses a wall between these fractions of its length, away from its ends."""
MAX_CROSSING_DEG = 60.0
"""Largest angle between a leg and a wall's normal where it crosses it."""
MIN_SEPARATION_M = 6.0
"""Each goalpoint keeps this far from the start and the earlier goalpoints (m)."""
MIN_TURN_COS = -0.7
"""A leg turns at most about 135° from the last one (cos 135° ≈ −0.7)."""


def _across_wall(
    rng: np.random.Generator,
    p: np.ndarray,
    walls: np.ndarray,
    leg_m: tuple[float, float],
    heading: float | None,
) -> tuple[np.ndarray, int] | None:
    """A goalpoint beyond a wall from ``p`` and that wall's index: the leg crosses the
    middle half of a wall near its normal, 35–65 % of the way along a leg of ``leg_m``
    metres, turning at most 135° from the last leg's ``heading``."""
    a, b = walls[:, 0:2], walls[:, 2:4]
    t = rng.uniform(*WALL_SPAN, len(walls))
    cross = a + t[:, None] * (b - a)
    to = cross - p[None, :]
    dist = np.hypot(to[:, 0], to[:, 1])
    along = (b - a) / np.maximum(np.hypot(*(b - a).T), 1e-9)[:, None]
    cos_normal = np.sqrt(np.maximum(0.0, 1.0 - ((to * along).sum(1) / np.maximum(dist, 1e-9)) ** 2))
    lo, hi = leg_m
    ok = (
        (dist >= 0.35 * lo)
        & (dist <= 0.65 * hi)
        & (cos_normal >= math.cos(math.radians(MAX_CROSSING_DEG)))
    )
    if heading is not None:
        ok &= (to @ np.array([math.cos(heading), math.sin(heading)])) > MIN_TURN_COS * dist
    if not ok.any():
        return None
    i = int(rng.choice(np.flatnonzero(ok)))
    leg = float(np.clip(dist[i] / rng.uniform(0.35, 0.65), lo, hi))
    return p + to[i] / dist[i] * leg, i
