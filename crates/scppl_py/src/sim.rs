//! `Sim`: one simulation (world + sensors + route) driven from Python.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use terrain_sim::{Event, Sim, SimError, SimSnapshot};

use crate::config::PySimConfig;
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
    #[pyo3(signature = (terrain, start_pose, goalpoints, config=None))]
    fn new(
        py: Python<'_>,
        terrain: &PyTerrain,
        start_pose: (f32, f32, f32),
        goalpoints: Vec<(f32, f32)>,
        config: Option<&PySimConfig>,
    ) -> PyResult<Self> {
        let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
        let goals = goalpoints.into_iter().map(|(x, y)| [x, y]).collect();
        let start = [start_pose.0, start_pose.1, start_pose.2];
        let terrain = terrain.inner.clone();
        let inner = py.detach(|| guard(|| Sim::new(terrain, start, goals, cfg)))?;
        Ok(Self { inner })
    }

    /// Advances one 0.1 s control step; returns the event name.
    fn step(&mut self, py: Python<'_>, action: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        let a = convert::action(action)?;
        Ok(py.detach(|| guard(|| self.inner.step(a)))?.as_str())
    }

    /// Steps and observes in one call: `(obs, info)` with the `info` dict of `info()`.
    fn step_observe<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let a = convert::action(action)?;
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
        let a = convert::action(action)?;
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
