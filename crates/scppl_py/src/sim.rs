//! `Sim`: one simulation (world + sensors + route) driven from Python.

use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use terrain_sim::{Event, Sim, SimConfig, SimError, SimSnapshot};

use crate::convert;
use crate::errors::{guard, raise, Kind};
use crate::terrain::PyTerrain;

/// A snapshot of a `Sim`: physics, detectors and route progress. Restores only into the
/// simulation it came from (or one built identically).
#[pyclass(name = "SimSnapshot", module = "scppl._native", frozen)]
pub struct PySimSnapshot {
    pub(crate) inner: SimSnapshot,
}

#[pymethods]
impl PySimSnapshot {
    /// Control step at which the snapshot was taken.
    #[getter]
    fn step(&self) -> u64 {
        self.inner.step()
    }
}

/// One Jackal on one terrain with a route; see `scppl._native.pyi` for the full API.
#[pyclass(name = "Sim", module = "scppl._native")]
pub struct PySim {
    pub(crate) inner: Sim,
}

/// Parses an action argument: anything array-like of two finite float32 values.
pub fn parse_action(action: &Bound<'_, PyAny>) -> PyResult<[f32; 2]> {
    let arr: PyReadonlyArray1<'_, f32> = action
        .extract()
        .or_else(|_| {
            let np = action.py().import("numpy")?;
            np.call_method1("asarray", (action, "float32"))?
                .call_method1("reshape", (-1,))?
                .extract()
        })
        .map_err(|_| {
            raise(
                Kind::Action,
                "action must be an array-like of 2 numbers (v, omega)",
            )
        })?;
    // A view, so strided arrays (a column of a batch, `a[::2]`) read as they are.
    let a = arr.as_array();
    if a.len() != 2 {
        return Err(raise(
            Kind::Action,
            format!(
                "action must have shape (2,) = (v, omega), got {} values",
                a.len()
            ),
        ));
    }
    Ok([a[0], a[1]])
}

/// Builds the simulator config from keyword arguments (validated in Rust).
#[allow(clippy::too_many_arguments)]
pub fn sim_config(
    friction: f32,
    imu_noise: f32,
    lidar_noise: f32,
    sensor_seed: u64,
    reach_radius: f32,
    max_steps: u64,
    camera_height: usize,
    camera_width: usize,
) -> SimConfig {
    let mut cfg = SimConfig::default();
    cfg.world.friction = friction;
    cfg.imu_noise = imu_noise;
    cfg.lidar.noise_std = lidar_noise;
    cfg.sensor_seed = sensor_seed;
    cfg.reach_radius = reach_radius;
    cfg.max_steps = max_steps;
    cfg.camera.height = camera_height;
    cfg.camera.width = camera_width;
    cfg
}

impl PySim {
    fn observe_dict<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let obs = py.detach(|| guard(|| self.inner.observe()))?;
        self.obs_to_py(py, obs)
    }

    fn obs_to_py<'py>(
        &self,
        py: Python<'py>,
        obs: terrain_sim::Observation,
    ) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.inner.config().camera;
        convert::observation(py, obs, c.height, c.width)
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (terrain, start_pose, goalpoints, *, friction=0.5, imu_noise=0.005,
        lidar_noise=0.0, sensor_seed=0, reach_radius=1.0, max_steps=2000, camera_height=64,
        camera_width=64))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        terrain: &PyTerrain,
        start_pose: (f32, f32, f32),
        goalpoints: Vec<(f32, f32)>,
        friction: f32,
        imu_noise: f32,
        lidar_noise: f32,
        sensor_seed: u64,
        reach_radius: f32,
        max_steps: u64,
        camera_height: usize,
        camera_width: usize,
    ) -> PyResult<Self> {
        let cfg = sim_config(
            friction,
            imu_noise,
            lidar_noise,
            sensor_seed,
            reach_radius,
            max_steps,
            camera_height,
            camera_width,
        );
        let goals = goalpoints.into_iter().map(|(x, y)| [x, y]).collect();
        let start = [start_pose.0, start_pose.1, start_pose.2];
        let terrain = terrain.inner.clone();
        let inner = py.detach(|| guard(|| Sim::new(terrain, start, goals, cfg)))?;
        Ok(Self { inner })
    }

    /// Advances one 0.1 s control step; returns the event name.
    fn step(&mut self, py: Python<'_>, action: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        let a = parse_action(action)?;
        Ok(py.detach(|| guard(|| self.inner.step(a)))?.as_str())
    }

    /// Steps and observes in one call: `(obs, info)` with the `info` dict of `info()`.
    fn step_observe<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let a = parse_action(action)?;
        let (event, obs) = py.detach(|| {
            guard(|| {
                let e = self.inner.step(a)?;
                Ok::<_, SimError>((e, self.inner.observe()?))
            })
        })?;
        Ok((
            self.obs_to_py(py, obs)?,
            convert::info(py, &self.inner, event)?,
        ))
    }

    /// The `info` dict of the last step: event, pose (6,), twist (6,), waypoint_index,
    /// route_completion, step.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::info(py, &self.inner, self.inner.last_event())
    }

    /// The current observation (a pure function of the state: observing twice is identical).
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.observe_dict(py)
    }

    /// The privileged robot state as a dict of numpy arrays.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::state(py, &self.inner.state())
    }

    /// `horizon` steps ahead holding `action`: a list of `(obs, state, event, waypoint_index)`;
    /// the simulation is unchanged afterwards.
    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        horizon: usize,
    ) -> PyResult<Bound<'py, PyList>> {
        let a = parse_action(action)?;
        if !(1..=1000).contains(&horizon) {
            return Err(raise(
                Kind::Config,
                format!("horizon must be in [1, 1000], got {horizon}"),
            ));
        }
        let start_index = self.inner.waypoint_index();
        let goals = self.inner.goals().len();
        let steps = py.detach(|| guard(|| self.inner.predict(a, horizon)))?;
        let out = PyList::empty(py);
        let mut index = start_index;
        for (obs, state, event) in steps {
            if matches!(event, Event::Waypoint | Event::Success) {
                index = (index + 1).min(goals);
            }
            let item = (
                self.obs_to_py(py, obs)?,
                convert::state(py, &state)?,
                event.as_str(),
                index,
            );
            out.append(item)?;
        }
        Ok(out)
    }

    /// Captures the whole mutable state.
    fn snapshot(&self) -> PySimSnapshot {
        PySimSnapshot {
            inner: self.inner.snapshot(),
        }
    }

    /// Returns to a snapshot of this simulation.
    fn restore(&mut self, snapshot: &PySimSnapshot) -> PyResult<()> {
        if snapshot.inner.step() > self.inner.config().max_steps {
            return Err(raise(
                Kind::Config,
                "snapshot does not belong to this simulation",
            ));
        }
        self.inner.restore(&snapshot.inner);
        Ok(())
    }

    /// Index of the goalpoint being driven to (= goalpoints reached so far).
    #[getter]
    fn waypoint_index(&self) -> usize {
        self.inner.waypoint_index()
    }

    /// Fraction of goalpoints reached.
    #[getter]
    fn route_completion(&self) -> f32 {
        self.inner.route_completion()
    }

    /// (distance m, heading rad) to the current goalpoint.
    fn goal_vector(&self) -> (f32, f32) {
        let g = self.inner.goal_vector();
        (g[0], g[1])
    }

    /// World poses of the four wheels as (x, y, z, qx, qy, qz, qw) tuples (for rendering).
    fn wheel_poses(&self) -> Vec<[f32; 7]> {
        self.inner
            .world()
            .wheel_poses()
            .iter()
            .map(|p| {
                let (t, q) = (p.translation, p.rotation);
                [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
            })
            .collect()
    }
}
