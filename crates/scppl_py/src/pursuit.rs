//! `PursuitTrack`: the pure pursuit of the `planning` crate (`pursuit.rs` there) over one
//! track's numpy arrays and one pursuit config, converted and checked once; its methods
//! take and return plain floats, so a call converts no array.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use planning::{
    limit, pursuit_action, PursuitConfig, PursuitError, PursuitState, Track, TrackArrays,
};
use pyo3::prelude::*;

use crate::errors::{guard, raise, Kind};

/// A `scppl.expert.pursuit.Track` and a `PursuitConfig`, in Rust; see `scppl._native.pyi`.
#[pyclass(name = "PursuitTrack", module = "scppl._native", frozen)]
pub struct PyPursuitTrack {
    track: Track,
    cfg: PursuitConfig,
}

fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

fn pairs(what: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 2]>> {
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(raise(
            Kind::Config,
            format!("{what} must have shape (N, 2), got {:?}", v.dim()),
        ));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

fn indices(what: &str, a: &PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
    a.as_array()
        .iter()
        .map(|&i| {
            usize::try_from(i)
                .map_err(|_| raise(Kind::Config, format!("{what} holds the negative index {i}")))
        })
        .collect()
}

fn to_config(cfg: &Bound<'_, PyAny>, low: (f64, f64), high: (f64, f64)) -> PyResult<PursuitConfig> {
    let get = |name: &str| -> PyResult<f64> { cfg.getattr(name)?.extract::<f64>() };
    let c = PursuitConfig {
        v_max: get("v_max")?,
        v_min: get("v_min")?,
        lookahead_min: get("lookahead_min")?,
        lookahead_max: get("lookahead_max")?,
        lookahead_time: get("lookahead_time")?,
        max_lateral_accel: get("max_lateral_accel")?,
        curvature_horizon: get("curvature_horizon")?,
        slope_horizon: get("slope_horizon")?,
        slope_slowdown: get("slope_slowdown")?,
        tilt_ref_deg: get("tilt_ref_deg")?,
        tilt_slowdown: get("tilt_slowdown")?,
        crest_horizon: get("crest_horizon")?,
        crest_ref_deg: get("crest_ref_deg")?,
        crest_slowdown: get("crest_slowdown")?,
        goal_decel: get("goal_decel")?,
        turn_in_place_deg: get("turn_in_place_deg")?,
        turn_gain: get("turn_gain")?,
        omega_max: get("omega_max")?,
        dv_max: get("dv_max")?,
        dw_max: get("dw_max")?,
        action_low: [low.0, low.1],
        action_high: [high.0, high.1],
    };
    c.validate()
        .map_err(|e| raise(Kind::Config, e.to_string()))?;
    Ok(c)
}

impl PyPursuitTrack {
    fn leg(&self, leg: i64) -> PyResult<usize> {
        usize::try_from(leg)
            .ok()
            .filter(|&l| l < self.track.n_legs())
            .ok_or_else(|| {
                raise(
                    Kind::Config,
                    format!("leg {leg} is outside the {} legs", self.track.n_legs()),
                )
            })
    }
}

#[pymethods]
impl PyPursuitTrack {
    /// The track's arrays as `Track` holds them (float64; int64 leg indices) and any object
    /// with `PursuitConfig`'s attributes; everything is checked here, once.
    #[new]
    #[pyo3(signature = (xy, s, kappa, slope, crest, leg_starts, leg_ends, seg, seg_len2,
        config, action_low, action_high))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        xy: PyReadonlyArray2<'_, f64>,
        s: PyReadonlyArray1<'_, f64>,
        kappa: PyReadonlyArray1<'_, f64>,
        slope: PyReadonlyArray1<'_, f64>,
        crest: PyReadonlyArray1<'_, f64>,
        leg_starts: PyReadonlyArray1<'_, i64>,
        leg_ends: PyReadonlyArray1<'_, i64>,
        seg: PyReadonlyArray2<'_, f64>,
        seg_len2: PyReadonlyArray1<'_, f64>,
        config: &Bound<'_, PyAny>,
        action_low: (f64, f64),
        action_high: (f64, f64),
    ) -> PyResult<Self> {
        let arrays = TrackArrays {
            xy: pairs("xy", &xy)?,
            s: vec1(&s),
            kappa: vec1(&kappa),
            slope: vec1(&slope),
            crest: vec1(&crest),
            leg_starts: indices("leg_starts", &leg_starts)?,
            leg_ends: indices("leg_ends", &leg_ends)?,
            seg: pairs("seg", &seg)?,
            seg_len2: vec1(&seg_len2),
        };
        let cfg = to_config(config, action_low, action_high)?;
        let track = guard(|| Track::new(arrays))?;
        Ok(Self { track, cfg })
    }

    /// Number of legs.
    #[getter]
    fn n_legs(&self) -> usize {
        self.track.n_legs()
    }

    /// `(s, distance)` of the nearest point to `(x, y)` on leg `leg`.
    fn project(&self, leg: i64, x: f64, y: f64) -> PyResult<(f64, f64)> {
        let leg = self.leg(leg)?;
        guard(|| {
            Ok::<_, PursuitError>(
                self.track
                    .project(leg, x, y)
                    .unwrap_or((f64::NAN, f64::NAN)),
            )
        })
    }

    /// `(x, y)` at arc length `s`.
    fn point_at(&self, s: f64) -> PyResult<(f64, f64)> {
        guard(|| Ok::<_, PursuitError>(self.track.point_at(s)))
    }

    /// `(α, dx, dy)`: heading error from `yaw` at `(x, y)` to the lookahead point of leg
    /// `leg` for arc length `s_p` and speed `v_meas`, and the offset to that point.
    #[allow(clippy::too_many_arguments)]
    fn aim(
        &self,
        leg: i64,
        s_p: f64,
        x: f64,
        y: f64,
        yaw: f64,
        v_meas: f64,
    ) -> PyResult<(f64, f64, f64)> {
        let leg = self.leg(leg)?;
        guard(|| {
            Ok::<_, PursuitError>(
                self.track
                    .aim(leg, s_p, x, y, yaw, v_meas, &self.cfg)
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN)),
            )
        })
    }

    /// `(v, ω)` of `pursuit_action` on leg `leg` (`(0, 0)` outside the legs), in float64.
    #[pyo3(signature = (x, y, yaw, roll, pitch, v_meas, w_meas, leg, s_p=None))]
    #[allow(clippy::too_many_arguments)]
    fn act(
        &self,
        x: f64,
        y: f64,
        yaw: f64,
        roll: f64,
        pitch: f64,
        v_meas: f64,
        w_meas: f64,
        leg: i64,
        s_p: Option<f64>,
    ) -> PyResult<(f64, f64)> {
        let Ok(leg) = usize::try_from(leg) else {
            return Ok((0.0, 0.0));
        };
        let st = PursuitState {
            x,
            y,
            yaw,
            roll,
            pitch,
            v_meas,
            w_meas,
        };
        guard(|| {
            let [v, w] = pursuit_action(&self.track, &st, leg, &self.cfg, s_p);
            Ok::<_, PursuitError>((v, w))
        })
    }

    /// `(v, ω)` of `_limit`: rate limits around the measured velocities, then the bounds.
    fn limit(&self, v: f64, w: f64, v_meas: f64, w_meas: f64) -> (f64, f64) {
        let [v, w] = limit(v, w, v_meas, w_meas, &self.cfg);
        (v, w)
    }

    fn __len__(&self) -> usize {
        self.track.len()
    }
}
