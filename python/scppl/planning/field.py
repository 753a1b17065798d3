"""A cost-to-go field per goalpoint on a cost map, and its descent from any point.

The field (computed in Rust, ``crates/planning/src/field.rs``) is Dijkstra from the goal
over A*'s moves: 8-connected, a move costs ``step × (c_a + c_b) / 2`` with step 1 or √2
cells, no diagonal squeeze between traversable cells past an untraversable corner. An
untraversable cell costs ``untraversable_cost`` (default 1e3, about 100× the dearest
traversable cell of :func:`~scppl.planning.build_costmap`) instead of being a wall, so every
cell has a finite value and from untraversable ground the field leads out by the way that
crosses the least of it. Values are in cost × cells (× ``cell_size`` for cost × metres).

>>> ctg = cost_to_go(costmap, goal_xy)
>>> ctg.value_at(xy)           # (N,) bilinear cost-to-go at world points
>>> ctg.descent(xy)            # (N, 2) world points from xy's cell to the goal's

World ↔ cell conventions are :mod:`scppl.planning.planner`'s (``world_to_cell``,
``cell_to_world``): row ↔ y, col ↔ x, origin at the grid centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scppl import _native
from scppl.errors import ConfigError, PlanningError
from scppl.planning.costmap import CostMap
from scppl.planning.planner import (
    PlannerConfig,
    _snap,
    cell_to_world,
    nearest_cell,
    surface_height,
)

DEFAULT_UNTRAVERSABLE_COST: float = _native.DEFAULT_UNTRAVERSABLE_COST


@dataclass(frozen=True, eq=False)
class CostToGo:
    """The cost-to-go field of one goalpoint on one cost map (build it with
    :func:`cost_to_go`).

    Attributes:
        field: float64 (rows, cols), read-only: each cell's cost to the goal cell in
            cost × cells, 0 there, finite everywhere.
        costmap: the cost map it was computed on.
        goal_xy: float64 (2,), the goalpoint as given, world ``(x, y)`` (m).
        goal_cell: ``(row, col)`` of the goal cell: the goalpoint's own cell, or the nearest
            traversable one within the snap radius.
        untraversable_cost: the cost per untraversable cell it was computed with (the
            scalar; see ``escape`` for per-cell costs).
        escape: float32 (rows, cols) or ``None``: per-cell costs of the untraversable
            cells, when the field was computed with them (see :func:`cost_to_go`).
        grid: float32 (rows, cols), read-only: the cost grid the field and its descents
            use (the cost map's, untraversable cells at their ``escape`` costs if given);
            derived from ``costmap`` and ``escape`` when not given.
    """

    field: np.ndarray
    costmap: CostMap
    goal_xy: np.ndarray
    goal_cell: tuple[int, int]
    untraversable_cost: float
    escape: np.ndarray | None = None
    grid: np.ndarray = None  # type: ignore[assignment]  # set in __post_init__

    def __post_init__(self) -> None:
        grid = self.grid if self.grid is not None else _grid(self.costmap, self.escape)
        grid = grid.view()  # read-only here; the cost map's own array stays writable
        grid.setflags(write=False)
        object.__setattr__(self, "grid", grid)

    @property
    def cell_size(self) -> float:
        """Grid spacing (m)."""
        return self.costmap.cell_size

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.costmap.shape

    def value_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear cost-to-go (cost × cells) at world points ``xy`` (N, 2) or (2,): (N,).

        Points off the map read the nearest edge's values (the edge extends outward).
        """
        return surface_height(self.field, self.cell_size, xy)

    def cell_of(self, xy: np.ndarray) -> tuple[int, int]:
        """The cell whose centre is nearest the world point ``xy``, clamped into the grid."""
        try:
            x, y = float(xy[0]), float(xy[1])
        except (TypeError, IndexError):  # (1, 2), which world_to_cell accepts too
            x, y = (float(v) for v in np.ravel(xy)[:2])
        return nearest_cell(x, y, self.shape, self.cell_size)

    def descent(self, xy: np.ndarray, max_steps: int | None = None) -> np.ndarray:
        """The field's descent from the world point ``xy`` (2,): the centres (N, 2), world
        ``(x, y)`` in metres, of the cells visited from the one nearest ``xy`` (clamped into
        the grid) towards the goal cell, at most ``max_steps`` moves (default ``rows *
        cols``, which always reaches it). Each move goes to the neighbour that starts an
        optimal path under the field's model; from untraversable ground that is the
        shortest way out.
        """
        rows, cols = self.shape
        steps = rows * cols if max_steps is None else int(max_steps)
        cost = self.grid
        r, c = self.cell_of(xy)
        # A walk of `steps` moves only reads cells within `steps + 1` of its start: on a
        # window that size the walk is the same, and the binding checks far fewer cells.
        k = steps + 1
        r0, c0 = max(0, r - k), max(0, c - k)
        window = (slice(r0, min(rows, r + k + 1)), slice(c0, min(cols, c + k + 1)))
        if window[0].stop - r0 < rows or window[1].stop - c0 < cols:
            cost = np.ascontiguousarray(cost[window])
            values = np.ascontiguousarray(self.field[window])
        else:
            r0 = c0 = 0
            values = self.field
        cells = _native.descend_field(
            cost, values, (r - r0, c - c0), steps, self.untraversable_cost
        )
        return cell_to_world(cells + (r0, c0), self.shape, self.cell_size)


def cost_to_go(
    costmap: CostMap,
    goal_xy: np.ndarray,
    *,
    goal_index: int | None = None,
    snap_radius: float = PlannerConfig.snap_radius,
    untraversable_cost: float = DEFAULT_UNTRAVERSABLE_COST,
    escape: np.ndarray | None = None,
) -> CostToGo:
    """The cost-to-go field of the goalpoint ``goal_xy`` (world ``(x, y)``, m) on ``costmap``.

    The goal cell is the goalpoint's own cell or, when that is untraversable, the nearest
    traversable cell within ``snap_radius`` metres (as :func:`~scppl.planning.plan_path`
    snaps goalpoints, with the same default radius; 0 accepts only the goalpoint's own
    cell). About 40 ms for a 401 × 401 map on one core.

    Args:
        costmap: the cost map (:func:`~scppl.planning.build_costmap`), at least 2 × 2.
        goal_xy: the goalpoint (2,).
        goal_index: the goalpoint's index in its route, for the error (and its message).
        snap_radius: how far the goal may move to traversable ground (m).
        untraversable_cost: cost per untraversable cell, finite and > 0.
        escape: optional (rows, cols) per-cell costs for the untraversable cells instead
            of the scalar (finite and > 0 there; other cells are ignored), so that a
            descent out of untraversable ground takes its mildest way, not merely its
            shortest. The goal is still snapped to traversable ground as above.

    Raises:
        PlanningError: the goalpoint is off the map or on untraversable ground (no
            traversable cell within ``snap_radius``); the message names it and
            ``goal_index`` is the caller's.
        ConfigError: a non-finite goalpoint, a map smaller than 2 × 2, or a bad
            ``untraversable_cost`` (or cost map).
    """
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(2).copy()
    if not np.isfinite(goal).all():
        raise ConfigError(f"goal_xy must be finite, got {goal.tolist()}")
    if min(costmap.shape) < 2:
        raise ConfigError(f"the cost map must be at least 2x2, got shape {costmap.shape}")
    what = "goalpoint" if goal_index is None else f"goalpoint {goal_index}"
    cell = _snap(costmap, goal, what, snap_radius, goal_index=goal_index)
    if escape is not None:
        escape = np.ascontiguousarray(escape, dtype=np.float32)
        if escape.shape != costmap.shape:
            raise ConfigError(
                f"escape must have the cost map's shape {costmap.shape}, got {escape.shape}"
            )
        bad = ~np.isfinite(costmap.cost) & ~(np.isfinite(escape) & (escape > 0))
        if bad.any():
            raise ConfigError(
                "escape must be finite and > 0 on every untraversable cell "
                f"({int(bad.sum())} are not)"
            )
        escape.setflags(write=False)
    cost = _grid(costmap, escape)
    try:
        field = _native.cost_to_go_field(cost, cell, float(untraversable_cost))
    except PlanningError as err:  # the binding's (its goal is number 0): name ours
        raise PlanningError(
            f"{what} at ({goal[0]:.2f}, {goal[1]:.2f}) m: {err}", goal_index=goal_index
        ) from err
    field.setflags(write=False)
    goal.setflags(write=False)
    return CostToGo(
        field=field,
        costmap=costmap,
        goal_xy=goal,
        goal_cell=cell,
        untraversable_cost=float(untraversable_cost),
        escape=escape,
        grid=cost,
    )


def _grid(costmap: CostMap, escape: np.ndarray | None) -> np.ndarray:
    """The float32 cost grid the Rust field works on: the cost map's, with the
    untraversable cells at their ``escape`` costs when given (then none is ``inf``)."""
    cost = np.ascontiguousarray(costmap.cost, dtype=np.float32)  # no copy if so
    if escape is None:
        return cost
    return np.where(np.isfinite(cost), cost, escape).astype(np.float32)
