//! Rust values → Python objects. Observation buffers move into numpy without a copy.

use numpy::ndarray::ArrayD;
use numpy::{IntoPyArray, PyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use terrain_sim::{Event, Observation, RobotState, Sim};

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
/// "goal": float32 (2,)}`; the camera and LiDAR vectors are handed to numpy, not copied.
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
