"""The field expert (issue #29): follow each goalpoint's cost-to-go field from wherever the
robot is, instead of chasing one path planned from the start.

Per route it builds one :class:`~scppl.planning.CostToGo` per goalpoint on the expert's cost
map (once, cached like :class:`~scppl.expert.Expert`'s plan). At a state it takes the
field's descent from the robot's own cell for ``descent_cells`` moves, takes its first
cost-aware line-of-sight shortcut from the robot (as the A* planner shortcuts its path, so
that on open ground it drives straight, not along the 8-connected grid's octile path),
rounds its corners (``smoothing_passes``) and pure-pursues it with today's terrain-aware speed law
(:func:`~scppl.expert.pursuit.pursuit_action` on a :class:`~scppl.expert.pursuit.Track`
built on that local descent). The descents are memoised per (goalpoint, cell), which
changes no result. The reference path (:attr:`FieldExpert.path`) is the descent from the
start traced by the same rule, one cell at a time.

**Getting out of trouble** (a pure function of the state: position, heading, measured
forward speed). Let ``α`` be the heading error to the local descent's lookahead point and
``blocked`` mean that the robot's cell, or the cell ``probe_ahead`` metres in front of its
nose, is untraversable on the cost map. The expert backs up — ``v = reverse_speed`` (< 0),
``ω = clip(turn_gain·α, ±reverse_omega)`` so that the nose comes round towards the
descent — when

* ``|α| > reverse_deg`` (the way out lies behind), or
* ``blocked`` and ``|α| > turn_in_place_deg`` (it would otherwise turn on the spot against
  the obstacle), or
* it is already reversing (measured forward speed < ``-reversing_speed``) and
  ``|α| > release_deg``: the measured velocity is the hysteresis, so a three-point turn
  finishes without hidden history.

Otherwise it drives forward exactly as pursuit does (including pursuit's turn in place
between ``turn_in_place_deg`` and ``reverse_deg`` on traversable, unobstructed ground).

Frames (docs/architecture.md): world ENU, z up; heightfields ``heights[row, col]`` in metres,
row ↔ y, col ↔ x, origin at the grid centre.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from scppl.expert.expert import Expert, ExpertConfig, _segments, _slope_under
from scppl.expert.pursuit import Track, _limit, pursuit_action
from scppl.planning.field import CostToGo, cost_to_go
from scppl.planning.planner import (
    _segment_costs,
    cost_at,
    resample,
    surface_height,
)
from scppl.types import RobotState, Route


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """Parameters of the field expert's local descent and recovery (SI units, degrees).

    Attributes:
        descent_cells: moves of the local descent looked at from each state (cells);
            its first line-of-sight shortcut is taken as the A* planner's (see
            :func:`~scppl.planning.planner.shortcut`).
        shortcut_stride: the shortcut's far end is tried at every this-many-th vertex of
            the local descent (and its last), to bound the cost of :meth:`FieldExpert.act`.
        smoothing_passes: ``[¼, ½, ¼]`` passes over the local polyline, resampled at one
            cell, after the jump (its ends stay put); 0 leaves the grid's corners.
        probe_ahead: the cell this far in front of the nose is checked for ``blocked`` (m).
        reverse_deg: back up beyond this heading error to the descent.
        release_deg: while already reversing, keep backing up beyond this heading error.
        reversing_speed: measured forward speed below ``-this`` counts as reversing (m/s).
        reverse_speed: commanded speed while backing up (m/s, < 0).
        reverse_omega: yaw-rate limit while backing up (rad/s).
    """

    descent_cells: int = 64
    shortcut_stride: int = 4
    smoothing_passes: int = 4
    probe_ahead: float = 0.4
    reverse_deg: float = 100.0
    release_deg: float = 45.0
    reversing_speed: float = 0.1
    reverse_speed: float = -0.4
    reverse_omega: float = 1.0


class FieldExpert(Expert):
    """A cost-to-go field per goalpoint plus terrain-aware pure pursuit of its local descent.

    An :class:`~scppl.expert.Expert` with another plan and another controller: it keeps the
    path expert's binding to the env's route, :meth:`from_map`, :attr:`costmap`,
    :attr:`path`, :attr:`leg_ends` and :meth:`cross_track_error`, and replaces
    :meth:`plan` (the reference path: the chain of field descents from the start through
    each goalpoint, on the surface) and :meth:`act` (a pure function of the state and the
    cached fields).
    """

    kind = "field"

    def __init__(
        self, env: Any, config: ExpertConfig | None = None, field: FieldConfig | None = None
    ) -> None:
        self.field_config = field or FieldConfig()
        self._fields: list[CostToGo] | None = None
        self._descents: dict[tuple[int, tuple[int, int]], np.ndarray] = {}
        super().__init__(env, config)

    # -- planning -------------------------------------------------------------------

    def _set_map(self, heights: np.ndarray, cell_size: float, route: Route) -> None:
        super()._set_map(heights, cell_size, route)
        self._fields = None
        self._descents = {}

    @property
    def fields(self) -> list[CostToGo]:
        """One cost-to-go field per goalpoint, computed once per route.

        Raises:
            PlanningError: a goalpoint is off the map or on untraversable ground.
        """
        self._sync()
        if self._fields is None:
            assert self._route is not None
            cm = self.costmap
            snap = self.config.planner.snap_radius
            goals = np.asarray(self._route.goalpoints, dtype=np.float64).reshape(-1, 2)
            self._fields = [
                cost_to_go(cm, g, goal_index=i, snap_radius=snap) for i, g in enumerate(goals)
            ]
        return self._fields

    def plan(self) -> np.ndarray:
        """The reference path (N, 3) on the surface (m), computed once and cached: the
        descent from the start through each goalpoint as :meth:`act` follows it — from
        the start, repeatedly one cell along the local (shortcut) descent of the current
        goalpoint's field until at that goalpoint — resampled at the planner's spacing and
        lifted onto the surface.

        Raises:
            PlanningError: a goalpoint is off the map or on untraversable ground.
        """
        self._sync()
        if self._path is None:
            assert self._route is not None and self._heights is not None
            fields, step = self.fields, self._cell_size
            here = np.asarray(self._route.start_pose[:2], dtype=np.float64)
            pieces: list[np.ndarray] = [here[None]]
            for m, f in enumerate(fields):
                pts = []
                for _ in range(4 * sum(f.shape)):  # one cell a turn: bounded, ends sooner
                    xy = self._local_xy(m, f, here)
                    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
                    s_cum = np.concatenate([[0.0], np.cumsum(seg)])
                    if s_cum[-1] <= step and np.allclose(xy[-1], f.goal_xy):
                        break
                    here = np.array(
                        [np.interp(step, s_cum, xy[:, 0]), np.interp(step, s_cum, xy[:, 1])]
                    )
                    pts.append(here)
                here = np.asarray(f.goal_xy, dtype=np.float64)
                leg = np.vstack([pieces[-1][-1:], *pts, here[None]])
                pieces.append(resample(leg, self.config.planner.spacing)[1:])
            ends = np.cumsum([len(p) for p in pieces]) - 1
            xy = np.concatenate(pieces, axis=0)
            z = surface_height(self._heights, self._cell_size, xy)
            self._path = np.column_stack([xy, z])
            self._leg_ends = ends[1:].astype(np.int64)
            self._segments = _segments(self._path)
        return self._path

    def _cum_cost(self, f: CostToGo, pts: np.ndarray) -> np.ndarray:
        """Cumulative cost (cost × m) along a polyline, untraversable cells at the
        field's untraversable cost (so a descent out of them has a finite cost)."""
        c = cost_at(self.costmap, pts)
        c = np.where(np.isfinite(c), c, f.untraversable_cost)
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1) * 0.5 * (c[:-1] + c[1:])
        return np.concatenate([[0.0], np.cumsum(step)])

    # -- acting ---------------------------------------------------------------------

    def local_track(self, state: RobotState) -> Track | None:
        """The :class:`Track` pursued at ``state``: the robot's position, then the local
        descent of field ``state.waypoint_index`` (shortcut and smoothed), ending at the
        goalpoint when the descent reaches it. ``None`` once every goalpoint is reached."""
        fields = self.fields
        m = int(state.waypoint_index)
        if m < 0 or m >= len(fields):
            return None
        p = np.asarray(state.position, dtype=np.float64)[:2]
        xy = self._local_xy(m, fields[m], p)
        assert self._heights is not None
        z = surface_height(self._heights, self._cell_size, xy)
        path = np.column_stack([xy, z])
        slope = _slope_under(self.costmap, path) / math.radians(
            self.config.costmap.critical_slope_deg
        )
        n = len(path) - 1
        # Not the route's last leg: a second, empty leg, so pursuit does not brake for it.
        ends = [n] if m == len(fields) - 1 else [n, n]
        return Track.build(path, np.array(ends), slope, self.config.pursuit)

    def _local_xy(self, m: int, f: CostToGo, p: np.ndarray) -> np.ndarray:
        """The local polyline (K, 2) from ``p``: its descent on field ``f`` (goalpoint
        ``m``) for ``descent_cells`` moves, ending at the goalpoint when it reaches it,
        after the first cost-aware line-of-sight jump from ``p``."""
        d = self._descent(m, f, p)
        pts = [p[None], d[1:]]
        if f.cell_of(d[-1]) == f.goal_cell:
            pts.append(f.goal_xy[None])
        xy = np.concatenate(pts, axis=0)
        keep = np.ones(len(xy), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9
        xy = xy[keep]
        if len(xy) < 2:
            xy = np.vstack([p, f.goal_xy])
        if len(xy) > 2:  # the first line-of-sight jump, as the planner's shortcut takes it
            cum = self._cum_cost(f, xy)
            # candidates: the first vertex, every ``shortcut_stride``-th, and the last
            js = np.unique(np.r_[1 : len(xy) : self.field_config.shortcut_stride, len(xy) - 1])
            seg = _segment_costs(self.costmap, xy[0], xy[js])
            tol = 1.0 + self.config.planner.shortcut_tolerance
            ok = np.isfinite(seg) & (seg <= tol * (cum[js] - cum[0]))
            ok[0] = True
            j = int(js[np.nonzero(ok)[0][-1]])
            xy = np.vstack([xy[:1], xy[j:]])
        passes = self.field_config.smoothing_passes
        if passes and len(xy) > 2:  # round the grid's corners; ends stay put
            xy = resample(xy, self._cell_size)
            for _ in range(passes):
                xy[1:-1] = 0.25 * xy[:-2] + 0.5 * xy[1:-1] + 0.25 * xy[2:]
        return xy

    def _descent(self, m: int, f: CostToGo, p: np.ndarray) -> np.ndarray:
        """``f.descent(p, descent_cells)``, memoised per (goalpoint, cell): the descent
        depends on the cell only, so this changes no result."""
        key = (m, f.cell_of(p))
        d = self._descents.get(key)
        if d is None:
            d = f.descent(p, self.field_config.descent_cells)
            d.setflags(write=False)
            self._descents[key] = d
        return d

    def blocked(self, state: RobotState) -> bool:
        """Whether the robot's cell or the cell ``probe_ahead`` in front of its nose is
        untraversable on the cost map."""
        cm = self.costmap
        p = np.asarray(state.position, dtype=np.float64)[:2]
        yaw = float(state.rpy[2])
        ahead = p + self.field_config.probe_ahead * np.array([math.cos(yaw), math.sin(yaw)])
        rows, cols = cm.shape
        for q in (p, ahead):
            c = int(np.clip(np.rint(q[0] / cm.cell_size + (cols - 1) / 2.0), 0, cols - 1))
            r = int(np.clip(np.rint(q[1] / cm.cell_size + (rows - 1) / 2.0), 0, rows - 1))
            if not math.isfinite(float(cm.cost[r, c])):
                return True
        return False

    def act(self, state: RobotState) -> np.ndarray:
        """``(v, ω)`` float32 (2,) inside the action bounds for ``state``: pursuit of the
        local descent, or backing up by the module's rule; zeros once every goalpoint is
        reached. A pure function of the state and the cached fields."""
        track = self.local_track(state)
        if track is None:
            return np.zeros(2, dtype=np.float32)
        cfg, fc = self.config.pursuit, self.field_config
        p = np.asarray(state.position, dtype=np.float64)[:2]
        yaw = float(state.rpy[2])
        v_meas = float(state.lin_vel_body[0])
        w_meas = float(state.ang_vel_body[2])
        look = min(cfg.lookahead_min + cfg.lookahead_time * abs(v_meas), cfg.lookahead_max)
        s_t = min(look, float(track.s[-1]))
        tx = float(np.interp(s_t, track.s, track.xy[:, 0])) - p[0]
        ty = float(np.interp(s_t, track.s, track.xy[:, 1])) - p[1]
        alpha = math.atan2(
            -math.sin(yaw) * tx + math.cos(yaw) * ty, math.cos(yaw) * tx + math.sin(yaw) * ty
        )
        a = abs(alpha)
        reverse = (
            a > math.radians(fc.reverse_deg)
            or (a > math.radians(cfg.turn_in_place_deg) and self.blocked(state))
            or (v_meas < -fc.reversing_speed and a > math.radians(fc.release_deg))
        )
        if reverse and tx * tx + ty * ty > 1e-8:
            w = min(max(cfg.turn_gain * alpha, -fc.reverse_omega), fc.reverse_omega)
            return _limit(fc.reverse_speed, w, v_meas, w_meas, cfg)
        leg_state = dataclasses.replace(state, waypoint_index=0)
        return pursuit_action(track, leg_state, cfg)
