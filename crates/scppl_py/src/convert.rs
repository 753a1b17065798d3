//! Python objects ↔ Rust values: actions in, observations, states and infos out.
//! Observation buffers move into numpy without a copy.
//!
//! An action is converted here (an array-like of floating-point numbers of the right
//! shape) and its values are checked once, by the core (`terrain_sim::Action`).

use numpy::ndarray::ArrayD;
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use terrain_sim::{Event, Observation, RobotState, Sim};
use vec_sim::{BatchInfo, BatchObservation};

use crate::errors::{raise, Kind};

/// `v` handed to numpy (not copied) as an array of `shape`: one array object, where
/// reshaping a flat one would make two.
pub fn shaped<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let len = v.len();
    ArrayD::from_shape_vec(shape, v)
        .map(|a| a.into_pyarray(py))
        .map_err(|_| {
            raise(
                Kind::Simulation,
                format!("a buffer of {len} values does not fit shape {shape:?}"),
            )
        })
}

/// An observation as `{"camera": uint8 (3, H, W), "lidar": float32 (rays,), "imu": float32 (6,),
/// "goal": float32 (2,), "proprio": float32 (4,)}`; the camera and LiDAR vectors are handed
/// to numpy, not copied.
pub fn observation<'py>(
    py: Python<'py>,
    obs: Observation,
    height: usize,
    width: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("camera", shaped(py, obs.camera, &[3, height, width])?)?;
    d.set_item("lidar", obs.lidar.into_pyarray(py))?;
    d.set_item("imu", obs.imu.to_vec().into_pyarray(py))?;
    d.set_item("goal", obs.goal.to_vec().into_pyarray(py))?;
    d.set_item("proprio", obs.proprio.to_vec().into_pyarray(py))?;
    Ok(d)
}

/// The robot state as a dict of small numpy arrays (scppl.RobotState is built from it).
pub fn state<'py>(py: Python<'py>, s: &RobotState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("position", s.position.to_vec().into_pyarray(py))?;
    d.set_item("quaternion", s.quaternion.to_vec().into_pyarray(py))?;
    d.set_item("rpy", s.rpy.to_vec().into_pyarray(py))?;
    d.set_item("lin_vel_body", s.lin_vel_body.to_vec().into_pyarray(py))?;
    d.set_item("ang_vel_body", s.ang_vel_body.to_vec().into_pyarray(py))?;
    d.set_item("wheel_speeds", s.wheel_speeds.to_vec().into_pyarray(py))?;
    d.set_item("wheels_in_contact", s.wheels_in_contact.to_vec())?;
    d.set_item("step", s.step)?;
    d.set_item("time", s.time)?;
    Ok(d)
}

/// The step's `info` dict: event, pose (x, y, z, roll, pitch, yaw), twist (body linear and
/// angular velocity), waypoint index, route completion and step count.
pub fn info<'py>(py: Python<'py>, sim: &Sim, event: Event) -> PyResult<Bound<'py, PyDict>> {
    let s = sim.state();
    let pose: Vec<f32> = s.position.iter().chain(&s.rpy).copied().collect();
    let twist: Vec<f32> = s
        .lin_vel_body
        .iter()
        .chain(&s.ang_vel_body)
        .copied()
        .collect();
    let d = PyDict::new(py);
    d.set_item("event", event.as_str())?;
    d.set_item("pose", pose.into_pyarray(py))?;
    d.set_item("twist", twist.into_pyarray(py))?;
    d.set_item("waypoint_index", sim.waypoint_index())?;
    d.set_item("route_completion", sim.route_completion())?;
    d.set_item("step", s.step)?;
    Ok(d)
}

/// An `action` argument as `(v, omega)`: any array-like of two floating-point numbers
/// (a float32 array, strided or not, converts without numpy's help). Integer, boolean,
/// string or object actions are rejected: an integer action is almost always a bug, such
/// as a discrete-action agent. The values are the core's to check.
pub fn action(action: &Bound<'_, PyAny>) -> PyResult<[f32; 2]> {
    let arr: PyReadonlyArray1<'_, f32> = match action.extract() {
        Ok(arr) => arr,
        Err(_) => float_array(action, "action", "(2,) = (v, omega)", 1)?.extract()?,
    };
    // A view, so strided arrays (a column of a batch, `a[::2]`) read as they are.
    let a = arr.as_array();
    if a.len() != 2 {
        return Err(shape_error("action", "(2,) = (v, omega)", &[a.len()]));
    }
    Ok([a[0], a[1]])
}

/// An `actions` argument of a batch of `n` as rows `(v, omega)`, under the rules of
/// [`action`]; the batch checks the number of rows and the values.
pub fn actions(actions: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<[f32; 2]>> {
    let expected = format!("({n}, 2)");
    let arr: PyReadonlyArray2<'_, f32> = match actions.extract() {
        Ok(arr) => arr,
        Err(_) => float_array(actions, "actions", &expected, 2)?.extract()?,
    };
    let view = arr.as_array();
    let (rows, cols) = view.dim();
    if cols != 2 {
        return Err(shape_error("actions", &expected, &[rows, cols]));
    }
    Ok(view.outer_iter().map(|r| [r[0], r[1]]).collect())
}

/// `obj` as a float32 numpy array of `ndim` dimensions, or `ActionError` when it is not
/// an array-like of floating-point numbers of that many (`what` and `expected` name the
/// argument and its shape in the message).
fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    expected: &str,
    ndim: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let shown = || obj.repr().map_or_else(|_| "?".into(), |r| r.to_string());
    let raw = obj
        .py()
        .import("numpy")?
        .call_method1("asarray", (obj,))
        .map_err(|_| {
            raise(
                Kind::Action,
                format!("{what} must be an array-like of numbers, got {}", shown()),
            )
        })?;
    let dtype = raw.getattr("dtype")?;
    if dtype.getattr("kind")?.extract::<String>()? != "f" {
        return Err(raise(
            Kind::Action,
            format!(
                "{what} must be floating point (float32 preferred), got dtype {dtype}: {}",
                shown()
            ),
        ));
    }
    let shape: Vec<usize> = raw.getattr("shape")?.extract()?;
    if shape.len() != ndim {
        return Err(shape_error(what, expected, &shape));
    }
    raw.call_method1("astype", ("float32",))
}

fn shape_error(what: &str, expected: &str, got: &[usize]) -> PyErr {
    let got = match got {
        [one] => format!("({one},)"),
        dims => format!(
            "({})",
            dims.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    raise(
        Kind::Action,
        format!("{what} must have shape {expected}, got shape {got}"),
    )
}

/// A batch's observations as `{"camera": uint8 (n, 3, H, W), "lidar": float32 (n, rays),
/// "imu": float32 (n, 6), "goal": float32 (n, 2), "proprio": float32 (n, 4)}`, handed to
/// numpy, not copied.
pub fn batch_observation<'py>(
    py: Python<'py>,
    b: BatchObservation,
) -> PyResult<Bound<'py, PyDict>> {
    let (n, h, w, rays) = (b.n, b.height, b.width, b.rays);
    let d = PyDict::new(py);
    d.set_item("camera", shaped(py, b.camera, &[n, 3, h, w])?)?;
    d.set_item("lidar", shaped(py, b.lidar, &[n, rays])?)?;
    d.set_item("imu", shaped(py, b.imu, &[n, 6])?)?;
    d.set_item("goal", shaped(py, b.goal, &[n, 2])?)?;
    d.set_item("proprio", shaped(py, b.proprio, &[n, 4])?)?;
    Ok(d)
}

/// A batch's info: pose (n, 6), twist (n, 6), waypoint_index (n,) int64,
/// route_completion (n,) float32.
pub fn batch_info(py: Python<'_>, info: BatchInfo) -> PyResult<Bound<'_, PyDict>> {
    let n = info.waypoint_index.len();
    let index: Vec<i64> = info.waypoint_index.iter().map(|&i| i as i64).collect();
    let d = PyDict::new(py);
    d.set_item("pose", shaped(py, info.pose, &[n, 6])?)?;
    d.set_item("twist", shaped(py, info.twist, &[n, 6])?)?;
    d.set_item("waypoint_index", index.into_pyarray(py))?;
    d.set_item("route_completion", info.route_completion.into_pyarray(py))?;
    Ok(d)
}
