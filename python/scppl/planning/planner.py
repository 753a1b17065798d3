"""Route planning on a cost map: A* through every goalpoint, smoothed, on the surface.

Grid conventions (docs/architecture.md): ``heights[row, col]`` in metres, row ↔ world y,
col ↔ world x, origin at the grid centre; ``cell_size`` in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from scppl import _native
from scppl.errors import PlanningError
from scppl.planning.costmap import CostMap, CostmapConfig, build_costmap


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of :func:`plan_path` (metres).

    Attributes:
        snap_radius: a start or goalpoint on untraversable ground is moved to the
            nearest traversable cell within this distance (m); farther is an error.
            Keep it well under the route's reach radius (1 m).
        shortcut_tolerance: a line-of-sight shortcut is taken only when its cost is at
            most ``(1 + tol)`` times the A* path's cost between its ends.
        shortcut_horizon: longest shortcut tried (m).
        spacing: spacing of the final path's vertices (m).
        smoothing_iterations: Laplacian smoothing passes over the resampled path.
        smoothing_rate: step of each pass, in (0, 0.5].
    """

    snap_radius: float = 0.5
    shortcut_tolerance: float = 0.02
    shortcut_horizon: float = 8.0
    spacing: float = 0.1
    smoothing_iterations: int = 40
    smoothing_rate: float = 0.5


class PlannedPath(NamedTuple):
    """A planned route: unpack as ``path, leg_ends = plan_route(...)``.

    Attributes:
        path: float64 (N, 3), world ``(x, y, z)`` on the terrain surface (m), from the
            start through every goalpoint.
        leg_ends: int64 (M,), index in ``path`` of the vertex at goalpoint ``m``; leg ``m``
            is ``path[leg_ends[m-1] : leg_ends[m] + 1]`` (from index 0 for ``m = 0``).
    """

    path: np.ndarray
    leg_ends: np.ndarray


def world_to_cell(xy: np.ndarray, shape: tuple[int, int], cell_size: float) -> np.ndarray:
    """Fractional ``(row, col)`` of world points ``xy`` (N, 2) on a ``shape`` grid."""
    rows, cols = shape
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.stack(
        [xy[:, 1] / cell_size + (rows - 1) / 2.0, xy[:, 0] / cell_size + (cols - 1) / 2.0], axis=1
    )


def nearest_cell(x: float, y: float, shape: tuple[int, int], cell_size: float) -> tuple[int, int]:
    """``(row, col)`` of the cell whose centre is nearest the world point ``(x, y)``, clamped
    into the grid: :func:`world_to_cell` rounded half to even (as ``np.rint``), in plain
    arithmetic for the per-state callers, where NumPy's call overhead would dominate."""
    rows, cols = shape
    r = round(y / cell_size + (rows - 1) / 2.0)
    c = round(x / cell_size + (cols - 1) / 2.0)
    return min(max(r, 0), rows - 1), min(max(c, 0), cols - 1)


def cell_to_world(rc: np.ndarray, shape: tuple[int, int], cell_size: float) -> np.ndarray:
    """World ``(x, y)`` of (fractional) cells ``rc`` (N, 2)."""
    rows, cols = shape
    rc = np.asarray(rc, dtype=np.float64).reshape(-1, 2)
    return np.stack(
        [(rc[:, 1] - (cols - 1) / 2.0) * cell_size, (rc[:, 0] - (rows - 1) / 2.0) * cell_size],
        axis=1,
    )


def surface_height(heights: np.ndarray, cell_size: float, xy: np.ndarray) -> np.ndarray:
    """Bilinear terrain height (m) at world points ``xy`` (N, 2); the edge extends outward.

    The map is not cast whole: the gathered corners of a float32 map meet the float64
    weights and promote to float64, the same floats as casting first, without copying the
    heightfield per call (the takeover rule calls this at every predicted step).
    """
    h = np.asarray(heights)
    rows, cols = h.shape
    rc = world_to_cell(xy, h.shape, cell_size)
    r = np.clip(rc[:, 0], 0.0, rows - 1.0)
    c = np.clip(rc[:, 1], 0.0, cols - 1.0)
    r0 = np.minimum(np.floor(r).astype(np.int64), rows - 2)
    c0 = np.minimum(np.floor(c).astype(np.int64), cols - 2)
    fr, fc = r - r0, c - c0
    top = h[r0, c0] * (1 - fc) + h[r0, c0 + 1] * fc
    bottom = h[r0 + 1, c0] * (1 - fc) + h[r0 + 1, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


def cost_at(costmap: CostMap, xy: np.ndarray) -> np.ndarray:
    """Cost of the cell containing each world point (``inf`` outside the map)."""
    rc = np.rint(world_to_cell(xy, costmap.shape, costmap.cell_size)).astype(np.int64)
    rows, cols = costmap.shape
    inside = (rc[:, 0] >= 0) & (rc[:, 0] < rows) & (rc[:, 1] >= 0) & (rc[:, 1] < cols)
    out = np.full(len(rc), np.inf, dtype=np.float64)
    out[inside] = costmap.cost[rc[inside, 0], rc[inside, 1]]
    return out


def _snap(
    costmap: CostMap, xy: np.ndarray, what: str, radius: float, goal_index: int | None = None
) -> tuple[int, int]:
    """Cell of ``xy``, or the nearest traversable cell within ``radius`` metres of it;
    ``goal_index`` goes on the :class:`PlanningError` raised otherwise."""
    rows, cols = costmap.shape
    rc = world_to_cell(xy, costmap.shape, costmap.cell_size)[0]
    r, c = int(round(rc[0])), int(round(rc[1]))
    if not (0 <= r < rows and 0 <= c < cols):
        raise PlanningError(
            f"{what} at ({xy[0]:.2f}, {xy[1]:.2f}) m is outside the map", goal_index=goal_index
        )
    if np.isfinite(costmap.cost[r, c]):
        return r, c
    k = int(math.ceil(radius / costmap.cell_size))
    r0, r1, c0, c1 = max(0, r - k), min(rows, r + k + 1), max(0, c - k), min(cols, c + k + 1)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    d = np.hypot(rr - rc[0], cc - rc[1]) * costmap.cell_size
    ok = np.isfinite(costmap.cost[r0:r1, c0:c1]) & (d <= radius)
    if not ok.any():
        raise PlanningError(
            f"{what} at ({xy[0]:.2f}, {xy[1]:.2f}) m lies on untraversable ground "
            f"(no traversable cell within {radius} m)",
            goal_index=goal_index,
        )
    i = int(np.argmin(np.where(ok, d, np.inf)))
    return int(rr.flat[i]), int(cc.flat[i])


def _segment_costs(costmap: CostMap, a: np.ndarray, bs: np.ndarray) -> np.ndarray:
    """Cost (cost × metres) of the straight segments ``a → bs[j]``; ``inf`` if blocked."""
    length = np.linalg.norm(bs - a, axis=1)
    n = max(2, int(math.ceil(length.max() / (0.2 * costmap.cell_size))) + 1)
    t = np.linspace(0.0, 1.0, n)
    pts = a[None, None, :] + t[None, :, None] * (bs - a)[:, None, :]  # (J, n, 2)
    c = cost_at(costmap, pts.reshape(-1, 2)).reshape(len(bs), n)
    return c.mean(axis=1) * length


def shortcut(costmap: CostMap, pts: np.ndarray, cum_cost: np.ndarray, cfg: PlannerConfig) -> list:
    """Greedy cost-aware line-of-sight shortcutting of a polyline ``pts`` (N, 2).

    From each kept vertex, jump to the farthest later vertex (within the horizon) whose
    straight segment crosses no untraversable cell and costs at most ``1 + tol`` times
    the original path between them (``cum_cost`` is the path's cumulative cost).
    """
    n = len(pts)
    horizon = max(2, int(cfg.shortcut_horizon / costmap.cell_size))
    keep = [0]
    i = 0
    while i < n - 1:
        js = np.arange(i + 1, min(n, i + horizon + 1))
        seg = _segment_costs(costmap, pts[i], pts[js])
        ok = np.isfinite(seg) & (seg <= (1 + cfg.shortcut_tolerance) * (cum_cost[js] - cum_cost[i]))
        ok[0] = True  # the A* edge itself
        i = int(js[np.nonzero(ok)[0][-1]])
        keep.append(i)
    return keep


def resample(pts: np.ndarray, spacing: float) -> np.ndarray:
    """Polyline ``pts`` (N, 2) resampled at about ``spacing``, keeping both ends."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return pts[:1].copy()
    m = max(1, int(math.ceil(s[-1] / spacing)))
    q = np.linspace(0.0, s[-1], m + 1)
    return np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], axis=1)


def smooth(costmap: CostMap, pts: np.ndarray, fixed: np.ndarray, cfg: PlannerConfig) -> np.ndarray:
    """Laplacian smoothing of a polyline (N, 2): the ends and the vertices flagged in
    ``fixed`` (N,) stay put, and no vertex ever moves onto blocked ground."""
    p = pts.copy()
    if len(p) < 3:
        return p
    free = ~np.asarray(fixed, dtype=bool)[1:-1]
    for _ in range(cfg.smoothing_iterations):
        target = p[1:-1] + cfg.smoothing_rate * (0.5 * (p[:-2] + p[2:]) - p[1:-1])
        ok = free & np.isfinite(cost_at(costmap, target))
        p[1:-1] = np.where(ok[:, None], target, p[1:-1])
    return p


def path_is_clear(costmap: CostMap, pts: np.ndarray) -> bool:
    """Whether a dense sampling of polyline ``pts`` stays on traversable cells."""
    if len(pts) < 2:
        return bool(np.isfinite(cost_at(costmap, pts)).all())
    dense = resample(pts, 0.1 * costmap.cell_size)
    return bool(np.isfinite(cost_at(costmap, dense)).all())


def _shortcut_leg(
    costmap: CostMap, cells: np.ndarray, a: np.ndarray, b: np.ndarray, cfg: PlannerConfig
) -> tuple[np.ndarray, np.ndarray]:
    """One A* leg as (x, y) with its exact end points ``a, b``: ``(raw, shortcut)``."""
    xy = cell_to_world(cells, costmap.shape, costmap.cell_size)
    if len(xy) >= 2:
        xy[0], xy[-1] = a, b
    else:
        xy = np.stack([a, b])
    c = cost_at(costmap, xy)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1) * 0.5 * (c[:-1] + c[1:])
    cum = np.concatenate([[0.0], np.cumsum(step)])
    return xy, xy[shortcut(costmap, xy, cum, cfg)]


def _join(pieces: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate legs that share their junction vertex: ``(points, leg_ends)``."""
    out = [pieces[0]] + [p[1:] for p in pieces[1:]]
    ends = np.cumsum([len(p) for p in out]) - 1
    return np.concatenate(out, axis=0), ends.astype(np.int64)


def _smooth_legs(
    costmap: CostMap, legs: list[tuple[np.ndarray, np.ndarray]], cfg: PlannerConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Resample and smooth all legs together (goalpoints fixed); a leg whose smoothed
    form is not clear falls back to its unsmoothed shortcut, then to its raw A* path."""
    coarse = [resample(short, cfg.spacing) for _, short in legs]
    pts, ends = _join(coarse)
    fixed = np.zeros(len(pts), dtype=bool)
    fixed[ends] = True
    fine = smooth(costmap, pts, fixed, cfg)
    starts = np.concatenate([[0], ends[:-1]])
    pieces = []
    for m, (lo, hi) in enumerate(zip(starts, ends, strict=True)):
        for candidate in (fine[lo : hi + 1], coarse[m], resample(legs[m][0], cfg.spacing)):
            if path_is_clear(costmap, candidate):
                break
        pieces.append(candidate)
    return _join(pieces)


def plan_path(
    costmap: CostMap,
    heights: np.ndarray,
    start_xy: np.ndarray,
    goalpoints: np.ndarray,
    config: PlannerConfig | None = None,
) -> PlannedPath:
    """A* on ``costmap`` from ``start_xy`` through every goalpoint, smoothed and lifted
    onto the surface of ``heights`` (same grid; see :func:`plan_route`).

    Raises:
        PlanningError: a goalpoint off the map, on untraversable ground or unreachable;
            the message names the goalpoint.
    """
    cfg = config or PlannerConfig()
    start = np.asarray(start_xy, dtype=np.float64).reshape(2)
    goals = np.asarray(goalpoints, dtype=np.float64).reshape(-1, 2)
    if len(goals) == 0:
        raise PlanningError("a route needs at least one goalpoint")
    if not (np.isfinite(start).all() and np.isfinite(goals).all()):
        raise PlanningError("start and goalpoints must be finite")
    s_cell = _snap(costmap, start, "start", cfg.snap_radius)
    g_cells = [
        _snap(costmap, g, f"goalpoint {i}", cfg.snap_radius, goal_index=i)
        for i, g in enumerate(goals)
    ]
    try:
        cells, leg_ends, _ = _native.plan_grid_path(costmap.cost, s_cell, g_cells)
    except PlanningError as err:  # the binding's: goal_index names the goal (None: start)
        i = err.goal_index
        what = (
            f"goalpoint {i} at ({goals[i, 0]:.2f}, {goals[i, 1]:.2f}) m"
            if i is not None
            else "route"
        )
        raise PlanningError(f"cannot plan {what}: {err}", goal_index=i) from err
    ends = [cell_to_world([c], costmap.shape, costmap.cell_size)[0] for c in [s_cell, *g_cells]]
    # Exact start/goalpoints where they are traversable, else their snapped cells.
    exact = [start, *goals]
    ends = [
        e if np.isfinite(cost_at(costmap, e[None]))[0] else s
        for e, s in zip(exact, ends, strict=True)
    ]
    starts = np.concatenate([[0], leg_ends[:-1]])
    legs = [
        _shortcut_leg(costmap, cells[lo : hi + 1], ends[m], ends[m + 1], cfg)
        for m, (lo, hi) in enumerate(zip(starts, leg_ends, strict=True))
    ]
    xy, bounds = _smooth_legs(costmap, legs, cfg)
    z = surface_height(heights, costmap.cell_size, xy)
    return PlannedPath(np.column_stack([xy, z]), bounds)


_CACHE: dict[tuple, CostMap] = {}


def cached_costmap(heights: np.ndarray, cell_size: float, config: CostmapConfig | None) -> CostMap:
    """:func:`build_costmap`, remembering the last map (keyed by the heights' content)."""
    h = np.ascontiguousarray(heights)
    config = config or CostmapConfig()
    key = (h.shape, h.dtype.str, hash(h.tobytes()), float(cell_size), config)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = build_costmap(h, cell_size, config)
    return _CACHE[key]


def plan_route(
    heights: np.ndarray,
    cell_size: float,
    start_xy: np.ndarray,
    goalpoints: np.ndarray,
    config: object | None = None,
) -> PlannedPath:
    """Plan a route on a heightfield, without an environment.

    Builds the cost map (:func:`~scppl.expert.costmap.build_costmap`; the last one is
    cached by content, so repeated calls on one terrain pay for it once), runs 8-connected
    A* (in Rust) from the start through every goalpoint in order, shortcuts and smooths
    each leg, and lifts it onto the terrain surface.

    Args:
        heights: (rows, cols) heights in metres, ``heights[row, col]`` with row ↔ y and
            col ↔ x, origin at the grid centre.
        cell_size: grid spacing in metres.
        start_xy: world ``(x, y)`` of the start (m).
        goalpoints: (M, 2) world goalpoints (m), visited in order.
        config: an :class:`~scppl.expert.ExpertConfig` (its ``costmap`` and ``planner``
            parts are used), or None for the defaults.

    Returns:
        :class:`PlannedPath` ``(path (N, 3), leg_ends (M,))``.

    Raises:
        PlanningError: a goalpoint cannot be connected; the message names it.
        TerrainError: a malformed heightfield.
    """
    cm_cfg = getattr(config, "costmap", None)
    pl_cfg = getattr(config, "planner", None)
    costmap = cached_costmap(heights, cell_size, cm_cfg)
    return plan_path(costmap, heights, start_xy, goalpoints, pl_cfg)
