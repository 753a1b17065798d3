"""The privileged expert (docs/architecture.md): plans once per route, then acts on any state.

Frames (docs/architecture.md): world ENU, z up; heightfields ``heights[row, col]`` in metres,
row ↔ y, col ↔ x, origin at the grid centre, ``cell_size`` in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from scppl.expert.pursuit import PursuitConfig, Track, pursuit_action_native
from scppl.planning.costmap import CostMap, CostmapConfig
from scppl.planning.planner import PlannerConfig, cached_costmap, plan_path, surface_height
from scppl.types import RobotState, Route

EXPERT_KINDS = ("field", "path")
"""The experts there are, by :attr:`ExpertConfig.kind` (``--expert`` on the CLI)."""
DEFAULT_EXPERT = "field"
"""The expert every run, evaluation and study uses unless told otherwise. It was ``path``
until the field expert won on recovery and perturbed starts; the committed studies were made
with ``path`` and are reproduced with ``--expert path``."""


@dataclass(frozen=True)
class ExpertConfig:
    """Every parameter of the expert, by part (see each class for units).

    Attributes:
        costmap: cost-map parameters.
        planner: A*, shortcutting and smoothing parameters.
        pursuit: controller parameters.
        kind: which expert :func:`~scppl.expert.make_expert` builds: ``"field"`` (the
            default, :data:`DEFAULT_EXPERT`: each goalpoint's cost-to-go field, followed
            from wherever the robot is: :class:`~scppl.expert.field_expert.FieldExpert`)
            or ``"path"`` (A* once from the start, then pure pursuit of that path:
            :class:`Expert`, the default until the field expert won the measurements of
            docs/benchmarks.md).
    """

    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    pursuit: PursuitConfig = field(default_factory=PursuitConfig)
    kind: Literal["path", "field"] = "field"


class Expert:
    """A* on a slope/roughness/step cost map plus terrain-aware pure pursuit.

    ``Expert(env)`` reads the terrain and route from an (unwrapped or wrapped)
    ``TerrainNavEnv``; when the env's route changes (a new ``reset``) the next
    :meth:`plan` or :meth:`act` re-plans. ``Expert.from_map`` needs no env.

    :meth:`act` is a pure function of the given state and the cached plan: it may be
    called at any real or predicted state, in any order, and never touches the env.
    """

    def __init__(self, env: Any, config: ExpertConfig | None = None) -> None:
        self.config = config or ExpertConfig()
        self._env = getattr(env, "unwrapped", env)
        self._heights: np.ndarray | None = None
        self._cell_size = 0.0
        self._route: Route | None = None
        self._key: tuple | None = None
        self._path: np.ndarray | None = None
        self._leg_ends: np.ndarray | None = None
        self._track: Track | None = None
        self._costmap: CostMap | None = None
        self._segments: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_map(
        cls,
        heights: np.ndarray,
        cell_size: float,
        route: Route,
        config: ExpertConfig | None = None,
    ) -> Expert:
        """An expert for ``route`` on a heightfield (metres; ``cell_size`` in metres)."""
        self = cls(None, config)
        self._set_map(np.asarray(heights), float(cell_size), route)
        return self

    # -- planning -------------------------------------------------------------------

    def _set_map(self, heights: np.ndarray, cell_size: float, route: Route) -> None:
        self._heights, self._cell_size, self._route = heights, cell_size, route
        self._key = _route_key(route)
        self._path = self._leg_ends = self._track = self._segments = None

    def _sync(self) -> None:
        """Follow the bound env to its current route (cheap when nothing changed)."""
        if self._env is None:
            return
        route = self._env.route
        if self._route is route or (self._key is not None and _route_key(route) == self._key):
            return
        self._costmap = None
        self._set_map(np.asarray(self._env.heightfield), float(self._env.cell_size), route)

    @property
    def costmap(self) -> CostMap:
        """The cost map of the current terrain."""
        self._sync()
        if self._costmap is None:
            assert self._heights is not None
            self._costmap = cached_costmap(self._heights, self._cell_size, self.config.costmap)
        return self._costmap

    def plan(self) -> np.ndarray:
        """The route's path (N, 3) on the terrain surface (m), computed once and cached.

        Raises:
            PlanningError: a goalpoint cannot be reached; the message names it.
        """
        self._sync()
        if self._path is None:
            assert self._route is not None and self._heights is not None
            cm = self.costmap
            start = np.asarray(self._route.start_pose[:2], dtype=np.float64)
            path, leg_ends = plan_path(
                cm, self._heights, start, self._route.goalpoints, self.config.planner
            )
            slope_ratio = _slope_under(cm, path) / math.radians(
                self.config.costmap.critical_slope_deg
            )
            self._track = Track.build(path, leg_ends, slope_ratio, self.config.pursuit)
            self._path, self._leg_ends = path, leg_ends
            self._segments = _segments(path)
        return self._path

    @property
    def path(self) -> np.ndarray:
        """The planned path, float64 (N, 3) world points on the terrain surface (m)."""
        return self.plan()

    @property
    def leg_ends(self) -> np.ndarray:
        """int64 (M,): index in :attr:`path` of the vertex at each goalpoint."""
        self.plan()
        assert self._leg_ends is not None
        return self._leg_ends

    # -- acting ---------------------------------------------------------------------

    def act(self, state: RobotState) -> np.ndarray:
        """``(v, ω)`` float32 (2,) inside the action bounds for ``state``.

        Follows the leg to goalpoint ``state.waypoint_index``; a pure function of the
        state and the cached plan (see :func:`~scppl.expert.pursuit.pursuit_action`; it
        runs as its Rust twin, which gives the same actions bit for bit).
        """
        self.plan()
        assert self._track is not None
        return pursuit_action_native(self._track, state, self.config.pursuit)

    def cross_track_error(self, position_xyz: np.ndarray, *, on_surface: bool = True) -> float:
        """3-D distance (m) from a point to the planned path.

        With ``on_surface`` (default) the point is first dropped onto the terrain,
        ``(x, y, h(x, y))``, as :mod:`scppl.evaluate` does, so a robot driving exactly on
        the path scores 0 whatever its chassis height.
        """
        self.plan()
        assert self._segments is not None and self._heights is not None
        p = np.asarray(position_xyz, dtype=np.float64).reshape(3).copy()
        if on_surface:
            p[2] = surface_height(self._heights, self._cell_size, p[None, :2])[0]
        return polyline_distance(p, *self._segments)


def _segments(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment starts, vectors and squared lengths of a polyline (N, D), for
    :func:`polyline_distance`."""
    if len(path) == 1:
        return path, np.zeros_like(path), np.ones(1)
    ab = np.diff(path, axis=0)
    den = np.einsum("ij,ij->i", ab, ab)
    return path[:-1], ab, np.where(den > 0, den, 1.0)


def polyline_distance(p: np.ndarray, a: np.ndarray, ab: np.ndarray, den: np.ndarray) -> float:
    """Distance from point ``p`` (D,) to the polyline of segments ``a + t·ab``, ``t ∈ [0, 1]``
    (``den`` = squared segment lengths, 1 where zero); see :func:`_segments`."""
    ap = p - a
    t = np.clip(np.einsum("ij,ij->i", ap, ab) / den, 0.0, 1.0)
    d = ap - t[:, None] * ab
    return float(np.sqrt(np.einsum("ij,ij->i", d, d).min()))


def _slope_under(costmap: CostMap, path: np.ndarray) -> np.ndarray:
    """Cost-map slope (rad) of the cell under each path vertex."""
    rows, cols = costmap.shape
    c = np.rint(path[:, 0] / costmap.cell_size + (cols - 1) / 2.0).astype(np.int64)
    r = np.rint(path[:, 1] / costmap.cell_size + (rows - 1) / 2.0).astype(np.int64)
    return costmap.slope[np.clip(r, 0, rows - 1), np.clip(c, 0, cols - 1)].astype(np.float64)


def _route_key(route: Route) -> tuple:
    return (
        tuple(float(v) for v in route.start_pose),
        np.asarray(route.goalpoints, dtype=np.float64).tobytes(),
    )
