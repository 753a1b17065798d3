"""Terrain-aware pure pursuit along a planned path.

Frames (docs/architecture.md): world ENU, z up; body x forward, y left; SI units. Everything
here is a pure function of the robot state and the precomputed :class:`Track`.

:func:`pursuit_action_native` and :func:`project_native` are the same functions in Rust
(``planning::pursuit``, through :meth:`Track.native`): operation for operation the same
maths, so the same results bit for bit (``tests/test_pursuit_native.py``), in a few
microseconds instead of tens. The field expert acts with them; the path expert keeps the
Python ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scppl import _native
from scppl.types import ACTION_HIGH, ACTION_LOW, RobotState

#: where a :class:`Track` keeps its native twin: ``(config, PursuitTrack)``
_TWIN = "_native_twin"


@dataclass(frozen=True)
class PursuitConfig:
    """Parameters of :func:`pursuit_action` (SI units; angles in degrees).

    Attributes:
        v_max: cruise speed (m/s), at most the action bound 2.
        v_min: slowest forward speed while tracking (m/s), except when turning in place.
        lookahead_min: shortest lookahead distance (m).
        lookahead_max: longest lookahead distance (m).
        lookahead_time: lookahead grows by this many seconds of the measured speed.
        max_lateral_accel: ``v ≤ √(a_lat / |κ|)`` for the pursuit arc and for the path
            curvature ahead (m/s²).
        curvature_horizon: path curvature is checked this far ahead (m).
        curvature_window: path curvature is the heading change over ±this arc (m).
        slope_horizon: terrain slope along the path is checked this far ahead (m).
        slope_slowdown: speed factor loss at the critical slope: ``1 − k·s/s_c``.
        tilt_ref_deg: reference tilt for the roll/pitch slowdown.
        tilt_slowdown: speed factor loss at the reference tilt: ``1 − k·tilt/tilt_ref``,
            with tilt = max(|roll|, nose-up pitch) of the current state. Nose-down pitch
            is left out on purpose: braking while pitched down a slope loads the front
            wheels and can flip the robot forward; descents are slowed for beforehand by
            the slope and crest terms.
        crest_window: the grade change is measured between the chords over
            ``[s − w, s]`` and ``[s, s + w]`` of the path's height profile (m).
        crest_horizon: grade changes (crests and dips) are checked this far ahead (m).
        crest_ref_deg: reference grade change for the crest slowdown.
        crest_slowdown: speed factor loss at the reference grade change:
            ``1 − k·Δθ/Δθ_ref`` (floored at ``v_min``).
        goal_decel: near the final goal ``v ≤ v_min + √(2·a·d)`` (m/s²), ``d`` the arc
            length left.
        turn_in_place_deg: beyond this heading error to the lookahead point the robot
            stops and turns on the spot.
        turn_gain: ``ω = k·α`` while turning on the spot (1/s).
        omega_max: yaw-rate limit (rad/s), at most the action bound 2.
        dv_max: largest change of ``v`` per control step relative to the measured forward
            speed (m/s).
        dw_max: largest change of ``ω`` per control step relative to the measured yaw
            rate (rad/s).
    """

    v_max: float = 1.5
    v_min: float = 0.3
    lookahead_min: float = 0.5
    lookahead_max: float = 1.5
    lookahead_time: float = 0.5
    max_lateral_accel: float = 1.0
    curvature_horizon: float = 2.0
    curvature_window: float = 0.5
    slope_horizon: float = 2.0
    slope_slowdown: float = 0.6
    tilt_ref_deg: float = 25.0
    tilt_slowdown: float = 0.6
    crest_window: float = 0.3
    crest_horizon: float = 1.5
    crest_ref_deg: float = 20.0
    crest_slowdown: float = 0.75
    goal_decel: float = 0.4
    turn_in_place_deg: float = 70.0
    turn_gain: float = 2.0
    omega_max: float = 1.8
    dv_max: float = 0.5
    dw_max: float = 1.0


@dataclass(frozen=True)
class Track:
    """A planned path with what pursuit needs, precomputed (arrays over its N vertices).

    Attributes:
        xy: (N, 2) world positions (m).
        s: (N,) arc length along the path (m).
        kappa: (N,) unsigned path curvature (1/m).
        slope: (N,) terrain slope under each vertex over the cost map's critical slope.
        crest: (N,) change of the path's grade angle at each vertex (rad).
        seg: (N−1, 2) segment vectors ``xy[i+1] − xy[i]``.
        seg_len2: (N−1,) squared segment lengths (1 where zero, to divide by).
        leg_starts: (M,) first vertex of each leg.
        leg_ends: (M,) last vertex of each leg (at its goalpoint).
    """

    xy: np.ndarray
    s: np.ndarray
    kappa: np.ndarray
    slope: np.ndarray
    crest: np.ndarray
    leg_starts: np.ndarray
    leg_ends: np.ndarray
    seg: np.ndarray
    seg_len2: np.ndarray

    @classmethod
    def build(
        cls, path: np.ndarray, leg_ends: np.ndarray, slope: np.ndarray, cfg: PursuitConfig
    ) -> Track:
        """From a path (N, 3) on the surface, its leg ends and the slope ratio under
        each vertex."""
        path = np.asarray(path, dtype=np.float64)
        xy = path[:, :2]
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        kappa = path_curvature(xy, s, cfg.curvature_window)
        crest = grade_change(path[:, 2], s, cfg.crest_window)
        ends = np.asarray(leg_ends, dtype=np.int64)
        starts = np.concatenate([[0], ends[:-1]]).astype(np.int64)
        d = np.diff(xy, axis=0)
        len2 = np.einsum("ij,ij->i", d, d)
        slope = np.asarray(slope, dtype=np.float64)
        return cls(xy, s, kappa, slope, crest, starts, ends, d, np.where(len2 > 0, len2, 1.0))

    def native(self, cfg: PursuitConfig) -> _native.PursuitTrack:
        """This track and ``cfg`` in Rust (:class:`scppl._native.PursuitTrack`), built on
        first use and kept for the last config asked for (one conversion per track; the
        arrays are read then, so they must not be changed in place afterwards).

        Raises:
            ConfigError: inconsistent or non-finite arrays, or a non-finite ``cfg`` (or one
                on which :func:`pursuit_action` would raise: a negative
                ``max_lateral_accel`` or ``goal_decel``, a reference angle ≤ 0).
        """
        twin = self.__dict__.get(_TWIN)
        if twin is None or not (twin[0] is cfg or twin[0] == cfg):
            f64 = np.float64
            twin = (
                cfg,
                _native.PursuitTrack(
                    np.asarray(self.xy, dtype=f64),
                    np.asarray(self.s, dtype=f64),
                    np.asarray(self.kappa, dtype=f64),
                    np.asarray(self.slope, dtype=f64),
                    np.asarray(self.crest, dtype=f64),
                    np.asarray(self.leg_starts, dtype=np.int64),
                    np.asarray(self.leg_ends, dtype=np.int64),
                    np.asarray(self.seg, dtype=f64),
                    np.asarray(self.seg_len2, dtype=f64),
                    cfg,
                    (float(ACTION_LOW[0]), float(ACTION_LOW[1])),
                    (float(ACTION_HIGH[0]), float(ACTION_HIGH[1])),
                ),
            )
            object.__setattr__(self, _TWIN, twin)  # a cache, not a field
        return twin[1]

    def __getstate__(self) -> dict:
        """Pickles the fields only; the native twin is rebuilt on first use."""
        state = dict(self.__dict__)
        state.pop(_TWIN, None)
        return state


def path_curvature(xy: np.ndarray, s: np.ndarray, window: float) -> np.ndarray:
    """Unsigned curvature at each vertex: heading change between the chords over
    ``[s − w, s]`` and ``[s, s + w]``, divided by ``w`` (1/m)."""
    n = len(xy)
    if n < 3 or s[-1] <= 0:
        return np.zeros(n)
    x_b = np.interp(np.maximum(s - window, 0.0), s, xy[:, 0])
    y_b = np.interp(np.maximum(s - window, 0.0), s, xy[:, 1])
    x_f = np.interp(np.minimum(s + window, s[-1]), s, xy[:, 0])
    y_f = np.interp(np.minimum(s + window, s[-1]), s, xy[:, 1])
    h_in = np.arctan2(xy[:, 1] - y_b, xy[:, 0] - x_b)
    h_out = np.arctan2(y_f - xy[:, 1], x_f - xy[:, 0])
    d = np.abs(np.angle(np.exp(1j * (h_out - h_in))))
    valid = (np.hypot(xy[:, 0] - x_b, xy[:, 1] - y_b) > 1e-6) & (
        np.hypot(x_f - xy[:, 0], y_f - xy[:, 1]) > 1e-6
    )
    return np.where(valid, d / window, 0.0)


def grade_change(z: np.ndarray, s: np.ndarray, window: float) -> np.ndarray:
    """Unsigned change of the grade angle ``atan(dz/ds)`` at each vertex between the
    chords over ``[s − w, s]`` and ``[s, s + w]`` of the height profile ``z(s)`` (rad):
    large at crests and dips, which pitch the robot quickly."""
    if len(z) < 3 or s[-1] <= 0:
        return np.zeros(len(z))
    sb = np.maximum(s - window, 0.0)
    sf = np.minimum(s + window, s[-1])
    zb, zf = np.interp(sb, s, z), np.interp(sf, s, z)
    db, df = s - sb, sf - s
    back = np.arctan2(z - zb, np.where(db > 1e-9, db, 1.0))
    ahead = np.arctan2(zf - z, np.where(df > 1e-9, df, 1.0))
    return np.where((db > 1e-9) & (df > 1e-9), np.abs(ahead - back), 0.0)


def project(track: Track, leg: int, p: np.ndarray) -> tuple[float, float]:
    """Nearest point to ``p`` (x, y) on leg ``leg``: ``(arc length s, distance)``."""
    lo, hi = int(track.leg_starts[leg]), int(track.leg_ends[leg])
    if hi <= lo:
        return float(track.s[lo]), float(np.linalg.norm(p - track.xy[lo]))
    ap = p - track.xy[lo:hi]
    ab = track.seg[lo:hi]
    t = np.einsum("ij,ij->i", ap, ab) / track.seg_len2[lo:hi]
    np.clip(t, 0.0, 1.0, out=t)
    e = ap - t[:, None] * ab
    d2 = np.einsum("ij,ij->i", e, e)
    i = int(np.argmin(d2))
    ds = t[i] * (track.s[lo + i + 1] - track.s[lo + i])
    return float(track.s[lo + i] + ds), math.sqrt(float(d2[i]))


def project_native(track: Track, leg: int, p: np.ndarray) -> tuple[float, float]:
    """:func:`project` in Rust (bit for bit); ``leg`` must be one of the track's legs
    (no negative indices).

    Raises:
        ConfigError: ``leg`` is outside the track's legs.
    """
    twin = track.__dict__.get(_TWIN)
    native = twin[1] if twin is not None else track.native(PursuitConfig())
    return native.project(int(leg), float(p[0]), float(p[1]))


def pursuit_action_native(
    track: Track, state: RobotState, cfg: PursuitConfig, s_p: float | None = None
) -> np.ndarray:
    """:func:`pursuit_action` in Rust: the same float32 ``(v, ω)`` bit for bit."""
    return np.array(native_act(track, state, cfg, s_p), dtype=np.float32)


def native_act(
    track: Track, state: RobotState, cfg: PursuitConfig, s_p: float | None = None
) -> tuple[float, float]:
    """The Rust pursuit's ``(v, ω)`` in float64, before the float32 cast of
    :func:`pursuit_action_native` (what the equivalence tests compare)."""
    pos, rpy = state.position, state.rpy
    return track.native(cfg).act(
        float(pos[0]),
        float(pos[1]),
        float(rpy[2]),
        float(rpy[0]),
        float(rpy[1]),
        float(state.lin_vel_body[0]),
        float(state.ang_vel_body[2]),
        int(state.waypoint_index),
        None if s_p is None else float(s_p),
    )


def _window_max(values: np.ndarray, i0: int, i1: int) -> float:
    """Max of ``values[i0 : i1]`` (at least one element, clamped to the array)."""
    i0 = min(i0, len(values) - 1)
    return float(values[i0 : max(i1, i0 + 1)].max())


def pursuit_action(
    track: Track, state: RobotState, cfg: PursuitConfig, s_p: float | None = None
) -> np.ndarray:
    """``(v, ω)`` that follows leg ``state.waypoint_index`` of ``track``.

    1. Project the robot onto the current leg (never another leg, so a self-crossing
       route cannot capture it); lookahead ``L = clip(L_min + t_L·|v|, L_min, L_max)``
       along the leg, clamped at its goalpoint.
    2. Pure pursuit: with the lookahead point at ``(x_r, y_r)`` in the yaw frame,
       ``κ = 2·y_r / (x_r² + y_r²)`` and heading error ``α = atan2(y_r, x_r)``.
    3. Speed = the least of: ``v_max``; ``√(a_lat/|κ|)`` and ``ω_max/|κ|``; ``√(a_lat/κ_path)``
       for the path curvature ahead; ``v_max·(1 − k_s·s/s_c)`` for the slope ahead;
       ``v_max·(1 − k_c·Δθ/Δθ_ref)`` for the crests and dips ahead;
       ``v_max·(1 − k_t·tilt/tilt_ref)`` for the current roll and nose-up pitch; ``v_max·cos α``;
       ``v_min + √(2·a·d)`` on the final leg; never below ``v_min``. Past
       ``turn_in_place_deg`` of heading error: ``v = 0``, ``ω = k·α``.
    4. ``ω = v·κ``; both are limited to ``±dv_max``/``±dw_max`` around the measured body
       velocities and to the action bounds.

    ``s_p``, if given, is the caller's own :func:`project` of the robot onto that leg
    (its arc length), to save a second projection; it changes no result.

    Returns float32 (2,); zeros once every goalpoint is reached.
    """
    m = int(state.waypoint_index)
    n_legs = len(track.leg_ends)
    if m >= n_legs or m < 0:
        return np.zeros(2, dtype=np.float32)
    p = np.asarray(state.position, dtype=np.float64)[:2]
    yaw = float(state.rpy[2])
    v_meas = float(state.lin_vel_body[0])
    w_meas = float(state.ang_vel_body[2])
    if s_p is None:
        s_p = project(track, m, p)[0]
    s_end = float(track.s[track.leg_ends[m]])
    look = min(cfg.lookahead_min + cfg.lookahead_time * abs(v_meas), cfg.lookahead_max)
    s_t = min(s_p + look, s_end)
    target = np.array(
        [np.interp(s_t, track.s, track.xy[:, 0]), np.interp(s_t, track.s, track.xy[:, 1])]
    )
    dx, dy = target - p
    c, sn = math.cos(yaw), math.sin(yaw)
    xr, yr = c * dx + sn * dy, -sn * dx + c * dy
    d2 = xr * xr + yr * yr
    if d2 < 1e-8:
        return _limit(0.0, 0.0, v_meas, w_meas, cfg)
    alpha = math.atan2(yr, xr)
    kappa = 2.0 * yr / d2
    if abs(alpha) > math.radians(cfg.turn_in_place_deg):
        w = math.copysign(min(cfg.omega_max, cfg.turn_gain * abs(alpha)), alpha)
        return _limit(0.0, w, v_meas, w_meas, cfg)

    v = cfg.v_max
    ak = abs(kappa)
    if ak > 1e-9:
        v = min(v, math.sqrt(cfg.max_lateral_accel / ak), cfg.omega_max / ak)
    i0, i_k, i_s, i_c = np.searchsorted(
        track.s,
        [s_p, s_p + cfg.curvature_horizon, s_p + cfg.slope_horizon, s_p + cfg.crest_horizon],
    ).tolist()
    kp = _window_max(track.kappa, i0, i_k)
    if kp > 1e-9:
        v = min(v, math.sqrt(cfg.max_lateral_accel / kp))
    slope = _window_max(track.slope, i0, i_s)
    v = min(v, cfg.v_max * (1.0 - cfg.slope_slowdown * min(slope, 1.0)))
    crest = _window_max(track.crest, i0, i_c)
    v = min(v, cfg.v_max * (1.0 - cfg.crest_slowdown * crest / math.radians(cfg.crest_ref_deg)))
    tilt = max(abs(float(state.rpy[0])), -float(state.rpy[1]))  # roll, nose-up pitch
    t_ref = math.radians(cfg.tilt_ref_deg)
    v = min(v, cfg.v_max * max(0.0, 1.0 - cfg.tilt_slowdown * min(tilt / t_ref, 1.0)))
    v = min(v, cfg.v_max * math.cos(alpha))
    if m == n_legs - 1:
        v = min(v, cfg.v_min + math.sqrt(2.0 * cfg.goal_decel * max(s_end - s_p, 0.0)))
    v = max(v, cfg.v_min)
    return _limit(v, v * kappa, v_meas, w_meas, cfg)


def _limit(v: float, w: float, v_meas: float, w_meas: float, cfg: PursuitConfig) -> np.ndarray:
    """Rate limits around the measured velocities, then the yaw-rate and action bounds."""
    # Sliding backwards (v_meas < 0) must not forbid a forward command.
    v = min(max(v, v_meas - cfg.dv_max), max(v_meas, 0.0) + cfg.dv_max)
    w = min(max(w, w_meas - cfg.dw_max), w_meas + cfg.dw_max)
    w = min(max(w, -cfg.omega_max), cfg.omega_max)
    v = min(max(v, float(ACTION_LOW[0])), float(ACTION_HIGH[0]))
    w = min(max(w, float(ACTION_LOW[1])), float(ACTION_HIGH[1]))
    return np.array([v, w], dtype=np.float32)
