"""Traversability cost map of a heightfield, for the expert's planner.

Grid conventions (docs/architecture.md): ``heights[row, col]`` in metres, row ↔ world y,
col ↔ world x, origin at the grid centre: col ``c`` is at
``x = (c − (cols−1)/2)·cell_size`` and row ``r`` at ``y = (r − (rows−1)/2)·cell_size``,
``cell_size`` in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scppl.errors import TerrainError


@dataclass(frozen=True)
class CostmapConfig:
    """Parameters of :func:`build_costmap` (SI units; angles in degrees).

    The Jackal tips over statically at about 45° (track 0.376 m, CoM ≈ 0.15–0.2 m high)
    and its wheels (friction 0.5) slide from about atan(0.5) ≈ 26.6°; the critical
    slope stays well inside both.

    Attributes:
        critical_slope_deg: cells steeper than this are untraversable (20°).
        max_step: cells with a step (see :func:`step_height`) above this are
            untraversable (m): about the Jackal's ground clearance (0.0635 m under the
            chassis) and well under its wheel radius (0.098 m), so it neither high-centres
            on a rock nor stalls against a ledge.
        max_roughness: cells whose plane-fit RMS residual exceeds this are
            untraversable (m).
        fit_radius: half-size of the square window of the local plane fit (m); the window
            is ``(2k+1)²`` cells with ``k = max(1, round(fit_radius / cell_size))``,
            about the robot's footprint (0.50 × 0.43 m).
        slope_weight: ``w_s`` of the slope term.
        roughness_weight: ``w_r`` of the roughness term.
        step_weight: ``w_h`` of the step term.
        inflation_radius: untraversable cells are grown by this radius (m): the robot's
            half-width (0.21 m over the wheels) plus a margin.
        clearance_radius: cells closer than this to untraversable ground (after
            inflation) pay a proximity cost (m); 0 disables it.
        clearance_weight: ``w_c`` of the proximity term.
        border: cells within this distance of the map edge are untraversable (m).
    """

    critical_slope_deg: float = 20.0
    max_step: float = 0.06
    max_roughness: float = 0.08
    fit_radius: float = 0.25
    slope_weight: float = 4.0
    roughness_weight: float = 2.0
    step_weight: float = 1.0
    inflation_radius: float = 0.3
    clearance_radius: float = 1.0
    clearance_weight: float = 1.5
    border: float = 1.0


@dataclass(frozen=True)
class CostMap:
    """Per-cell traversal cost and the terrain features it was made from.

    Attributes:
        cost: float32 (rows, cols), ≥ 1 per cell, ``inf`` = untraversable.
        slope: float32 (rows, cols), slope of the local plane fit (rad).
        roughness: float32 (rows, cols), RMS residual of the local plane fit (m).
        step: float32 (rows, cols), largest height difference to an 8-neighbour not
            explained by the local plane (m); see :func:`step_height`.
        cell_size: grid spacing (m).
    """

    cost: np.ndarray
    slope: np.ndarray
    roughness: np.ndarray
    step: np.ndarray
    cell_size: float

    @property
    def traversable(self) -> np.ndarray:
        """bool (rows, cols): finite cost."""
        return np.isfinite(self.cost)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.cost.shape  # type: ignore[return-value]


def _taps(a: np.ndarray, k: int, axis: int) -> list[tuple[int, np.ndarray]]:
    """For each offset ``u`` in ``[−k, k]``, ``a`` shifted by ``u`` along ``axis`` (edge
    values repeat past the border), aligned with ``a``."""
    n = a.shape[axis]
    pad = [(0, 0), (0, 0)]
    pad[axis] = (k, k)
    padded = np.pad(a, pad, mode="edge")
    out = []
    for u in range(-k, k + 1):
        index = [slice(None), slice(None)]
        index[axis] = slice(k + u, k + u + n)
        out.append((u, padded[tuple(index)]))
    return out


def _box(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """``Σ_u a[… + u …]`` over ``u ∈ [−k, k]`` along ``axis``."""
    return sum((t for _, t in _taps(a, k, axis)), np.zeros_like(a))


def _ramp(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """``Σ_u u · a[… + u …]`` over ``u ∈ [−k, k]`` along ``axis``."""
    return sum((u * t for u, t in _taps(a, k, axis) if u), np.zeros_like(a))


def plane_fit(
    heights: np.ndarray, cell_size: float, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares plane ``z = a + p·u + q·v`` over the ``(2k+1)²`` window at each cell.

    ``u, v`` are column and row offsets in cells; the window is symmetric, so the
    normal equations decouple: ``a = Σz/n``, ``p = Σuz/Σu²``, ``q = Σvz/Σv²``, and the
    residual sum of squares is ``Σz² − n·a² − Σu²·(p² + q²)``. The window sums are
    separable (row pass, then column pass); heights repeat past the map edge.

    Returns:
        ``(dz_dx, dz_dy, rms)``: the plane's gradient (m/m) and the RMS residual (m).
    """
    z = heights.astype(np.float64)
    z = z - z.mean()  # keeps Σz² − n·a² well conditioned
    n = (2 * k + 1) ** 2
    suu = (2 * k + 1) * sum(u * u for u in range(-k, k + 1))
    box_c = _box(z, k, axis=1)
    sz = _box(box_c, k, axis=0)
    suz = _box(_ramp(z, k, axis=1), k, axis=0)
    svz = _ramp(box_c, k, axis=0)
    szz = _box(_box(z * z, k, axis=1), k, axis=0)
    p = suz / suu
    q = svz / suu
    a = sz / n
    ss = szz - n * a * a - suu * (p * p + q * q)
    rms = np.sqrt(np.maximum(ss, 0.0) / n)
    return p / cell_size, q / cell_size, rms


def step_height(
    heights: np.ndarray, dz_dx: np.ndarray, dz_dy: np.ndarray, cell_size: float
) -> np.ndarray:
    """Largest height difference between each cell and its 8 neighbours beyond what the
    local plane predicts: ``max_n |z_n − z_c − (∂z/∂x·Δx_n + ∂z/∂y·Δy_n)|`` (m).

    A smooth slope of any steepness reads ~0 (the slope term handles it); a rock, ledge
    or pit edge reads about its height. Neighbours past the map edge are skipped.
    """
    z = heights.astype(np.float64)
    gx = dz_dx * cell_size  # per cell of offset
    gy = dz_dy * cell_size
    rows, cols = z.shape
    out = np.zeros_like(z)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if not (dv or du):
                continue
            r0, r1 = max(0, -dv), min(rows, rows - dv)
            c0, c1 = max(0, -du), min(cols, cols - du)
            here = (slice(r0, r1), slice(c0, c1))
            there = (slice(r0 + dv, r1 + dv), slice(c0 + du, c1 + du))
            d = np.abs(z[there] - z[here] - (gx[here] * du + gy[here] * dv))
            np.maximum(out[here], d, out=out[here])
    return out


def _row_distance(blocked: np.ndarray) -> np.ndarray:
    """Distance (cells) along each row to the nearest blocked cell in that row (inf if none)."""
    rows, cols = blocked.shape
    idx = np.broadcast_to(np.arange(cols, dtype=np.float64), (rows, cols))
    last = np.maximum.accumulate(np.where(blocked, idx, -np.inf), axis=1)
    nxt = np.minimum.accumulate(np.where(blocked, idx, np.inf)[:, ::-1], axis=1)[:, ::-1]
    return np.minimum(idx - last, nxt - idx)


def obstacle_distance(blocked: np.ndarray, max_cells: float) -> np.ndarray:
    """Euclidean distance (cells) from each cell to the nearest blocked cell, exact up to
    ``max_cells`` (cells farther away read ``inf``).

    Separable: the distance along each row, then the minimum over the rows within
    ``max_cells`` of ``dv² + row_distance²``.
    """
    g2 = _row_distance(blocked) ** 2
    rows = blocked.shape[0]
    k = int(math.floor(max_cells))
    best = g2.copy()
    for dv in range(1, k + 1):
        if dv >= rows:
            break
        np.minimum(best[:-dv], g2[dv:] + dv * dv, out=best[:-dv])
        np.minimum(best[dv:], g2[:-dv] + dv * dv, out=best[dv:])
    dist = np.sqrt(best)
    return np.where(dist <= max_cells + 1e-9, dist, np.inf)


def build_costmap(
    heights: np.ndarray, cell_size: float, config: CostmapConfig | None = None
) -> CostMap:
    """Slope/roughness/step cost map of a heightfield.

    Features, per cell (all from a least-squares plane fit over a ``(2k+1)²`` window,
    see :func:`plane_fit`, plus the raw neighbour differences):

    - slope ``s = arccos(n_z) = atan(‖∇z‖)`` with ``n`` the fitted plane's unit normal;
    - roughness ``ρ`` = RMS residual of the fit (m);
    - step ``h`` = max over the 8 neighbours of the height difference not explained by
      the fitted plane (m; :func:`step_height`): rocks, ledges and pit edges.

    Untraversable (cost ``inf``): ``s > s_c`` or ``h > h_max`` or ``ρ > ρ_max``, or
    within ``border`` of the map edge; that set is then grown by ``inflation_radius``.
    Elsewhere, with ``d`` the distance to the nearest untraversable cell and ``R`` the
    ``clearance_radius``::

        cost = 1 + w_s·(s/s_c)² + w_r·(ρ/ρ_max) + w_h·(h/h_max)² + w_c·max(0, 1 − d/R)

    so flat smooth open ground costs 1 (the minimum, which the A* heuristic uses) and a
    cell at the critical slope costs ``1 + w_s`` plus the rest. Parameters are in
    :class:`CostmapConfig`.

    Args:
        heights: float (rows, cols) heights in metres, ``heights[row, col]`` with
            row ↔ y and col ↔ x, origin at the grid centre.
        cell_size: grid spacing in metres.
        config: parameters (defaults: :class:`CostmapConfig`).

    Raises:
        TerrainError: heights not a finite 2-D array of at least 3×3, or a bad cell size.
    """
    cfg = config or CostmapConfig()
    h = np.asarray(heights)
    if h.ndim != 2 or min(h.shape) < 3:
        raise TerrainError(f"heights must be a 2-D array of at least 3x3, got shape {h.shape}")
    if not np.all(np.isfinite(h)):
        raise TerrainError("heights must be finite (found NaN or inf)")
    if not (math.isfinite(cell_size) and cell_size > 0):
        raise TerrainError(f"cell_size must be a positive number of metres, got {cell_size}")
    k = max(1, int(round(cfg.fit_radius / cell_size)))
    gx, gy, rough = plane_fit(h, cell_size, k)
    slope = np.arctan(np.hypot(gx, gy))
    step = step_height(h, gx, gy, cell_size)
    s_c = math.radians(cfg.critical_slope_deg)
    blocked = (slope > s_c) | (step > cfg.max_step) | (rough > cfg.max_roughness)
    b = int(math.ceil(cfg.border / cell_size - 1e-9))
    if b > 0:
        blocked[:b, :] = blocked[-b:, :] = True
        blocked[:, :b] = blocked[:, -b:] = True
    r_inf = cfg.inflation_radius / cell_size
    r_clear = cfg.clearance_radius / cell_size
    dist = obstacle_distance(blocked, max(r_inf, r_inf + r_clear))
    inflated = dist <= r_inf + 1e-9
    cost = (
        1.0
        + cfg.slope_weight * (slope / s_c) ** 2
        + cfg.roughness_weight * (rough / cfg.max_roughness)
        + cfg.step_weight * (step / cfg.max_step) ** 2
    )
    if r_clear > 0:
        d_free = np.maximum(dist - r_inf, 0.0)  # distance from the inflated boundary
        cost += cfg.clearance_weight * np.clip(1.0 - d_free / r_clear, 0.0, 1.0)
    cost = np.where(inflated, np.inf, cost)
    return CostMap(
        cost=cost.astype(np.float32),
        slope=slope.astype(np.float32),
        roughness=rough.astype(np.float32),
        step=step.astype(np.float32),
        cell_size=float(cell_size),
    )
