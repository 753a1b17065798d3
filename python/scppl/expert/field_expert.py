"""The field expert (issue #29): follow each goalpoint's cost-to-go field from wherever the
robot is, instead of chasing one path planned from the start.

Per route it builds one :class:`~scppl.planning.CostToGo` per goalpoint on the expert's cost
map (once, cached like :class:`~scppl.expert.Expert`'s plan), and its **reference path**, an
optimal descent of those fields from the start through each goalpoint: A*'s path where A*
can plan the route (every optimal path of the 8-connected graph descends the exact field;
A* breaks ties towards the straight line), else the fields' own descent, shortcut and
smoothed as the planner treats its A* cells (see :meth:`FieldExpert.plan`).

At a state it pursues (today's terrain-aware speed law,
:func:`~scppl.expert.pursuit.pursuit_action`) one of two tracks, a pure function of the state:

* **on track** — within ``join_radius`` of the current leg of the reference path: that path,
  exactly as the path expert pursues its A* path. The descent from any point of it runs
  along it, so this is following the field without re-deriving it every step.
* **off track** — farther away, or where both the robot and the nearest point of the path
  stand on untraversable cells (only a descent reference crosses such ground, out of a start
  on it): the local descent from the robot's own cell for ``descent_cells`` moves, its first
  cost-aware line-of-sight shortcut taken (as the planner's), corners rounded
  (``smoothing_passes``). One such track per (goalpoint, cell), memoised: it starts at the
  cell's centre, so it depends on the cell alone.

The field gives untraversable cells a finite cost, so from a learner's state on ground the
cost map rejects the descent leads out by the shortest way; the path expert cannot plan
from there.

**Getting out of trouble** (a pure function of the state: position, heading, measured
forward speed). Let ``α`` be the heading error to the pursued track's lookahead point and
``blocked`` mean that the robot's cell, or the cell ``probe_ahead`` metres in front of its
nose, is untraversable on the cost map. The expert backs up — ``v = reverse_speed`` (< 0),
``ω = clip(turn_gain·α, ±reverse_omega)`` so that the nose comes round towards the track —
when

* ``blocked`` and ``|α| > turn_in_place_deg`` (it would otherwise turn on the spot against
  the obstacle), or
* it is already reversing (measured forward speed < ``-reversing_speed``) with
  ``|α| > release_deg``, and off track or ``blocked``: the measured velocity is the
  hysteresis, so a three-point turn finishes without hidden history, or
* off track and ``|α| > reverse_deg`` (the way out lies behind).

On track and unobstructed, a sharp turn at a goalpoint, or the robot rolling back a
little as it brakes, keeps pursuit's turn on the spot.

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

from scppl.errors import PlanningError
from scppl.expert.expert import Expert, ExpertConfig, _segments, _slope_under
from scppl.expert.pursuit import Track
from scppl.planning.field import DEFAULT_UNTRAVERSABLE_COST, CostToGo, cost_to_go
from scppl.planning.planner import (
    PlannerConfig,
    _segment_costs,
    _smooth_legs,
    cell_to_world,
    cost_at,
    nearest_cell,
    plan_path,
    resample,
    shortcut,
    surface_height,
    world_to_cell,
)
from scppl.types import RobotState, Route


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """Parameters of the field expert's tracks and recovery (SI units, degrees).

    Attributes:
        join_radius: within this distance of the reference path's current leg the
            expert pursues that path; farther away, its local descent (m).
        shortcut_horizon: longest line-of-sight shortcut of the descent reference path (m). The
            planner's 8 m serves A*'s cells, which keep near the straight line on open
            ground; a descent's cells run the octile way (diagonal, then straight), so
            only a longer jump straightens them.
        descent_cells: moves of the local descent looked at off track (cells); its
            first line-of-sight shortcut is taken as the A* planner's (see
            :func:`~scppl.planning.planner.shortcut`).
        shortcut_stride: the shortcut's far end is tried at every this-many-th vertex of
            the local descent (and its last), to bound the cost of building it.
        smoothing_passes: ``[¼, ½, ¼]`` passes over the local polyline, resampled at one
            cell, after the jump (its ends stay put); 0 leaves the grid's corners.
        probe_ahead: the cell this far in front of the nose is checked for ``blocked`` (m).
        reverse_deg: back up beyond this heading error to the track.
        release_deg: while already reversing, keep backing up beyond this heading error.
        reversing_speed: measured forward speed below ``-this`` counts as reversing (m/s).
        reverse_speed: commanded speed while backing up (m/s, < 0).
        reverse_omega: yaw-rate limit while backing up (rad/s).
        escape_cap: the dearest untraversable cell costs the fields this many times the
            mildest (see :meth:`FieldExpert.escape_costs`).
    """

    join_radius: float = 1.0
    shortcut_horizon: float = 30.0
    descent_cells: int = 64
    shortcut_stride: int = 4
    smoothing_passes: int = 4
    probe_ahead: float = 0.4
    reverse_deg: float = 100.0
    release_deg: float = 45.0
    reversing_speed: float = 0.1
    reverse_speed: float = -0.4
    reverse_omega: float = 1.0
    escape_cap: float = 10.0


class FieldExpert(Expert):
    """A cost-to-go field per goalpoint plus terrain-aware pure pursuit of its descent.

    An :class:`~scppl.expert.Expert` with another plan and another controller: it keeps the
    path expert's binding to the env's route, :meth:`from_map`, :attr:`costmap`,
    :attr:`path`, :attr:`leg_ends` and :meth:`cross_track_error`, and replaces
    :meth:`plan` (the reference path: the field's descent from the start through each
    goalpoint) and :meth:`act` (a pure function of the state and the cached fields).
    """

    kind = "field"

    def __init__(
        self, env: Any, config: ExpertConfig | None = None, field: FieldConfig | None = None
    ) -> None:
        self.field_config = field or FieldConfig()
        self._fields: list[CostToGo] | None = None
        self._local: dict[tuple[int, tuple[int, int]], Track] = {}
        #: how the reference path was found: ``"astar"`` or ``"descent"`` (see :meth:`plan`)
        self.reference = ""
        super().__init__(env, config)

    # -- planning -------------------------------------------------------------------

    def _set_map(self, heights: np.ndarray, cell_size: float, route: Route) -> None:
        super()._set_map(heights, cell_size, route)
        self._fields = None
        self._local = {}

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
            escape = self.escape_costs()
            self._fields = [
                cost_to_go(cm, g, goal_index=i, snap_radius=snap, escape=escape)
                for i, g in enumerate(goals)
            ]
        return self._fields

    def escape_costs(self) -> np.ndarray:
        """float32 (rows, cols): what each untraversable cell costs the fields,
        ``DEFAULT_UNTRAVERSABLE_COST × clip(severity, 1, escape_cap)`` with severity the
        largest of slope, step and roughness over their untraversable limits. A descent out
        of untraversable ground then takes its mildest way (a slope a little past the
        critical one, a merely inflated margin) rather than over a wall's face; other
        cells are ignored."""
        cm, cc = self.costmap, self.config.costmap
        severity = np.maximum.reduce(
            [
                cm.slope / math.radians(cc.critical_slope_deg),
                cm.step / cc.max_step,
                cm.roughness / cc.max_roughness,
            ]
        )
        severity = np.clip(severity, 1.0, self.field_config.escape_cap)
        return (DEFAULT_UNTRAVERSABLE_COST * severity).astype(np.float32)

    def plan(self) -> np.ndarray:
        """The reference path (N, 3) on the surface (m), computed once and cached: an
        optimal descent of the fields from the start through each goalpoint.

        Where the A* planner can plan the route, that is its path
        (:func:`~scppl.planning.plan_path`): every optimal path of the 8-connected graph
        descends the exact cost-to-go, so A*'s path is the field's descent with A*'s
        tie-break among equal-cost cells, which keeps near the straight line on open
        ground (a test checks that the costs agree). Where it cannot — the start on
        untraversable ground, a goalpoint reachable only across it — it is the fields' own
        descent from the previous goalpoint (the start for the first) to each goal cell,
        shortcut and smoothed as :func:`~scppl.planning.plan_path` treats its A* cells.

        Raises:
            PlanningError: a goalpoint is off the map or on untraversable ground.
        """
        self._sync()
        if self._path is None:
            assert self._route is not None and self._heights is not None
            cm = self.costmap
            start = np.asarray(self._route.start_pose[:2], dtype=np.float64)
            try:
                path, ends = plan_path(
                    cm, self._heights, start, self._route.goalpoints, self.config.planner
                )
                self.reference = "astar"
            except PlanningError:
                xy, ends = self._descent_path(start)
                path = np.column_stack([xy, surface_height(self._heights, self._cell_size, xy)])
                self.reference = "descent"
            slope = _slope_under(cm, path) / math.radians(self.config.costmap.critical_slope_deg)
            self._track = Track.build(path, ends, slope, self.config.pursuit)
            self._path, self._leg_ends = path, ends
            self._segments = _segments(path)
        return self._path

    @property
    def _planner_config(self) -> PlannerConfig:
        return dataclasses.replace(
            self.config.planner, shortcut_horizon=self.field_config.shortcut_horizon
        )

    def _descent_path(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The fields' descent from ``start`` through every goalpoint, shortcut and
        smoothed: ``(xy (N, 2), leg_ends (M,))``."""
        cm, cfg = self.costmap, self._planner_config
        here, legs = start, []
        for f in self.fields:
            cells = np.rint(world_to_cell(f.descent(here), f.shape, f.cell_size))
            goal = f.goal_xy
            if not np.isfinite(cost_at(cm, goal[None]))[0]:  # snapped: its cell
                goal = cell_to_world([f.goal_cell], f.shape, f.cell_size)[0]
            xy = cell_to_world(cells, f.shape, f.cell_size)
            if len(xy) >= 2:
                xy[0], xy[-1] = here, goal
            else:
                xy = np.stack([here, goal])
            legs.append((xy, xy[shortcut(cm, xy, self._cum_cost(f, xy), cfg)]))
            here = goal
        return _smooth_legs(cm, legs, cfg)

    # -- acting ---------------------------------------------------------------------

    def track_at(self, state: RobotState) -> tuple[Track, int, float] | None:
        """The track pursued at ``state``, the leg of it to follow and the robot's arc
        length on that leg (m): the reference path and ``state.waypoint_index`` on track
        (within ``join_radius`` of that leg, unless both the robot and its nearest point on
        the leg stand on untraversable cells), else the local descent of that goalpoint's
        field from the robot's cell and its leg 0. ``None`` once every goalpoint is reached."""
        pos = state.position
        return self._track_at(int(state.waypoint_index), float(pos[0]), float(pos[1]))

    def _track_at(self, m: int, x: float, y: float) -> tuple[Track, int, float] | None:
        """:meth:`track_at` for goalpoint ``m`` and the robot at ``(x, y)`` (native pursuit:
        :meth:`~scppl.expert.pursuit.Track.native`)."""
        self.plan()
        tr = self._track
        assert tr is not None
        if m < 0 or m >= len(tr.leg_ends):
            return None
        native = tr.native(self.config.pursuit)
        s_p, d = native.project(m, x, y)
        if d <= self.field_config.join_radius:
            if not (self._untraversable((x, y)) and self._untraversable(native.point_at(s_p))):
                return tr, m, s_p
        track = self._local_track(m, np.array([x, y]))
        return track, 0, track.native(self.config.pursuit).project(0, x, y)[0]

    def _local_track(self, m: int, p: np.ndarray) -> Track:
        """Off track: the local descent of field ``m`` from ``p``'s cell (memoised)."""
        f = self.fields[m]
        key = (m, f.cell_of(p))
        track = self._local.get(key)
        if track is None:
            xy = self._local_xy(f, cell_to_world([key[1]], f.shape, f.cell_size)[0])
            assert self._heights is not None
            path = np.column_stack([xy, surface_height(self._heights, self._cell_size, xy)])
            slope = _slope_under(self.costmap, path) / math.radians(
                self.config.costmap.critical_slope_deg
            )
            n = len(path) - 1
            # Not the route's last leg: a second, empty leg, so pursuit does not brake for it.
            ends = [n] if m == len(self.fields) - 1 else [n, n]
            track = Track.build(path, np.array(ends), slope, self.config.pursuit)
            self._local[key] = track
        return track

    def _local_xy(self, f: CostToGo, p: np.ndarray) -> np.ndarray:
        """The local polyline (K, 2) from the cell centre ``p``: its descent on field
        ``f`` for ``descent_cells`` moves, ending at the goalpoint when it reaches it, after
        the first cost-aware line-of-sight jump from ``p``."""
        d = f.descent(p, self.field_config.descent_cells)
        pts = [p[None], d[1:]]
        if f.cell_of(d[-1]) == f.goal_cell:
            pts.append(f.goal_xy[None])
        xy = np.concatenate(pts, axis=0)
        keep = np.ones(len(xy), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9
        xy = xy[keep]
        if len(xy) < 2:
            xy = np.vstack([p, f.goal_xy])
            if np.linalg.norm(xy[1] - xy[0]) <= 1e-9:  # at the goal's own centre
                xy[1] += (1e-3, 0.0)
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

    def _cum_cost(self, f: CostToGo, pts: np.ndarray) -> np.ndarray:
        """Cumulative cost (cost × m) along a polyline, untraversable cells at the
        field's own costs for them (so a descent out of them has a finite cost)."""
        c = cost_at(self.costmap, pts)
        bad = ~np.isfinite(c)
        if bad.any():
            rc = np.rint(world_to_cell(pts[bad], f.shape, f.cell_size)).astype(np.int64)
            rc = np.clip(rc, 0, np.array(f.shape) - 1)
            c[bad] = f.grid[rc[:, 0], rc[:, 1]]
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1) * 0.5 * (c[:-1] + c[1:])
        return np.concatenate([[0.0], np.cumsum(step)])

    def _untraversable(self, xy: np.ndarray | tuple[float, float]) -> bool:
        """Whether the cell nearest ``xy`` (clamped into the map) is untraversable."""
        cm = self.costmap
        r, c = nearest_cell(float(xy[0]), float(xy[1]), cm.shape, cm.cell_size)
        return not math.isfinite(float(cm.cost[r, c]))

    def blocked(self, state: RobotState) -> bool:
        """Whether the robot's cell or the cell ``probe_ahead`` in front of its nose is
        untraversable on the cost map."""
        p = np.asarray(state.position, dtype=np.float64)[:2]
        yaw = float(state.rpy[2])
        ahead = p + self.field_config.probe_ahead * np.array([math.cos(yaw), math.sin(yaw)])
        return self._untraversable(p) or self._untraversable(ahead)

    def act(self, state: RobotState) -> np.ndarray:
        """``(v, ω)`` float32 (2,) inside the action bounds for ``state``: pursuit of the
        track :meth:`track_at` picks, or backing up by the module's rule; zeros once every
        goalpoint is reached. A pure function of the state and the cached fields.

        The pursuit maths run in Rust (:meth:`~scppl.expert.pursuit.Track.native`), bit for
        bit the Python functions' results; the state's floats are read once."""
        pos, rpy = state.position, state.rpy
        x, y = float(pos[0]), float(pos[1])
        picked = self._track_at(int(state.waypoint_index), x, y)
        if picked is None:
            return np.zeros(2, dtype=np.float32)
        track, leg, s_p = picked
        cfg, fc = self.config.pursuit, self.field_config
        native = track.native(cfg)
        yaw = float(rpy[2])
        v_meas = float(state.lin_vel_body[0])
        w_meas = float(state.ang_vel_body[2])
        alpha, tx, ty = native.aim(leg, s_p, x, y, yaw, v_meas)
        a = abs(alpha)
        off = track is not self._track
        turning = a > math.radians(cfg.turn_in_place_deg)
        reversing = v_meas < -fc.reversing_speed and a > math.radians(fc.release_deg)
        reverse = (off and (a > math.radians(fc.reverse_deg) or reversing)) or (
            (turning or reversing) and self.blocked(state)
        )
        if reverse and tx * tx + ty * ty > 1e-8:
            w = min(max(cfg.turn_gain * alpha, -fc.reverse_omega), fc.reverse_omega)
            return np.array(native.limit(fc.reverse_speed, w, v_meas, w_meas), dtype=np.float32)
        # off track: leg 0 of the local track (pursuit reads it as waypoint 0)
        v, w = native.act(x, y, yaw, float(rpy[0]), float(rpy[1]), v_meas, w_meas, leg, s_p)
        return np.array((v, w), dtype=np.float32)
