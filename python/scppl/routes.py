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
            (with ``path_m``, of the 8-goalpoint candidate that is cut back to fit).
        path_m: accepted range of the expert's planned path length (m); None accepts any.
    """

    goalpoints: tuple[int, int]
    straight_m: tuple[float, float]
    path_m: tuple[float, float] | None


ROUTE_SCALES: dict[str, RouteScale] = {
    "study": RouteScale(goalpoints=(3, 5), straight_m=(55.0, 75.0), path_m=(45.0, 55.0)),
    "long": RouteScale(goalpoints=(3, 8), straight_m=(40.0, 70.0), path_m=None),
}
"""The named route scales (``EnvConfig.route_scale``)."""
DEFAULT_ROUTE_SCALE = "study"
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
) -> Route:
    """Draws a feasible route on a heightfield.

    Args:
        heights: ``(rows, cols)`` heights in metres (row ↔ y, col ↔ x, origin at the centre).
        cell_size: grid spacing in metres.
        route_seed: seed of the draw; the same inputs give the same route.
        num_goalpoints: 3–8, or None to draw it from the seed within the scale's range.
        reach_radius: goalpoint reach radius in metres, stored on the route.
        scale: a name in :data:`ROUTE_SCALES`.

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
        return Route(
            start_pose=start,
            goalpoints=np.asarray(goals, dtype=np.float64),
            reach_radius=reach_radius,
            meta={
                "route_seed": route_seed,
                "path_length": path_length(planned.path),
                "scale": scale,
            },
        )
    raise TerrainError(
        f"no feasible route found on this terrain after {MAX_ATTEMPTS} draws "
        f"(route_seed={route_seed}, scale={scale!r}; last rejection: {last_error})"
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
