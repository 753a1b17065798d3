//! Terrain-aware pure pursuit along a planned path: the twin of `scppl.expert.pursuit`
//! (`project`, `pursuit_action`, `_limit`, `_window_max`), for the field expert's hot path.
//!
//! Every formula is the Python one, operation for operation and in the same order, so the
//! results are the same bit for bit (a test in `tests/test_pursuit_native.py` checks it on
//! thousands of states):
//!
//! * `np.interp(x, xp, fp)` is numpy's `arr_interp` ([`interp`]): `fp[0]` left of the
//!   range, `fp[-1]` right of it and at its last point, `fp[j]` where `xp[j] == x`, else
//!   `slope·(x − xp[j]) + fp[j]` with `slope = (fp[j+1] − fp[j]) / (xp[j+1] − xp[j])` and `j`
//!   the last index with `xp[j] ≤ x`;
//! * `np.einsum("ij,ij->i")` over 2-vectors is `a0·b0 + a1·b1` (no fused multiply-add),
//!   `np.clip` and `np.argmin` keep numpy's NaN handling (a NaN is the minimum; the first
//!   minimum wins), `np.searchsorted` (side left) sorts a NaN key last;
//! * Python's `min(a, b)` is `b if b < a else a` and `max(a, b)` is `b if b > a else a`
//!   ([`py_min`], [`py_max`]), which fixes the result for NaNs and signed zeros too;
//! * `math.radians(d)` is `d · (π / 180)`, and `math.sqrt`, `cos`, `sin`, `atan2` and
//!   `copysign` are the `f64` methods (the same libm).
//!
//! Frames (docs/architecture.md): world ENU, z up; body x forward, y left; SI units.

use std::f64::consts::PI;

/// Why a [`Track`] or a [`PursuitConfig`] was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PursuitError {
    /// The track's arrays are inconsistent, out of range or not finite.
    #[error("bad pursuit track: {0}")]
    Track(String),
    /// A pursuit setting is not finite or out of its range.
    #[error("bad pursuit config: {0}")]
    Config(String),
}

/// Parameters of [`pursuit_action`], as `scppl.expert.pursuit.PursuitConfig` (SI units,
/// angles in degrees; see its docstring), plus the action bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PursuitConfig {
    /// Cruise speed (m/s).
    pub v_max: f64,
    /// Slowest forward speed while tracking (m/s).
    pub v_min: f64,
    /// Shortest lookahead (m).
    pub lookahead_min: f64,
    /// Longest lookahead (m).
    pub lookahead_max: f64,
    /// Lookahead grows by this many seconds of the measured speed.
    pub lookahead_time: f64,
    /// Lateral acceleration limit (m/s²), ≥ 0.
    pub max_lateral_accel: f64,
    /// Path curvature is checked this far ahead (m).
    pub curvature_horizon: f64,
    /// Terrain slope is checked this far ahead (m).
    pub slope_horizon: f64,
    /// Speed factor loss at the critical slope.
    pub slope_slowdown: f64,
    /// Reference tilt of the roll/pitch slowdown (degrees, > 0).
    pub tilt_ref_deg: f64,
    /// Speed factor loss at the reference tilt.
    pub tilt_slowdown: f64,
    /// Grade changes are checked this far ahead (m).
    pub crest_horizon: f64,
    /// Reference grade change of the crest slowdown (degrees, > 0).
    pub crest_ref_deg: f64,
    /// Speed factor loss at the reference grade change.
    pub crest_slowdown: f64,
    /// Deceleration towards the final goal (m/s²), ≥ 0.
    pub goal_decel: f64,
    /// Beyond this heading error the robot turns on the spot (degrees).
    pub turn_in_place_deg: f64,
    /// `ω = k·α` while turning on the spot (1/s).
    pub turn_gain: f64,
    /// Yaw-rate limit (rad/s).
    pub omega_max: f64,
    /// Largest change of `v` per step around the measured forward speed (m/s).
    pub dv_max: f64,
    /// Largest change of `ω` per step around the measured yaw rate (rad/s).
    pub dw_max: f64,
    /// Lower action bounds `(v, ω)`.
    pub action_low: [f64; 2],
    /// Upper action bounds `(v, ω)`.
    pub action_high: [f64; 2],
}

impl Default for PursuitConfig {
    /// The defaults of the Python `PursuitConfig` and the action bounds `±2`.
    fn default() -> Self {
        Self {
            v_max: 1.5,
            v_min: 0.3,
            lookahead_min: 0.5,
            lookahead_max: 1.5,
            lookahead_time: 0.5,
            max_lateral_accel: 1.0,
            curvature_horizon: 2.0,
            slope_horizon: 2.0,
            slope_slowdown: 0.6,
            tilt_ref_deg: 25.0,
            tilt_slowdown: 0.6,
            crest_horizon: 1.5,
            crest_ref_deg: 20.0,
            crest_slowdown: 0.75,
            goal_decel: 0.4,
            turn_in_place_deg: 70.0,
            turn_gain: 2.0,
            omega_max: 1.8,
            dv_max: 0.5,
            dw_max: 1.0,
            action_low: [-2.0, -2.0],
            action_high: [2.0, 2.0],
        }
    }
}

impl PursuitConfig {
    /// Checks that every number is finite, and the few ranges where Python would raise
    /// instead (`math.sqrt` of a negative, a division by a zero reference).
    pub fn validate(&self) -> Result<(), PursuitError> {
        let named = [
            ("v_max", self.v_max),
            ("v_min", self.v_min),
            ("lookahead_min", self.lookahead_min),
            ("lookahead_max", self.lookahead_max),
            ("lookahead_time", self.lookahead_time),
            ("max_lateral_accel", self.max_lateral_accel),
            ("curvature_horizon", self.curvature_horizon),
            ("slope_horizon", self.slope_horizon),
            ("slope_slowdown", self.slope_slowdown),
            ("tilt_ref_deg", self.tilt_ref_deg),
            ("tilt_slowdown", self.tilt_slowdown),
            ("crest_horizon", self.crest_horizon),
            ("crest_ref_deg", self.crest_ref_deg),
            ("crest_slowdown", self.crest_slowdown),
            ("goal_decel", self.goal_decel),
            ("turn_in_place_deg", self.turn_in_place_deg),
            ("turn_gain", self.turn_gain),
            ("omega_max", self.omega_max),
            ("dv_max", self.dv_max),
            ("dw_max", self.dw_max),
            ("action_low[0]", self.action_low[0]),
            ("action_low[1]", self.action_low[1]),
            ("action_high[0]", self.action_high[0]),
            ("action_high[1]", self.action_high[1]),
        ];
        let bad = |msg: String| Err(PursuitError::Config(msg));
        for (name, value) in named {
            if !value.is_finite() {
                return bad(format!("{name} must be finite, got {value}"));
            }
        }
        for (name, value) in [
            ("max_lateral_accel", self.max_lateral_accel),
            ("goal_decel", self.goal_decel),
        ] {
            if value < 0.0 {
                return bad(format!("{name} must be >= 0, got {value}"));
            }
        }
        for (name, value) in [
            ("tilt_ref_deg", self.tilt_ref_deg),
            ("crest_ref_deg", self.crest_ref_deg),
        ] {
            if value <= 0.0 {
                return bad(format!("{name} must be > 0, got {value}"));
            }
        }
        for i in 0..2 {
            if self.action_low[i] > self.action_high[i] {
                return bad(format!(
                    "action_low[{i}] = {} is above action_high[{i}] = {}",
                    self.action_low[i], self.action_high[i]
                ));
            }
        }
        Ok(())
    }
}

/// The arrays of a [`Track`], as `scppl.expert.pursuit.Track` holds them (N vertices,
/// M legs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackArrays {
    /// (N) world positions `(x, y)` (m).
    pub xy: Vec<[f64; 2]>,
    /// (N) arc length (m), non-decreasing.
    pub s: Vec<f64>,
    /// (N) unsigned path curvature (1/m).
    pub kappa: Vec<f64>,
    /// (N) slope under each vertex over the critical slope.
    pub slope: Vec<f64>,
    /// (N) change of the grade angle at each vertex (rad).
    pub crest: Vec<f64>,
    /// (M) first vertex of each leg.
    pub leg_starts: Vec<usize>,
    /// (M) last vertex of each leg.
    pub leg_ends: Vec<usize>,
    /// (N − 1) segment vectors `xy[i+1] − xy[i]`.
    pub seg: Vec<[f64; 2]>,
    /// (N − 1) squared segment lengths (> 0; 1 where a segment is empty).
    pub seg_len2: Vec<f64>,
}

impl TrackArrays {
    /// The arrays of the polyline `xy` as `Track.build` derives them, with the given leg
    /// ends and zero curvature, slope and crest (the terrain terms are the caller's).
    pub fn from_xy(xy: Vec<[f64; 2]>, leg_ends: Vec<usize>) -> Self {
        let n = xy.len();
        let seg: Vec<[f64; 2]> = xy
            .windows(2)
            .map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1]])
            .collect();
        let mut s = Vec::with_capacity(n);
        if n > 0 {
            s.push(0.0);
        }
        let mut acc = 0.0;
        for d in &seg {
            acc += (d[0] * d[0] + d[1] * d[1]).sqrt();
            s.push(acc);
        }
        let seg_len2 = seg
            .iter()
            .map(|d| {
                let l2 = d[0] * d[0] + d[1] * d[1];
                if l2 > 0.0 {
                    l2
                } else {
                    1.0
                }
            })
            .collect();
        let mut leg_starts = vec![0];
        leg_starts.extend(leg_ends.iter().take(leg_ends.len().saturating_sub(1)));
        leg_starts.truncate(leg_ends.len());
        Self {
            xy,
            s,
            kappa: vec![0.0; n],
            slope: vec![0.0; n],
            crest: vec![0.0; n],
            leg_starts,
            leg_ends,
            seg,
            seg_len2,
        }
    }
}

/// A planned path with what pursuit needs, checked once (see [`TrackArrays`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    x: Vec<f64>,
    y: Vec<f64>,
    s: Vec<f64>,
    kappa: Vec<f64>,
    slope: Vec<f64>,
    crest: Vec<f64>,
    leg_starts: Vec<usize>,
    leg_ends: Vec<usize>,
    seg_x: Vec<f64>,
    seg_y: Vec<f64>,
    seg_len2: Vec<f64>,
}

/// The robot state pursuit reads: planar position, attitude and measured body velocities.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PursuitState {
    /// World x (m).
    pub x: f64,
    /// World y (m).
    pub y: f64,
    /// Heading (rad).
    pub yaw: f64,
    /// Roll (rad).
    pub roll: f64,
    /// Pitch (rad, positive nose down).
    pub pitch: f64,
    /// Measured forward speed (m/s).
    pub v_meas: f64,
    /// Measured yaw rate (rad/s).
    pub w_meas: f64,
}

impl Track {
    /// Checks the arrays: N ≥ 1 vertices, consistent lengths, every value finite, `s`
    /// non-decreasing, `seg_len2 > 0`, leg indices inside the track.
    pub fn new(a: TrackArrays) -> Result<Self, PursuitError> {
        let bad = |msg: String| Err(PursuitError::Track(msg));
        let n = a.xy.len();
        if n == 0 {
            return bad("the track has no vertices".into());
        }
        for (name, len) in [
            ("s", a.s.len()),
            ("kappa", a.kappa.len()),
            ("slope", a.slope.len()),
            ("crest", a.crest.len()),
        ] {
            if len != n {
                return bad(format!("{name} has {len} values for {n} vertices"));
            }
        }
        for (name, len) in [("seg", a.seg.len()), ("seg_len2", a.seg_len2.len())] {
            if len != n - 1 {
                return bad(format!("{name} has {len} values for {} segments", n - 1));
            }
        }
        if a.leg_starts.len() != a.leg_ends.len() {
            return bad(format!(
                "{} leg starts for {} leg ends",
                a.leg_starts.len(),
                a.leg_ends.len()
            ));
        }
        for (name, legs) in [("leg_starts", &a.leg_starts), ("leg_ends", &a.leg_ends)] {
            if let Some(&i) = legs.iter().find(|&&i| i >= n) {
                return bad(format!("{name} holds {i}, outside the {n} vertices"));
            }
        }
        finite("xy", a.xy.iter().flatten())?;
        finite("s", &a.s)?;
        finite("kappa", &a.kappa)?;
        finite("slope", &a.slope)?;
        finite("crest", &a.crest)?;
        finite("seg", a.seg.iter().flatten())?;
        finite("seg_len2", &a.seg_len2)?;
        if let Some(i) = (1..n).find(|&i| a.s[i] < a.s[i - 1]) {
            return bad(format!("s decreases at vertex {i}"));
        }
        if let Some(v) = a.seg_len2.iter().find(|&&v| v <= 0.0) {
            return bad(format!("seg_len2 holds {v}; it must be > 0"));
        }
        Ok(Self {
            x: a.xy.iter().map(|p| p[0]).collect(),
            y: a.xy.iter().map(|p| p[1]).collect(),
            s: a.s,
            kappa: a.kappa,
            slope: a.slope,
            crest: a.crest,
            leg_starts: a.leg_starts,
            leg_ends: a.leg_ends,
            seg_x: a.seg.iter().map(|d| d[0]).collect(),
            seg_y: a.seg.iter().map(|d| d[1]).collect(),
            seg_len2: a.seg_len2,
        })
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.s.len()
    }

    /// Always false: a track has at least one vertex.
    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }

    /// Number of legs.
    pub fn n_legs(&self) -> usize {
        self.leg_ends.len()
    }

    /// Arc length at the last vertex of leg `leg`, `None` past the last leg.
    pub fn leg_end_s(&self, leg: usize) -> Option<f64> {
        self.leg_ends.get(leg).map(|&i| self.s[i])
    }

    /// `(x, y)` at arc length `s`: `np.interp(s, track.s, track.xy[:, k])`.
    pub fn point_at(&self, s: f64) -> (f64, f64) {
        (interp(s, &self.s, &self.x), interp(s, &self.s, &self.y))
    }

    /// Nearest point to `(x, y)` on leg `leg`: `(arc length, distance)`, as Python's
    /// `project`; `None` past the last leg.
    pub fn project(&self, leg: usize, x: f64, y: f64) -> Option<(f64, f64)> {
        let (lo, hi) = (*self.leg_starts.get(leg)?, self.leg_ends[leg]);
        if hi <= lo {
            let (dx, dy) = (x - self.x[lo], y - self.y[lo]);
            return Some((self.s[lo], (dx * dx + dy * dy).sqrt()));
        }
        // np.argmin over d2: the first minimum, or the first NaN.
        let (mut best, mut best_d2, mut best_t) = (lo, f64::NAN, 0.0);
        for i in lo..hi {
            let (apx, apy) = (x - self.x[i], y - self.y[i]);
            let (abx, aby) = (self.seg_x[i], self.seg_y[i]);
            let t = clip((apx * abx + apy * aby) / self.seg_len2[i], 0.0, 1.0);
            let (ex, ey) = (apx - t * abx, apy - t * aby);
            let d2 = ex * ex + ey * ey;
            // numpy's `!(d2 >= best)`: `best` is never NaN here
            if i == lo || d2 < best_d2 || d2.is_nan() {
                (best, best_d2, best_t) = (i, d2, t);
                if d2.is_nan() {
                    break;
                }
            }
        }
        let ds = best_t * (self.s[best + 1] - self.s[best]);
        Some((self.s[best] + ds, best_d2.sqrt()))
    }

    /// The lookahead point of leg `leg` for a robot at arc length `s_p` moving at
    /// `v_meas`: `L = min(L_min + t_L·|v|, L_max)` along the leg, clamped at its end.
    /// `None` past the last leg.
    pub fn lookahead(
        &self,
        leg: usize,
        s_p: f64,
        v_meas: f64,
        cfg: &PursuitConfig,
    ) -> Option<(f64, f64)> {
        let s_end = self.leg_end_s(leg)?;
        let look = py_min(
            cfg.lookahead_min + cfg.lookahead_time * v_meas.abs(),
            cfg.lookahead_max,
        );
        Some(self.point_at(py_min(s_p + look, s_end)))
    }

    /// Heading error `α` (rad) from `yaw` at `(x, y)` to the lookahead point of leg `leg`,
    /// and the world offset `(dx, dy)` to that point: as the field expert's `act` computes
    /// them. `None` past the last leg.
    #[allow(clippy::too_many_arguments)]
    pub fn aim(
        &self,
        leg: usize,
        s_p: f64,
        x: f64,
        y: f64,
        yaw: f64,
        v_meas: f64,
        cfg: &PursuitConfig,
    ) -> Option<(f64, f64, f64)> {
        let (tx, ty) = self.lookahead(leg, s_p, v_meas, cfg)?;
        let (dx, dy) = (tx - x, ty - y);
        let (c, sn) = (yaw.cos(), yaw.sin());
        Some(((-sn * dx + c * dy).atan2(c * dx + sn * dy), dx, dy))
    }
}

/// `Err` naming `name` where a value of `values` is not finite.
fn finite<'a>(name: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<(), PursuitError> {
    match values.into_iter().find(|v| !v.is_finite()) {
        Some(v) => Err(PursuitError::Track(format!(
            "{name} holds the non-finite value {v}"
        ))),
        None => Ok(()),
    }
}

/// `(v, ω)` that follows leg `leg` of `track`: Python's `pursuit_action` (see its
/// docstring for the law), `[0, 0]` past the last leg. `s_p` is the caller's own
/// [`Track::project`] of the robot onto that leg, if it has one; it changes no result.
pub fn pursuit_action(
    track: &Track,
    st: &PursuitState,
    leg: usize,
    cfg: &PursuitConfig,
    s_p: Option<f64>,
) -> [f64; 2] {
    let n_legs = track.n_legs();
    if leg >= n_legs {
        return [0.0, 0.0];
    }
    let s_p = match s_p {
        Some(s) => s,
        None => track.project(leg, st.x, st.y).map_or(f64::NAN, |p| p.0),
    };
    let s_end = track.s[track.leg_ends[leg]];
    let look = py_min(
        cfg.lookahead_min + cfg.lookahead_time * st.v_meas.abs(),
        cfg.lookahead_max,
    );
    let (tx, ty) = track.point_at(py_min(s_p + look, s_end));
    let (dx, dy) = (tx - st.x, ty - st.y);
    let (c, sn) = (st.yaw.cos(), st.yaw.sin());
    let (xr, yr) = (c * dx + sn * dy, -sn * dx + c * dy);
    let d2 = xr * xr + yr * yr;
    if d2 < 1e-8 {
        return limit(0.0, 0.0, st.v_meas, st.w_meas, cfg);
    }
    let alpha = yr.atan2(xr);
    let kappa = 2.0 * yr / d2;
    if alpha.abs() > radians(cfg.turn_in_place_deg) {
        let w = py_min(cfg.omega_max, cfg.turn_gain * alpha.abs()).copysign(alpha);
        return limit(0.0, w, st.v_meas, st.w_meas, cfg);
    }

    let mut v = cfg.v_max;
    let ak = kappa.abs();
    if ak > 1e-9 {
        v = py_min(
            py_min(v, (cfg.max_lateral_accel / ak).sqrt()),
            cfg.omega_max / ak,
        );
    }
    let i0 = searchsorted(&track.s, s_p);
    let i_k = searchsorted(&track.s, s_p + cfg.curvature_horizon);
    let i_s = searchsorted(&track.s, s_p + cfg.slope_horizon);
    let i_c = searchsorted(&track.s, s_p + cfg.crest_horizon);
    let kp = window_max(&track.kappa, i0, i_k);
    if kp > 1e-9 {
        v = py_min(v, (cfg.max_lateral_accel / kp).sqrt());
    }
    let slope = window_max(&track.slope, i0, i_s);
    v = py_min(
        v,
        cfg.v_max * (1.0 - cfg.slope_slowdown * py_min(slope, 1.0)),
    );
    let crest = window_max(&track.crest, i0, i_c);
    v = py_min(
        v,
        cfg.v_max * (1.0 - cfg.crest_slowdown * crest / radians(cfg.crest_ref_deg)),
    );
    let tilt = py_max(st.roll.abs(), -st.pitch); // roll, nose-up pitch
    let t_ref = radians(cfg.tilt_ref_deg);
    v = py_min(
        v,
        cfg.v_max * py_max(0.0, 1.0 - cfg.tilt_slowdown * py_min(tilt / t_ref, 1.0)),
    );
    v = py_min(v, cfg.v_max * alpha.cos());
    if leg == n_legs - 1 {
        v = py_min(
            v,
            cfg.v_min + (2.0 * cfg.goal_decel * py_max(s_end - s_p, 0.0)).sqrt(),
        );
    }
    v = py_max(v, cfg.v_min);
    limit(v, v * kappa, st.v_meas, st.w_meas, cfg)
}

/// Rate limits around the measured velocities, then the yaw-rate and action bounds:
/// Python's `_limit` (in f64; the caller rounds to float32).
pub fn limit(v: f64, w: f64, v_meas: f64, w_meas: f64, cfg: &PursuitConfig) -> [f64; 2] {
    // Sliding backwards (v_meas < 0) must not forbid a forward command.
    let v = py_min(
        py_max(v, v_meas - cfg.dv_max),
        py_max(v_meas, 0.0) + cfg.dv_max,
    );
    let w = py_min(py_max(w, w_meas - cfg.dw_max), w_meas + cfg.dw_max);
    let w = py_min(py_max(w, -cfg.omega_max), cfg.omega_max);
    let v = py_min(py_max(v, cfg.action_low[0]), cfg.action_high[0]);
    let w = py_min(py_max(w, cfg.action_low[1]), cfg.action_high[1]);
    [v, w]
}

/// `np.interp(x, xp, fp)` for one `x` (numpy's `arr_interp`); `xp` non-decreasing,
/// `xp.len() == fp.len() ≥ 1`.
pub fn interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    let n = xp.len();
    if n == 1 {
        return fp[0];
    }
    if x.is_nan() {
        return x;
    }
    if x > xp[n - 1] {
        return fp[n - 1];
    }
    if x < xp[0] {
        return fp[0];
    }
    // the last j with xp[j] <= x (>= 0: xp[0] <= x)
    let j = xp.partition_point(|&v| v <= x) - 1;
    if j == n - 1 || xp[j] == x {
        return fp[j];
    }
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    let mut r = slope * (x - xp[j]) + fp[j];
    if r.is_nan() {
        r = slope * (x - xp[j + 1]) + fp[j + 1];
        if r.is_nan() && fp[j] == fp[j + 1] {
            r = fp[j];
        }
    }
    r
}

/// `np.searchsorted(a, v)` (side left): the first index with `a[i] >= v`; a NaN `v` sorts
/// after every number.
pub fn searchsorted(a: &[f64], v: f64) -> usize {
    if v.is_nan() {
        return a.len();
    }
    a.partition_point(|&x| x < v)
}

/// Max of `values[i0 : max(i1, i0 + 1)]`, `i0` clamped to the last element (Python's
/// `_window_max`; NaN propagates, as numpy's `max`). `values` non-empty.
pub fn window_max(values: &[f64], i0: usize, i1: usize) -> f64 {
    let i0 = i0.min(values.len() - 1);
    let end = i1.max(i0 + 1).min(values.len());
    let mut m = values[i0];
    for &v in &values[i0 + 1..end] {
        if m.is_nan() {
            break;
        }
        if v > m || v.is_nan() {
            m = v;
        }
    }
    m
}

/// Python's `min(a, b)`: `b` only where `b < a`.
#[inline]
pub fn py_min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// Python's `max(a, b)`: `b` only where `b > a`.
#[inline]
pub fn py_max(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// `np.clip(t, lo, hi)` for one value: NaN stays NaN.
#[inline]
fn clip(t: f64, lo: f64, hi: f64) -> f64 {
    if t.is_nan() {
        return t;
    }
    let t = if t > lo { t } else { lo };
    if t < hi {
        t
    } else {
        hi
    }
}

/// `math.radians(deg)`: `deg · (π / 180)`.
#[inline]
fn radians(deg: f64) -> f64 {
    deg * (PI / 180.0)
}

#[cfg(test)]
#[path = "pursuit_tests.rs"]
mod tests;
