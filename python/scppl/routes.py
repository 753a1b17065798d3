"""Routes: a start pose and 3–8 goalpoints on traversable ground, about 40–70 m long.

A route is a pure function of ``(heights, cell_size, route_seed, num_goalpoints)``.
Every generated route is checked with the expert's planner, and resampled when the
planner cannot connect it, so the expert can always drive what we generate.
"""

from __future__ import annotations

import math

import numpy as np

from scppl.errors import PlanningError, TerrainError
from scppl.types import Route

MARGIN_M = 8.0
"""Goalpoints and starts keep this far from the map edge (m)."""
MIN_LEG_M = 6.0
"""Shortest distance between consecutive goalpoints (m)."""
MAX_ATTEMPTS = 64
"""Routes tried before giving up on a terrain."""


def sample_route(
    heights: np.ndarray,
    cell_size: float,
    route_seed: int,
    *,
    num_goalpoints: int | None = None,
    reach_radius: float = 1.0,
    length_range: tuple[float, float] = (40.0, 70.0),
) -> Route:
    """Draws a feasible route on a heightfield.

    Args:
        heights: ``(rows, cols)`` heights in metres (row ↔ y, col ↔ x, origin at the centre).
        cell_size: grid spacing in metres.
        route_seed: seed of the draw; the same inputs give the same route.
        num_goalpoints: 3–8, or None to draw it from the seed.
        reach_radius: goalpoint reach radius in metres, stored on the route.
        length_range: total straight-line length of the route in metres.

    Raises:
        TerrainError: when no feasible route is found in ``MAX_ATTEMPTS`` draws.
    """
    from scppl.planning import cached_costmap, plan_route

    rng = np.random.default_rng(route_seed)
    # The same cached map plan_route uses below, so each terrain pays for it once.
    free = np.isfinite(cached_costmap(heights, cell_size, None).cost)
    last_error: Exception | None = None
    for _ in range(MAX_ATTEMPTS):
        n = int(num_goalpoints) if num_goalpoints is not None else int(rng.integers(3, 9))
        candidate = _draw(rng, free, heights.shape, cell_size, n, length_range)
        if candidate is None:
            continue
        start, goals = candidate
        try:
            planned = plan_route(heights, cell_size, start[:2], goals)
        except PlanningError as exc:
            last_error = exc
            continue
        return Route(
            start_pose=start,
            goalpoints=np.asarray(goals, dtype=np.float64),
            reach_radius=reach_radius,
            meta={"route_seed": route_seed, "path_length": path_length(planned.path)},
        )
    raise TerrainError(
        f"no feasible route found on this terrain after {MAX_ATTEMPTS} draws "
        f"(route_seed={route_seed}; last planner error: {last_error})"
    )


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
