//! `VecSim`: the batch of `vec_sim::VecSim` as Python sees it. Only conversions live
//! here: actions in, the batched buffers out as numpy arrays (not copied).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use terrain_sim::Event;

use crate::config::PySimConfig;
use crate::convert;
use crate::errors::{batch_to_py, guard};
use crate::sim::PySimSnapshot;
use crate::terrain::PyTerrain;

/// What `VecSim.step` returns: observations, rewards, terminated, truncated, infos.
type StepResult<'py> = (
    Bound<'py, PyDict>,
    Bound<'py, numpy::PyArray1<f32>>,
    Bound<'py, numpy::PyArray1<bool>>,
    Bound<'py, numpy::PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// A batch of independent simulations with identical sensor settings.
#[pyclass(name = "VecSim", module = "scppl._native")]
pub struct PyVecSim {
    inner: ::vec_sim::VecSim,
}

#[pymethods]
impl PyVecSim {
    #[new]
    #[pyo3(signature = (n, config=None, *, spin_us=200, threads=0))]
    fn new(n: usize, config: Option<&PySimConfig>, spin_us: u64, threads: usize) -> PyResult<Self> {
        let cfg = config.map(|c| c.inner.clone()).unwrap_or_default();
        let mut inner = ::vec_sim::VecSim::new(n, cfg, spin_us).map_err(batch_to_py)?;
        inner.set_threads(threads);
        Ok(Self { inner })
    }

    /// At most this many threads step a batch, the caller included (0: all).
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    /// (Re)builds simulation `i` on `terrain` with a start pose, goalpoints and sensor seed;
    /// it times out after `max_steps` steps (default: the config's).
    #[pyo3(signature = (i, terrain, start_pose, goalpoints, sensor_seed, max_steps=None))]
    #[allow(clippy::too_many_arguments)]
    fn set(
        &mut self,
        py: Python<'_>,
        i: usize,
        terrain: &PyTerrain,
        start_pose: (f32, f32, f32),
        goalpoints: Vec<(f32, f32)>,
        sensor_seed: u64,
        max_steps: Option<u64>,
    ) -> PyResult<()> {
        let goals = goalpoints.into_iter().map(|(x, y)| [x, y]).collect();
        let terrain = terrain.inner.clone();
        let start = [start_pose.0, start_pose.1, start_pose.2];
        py.detach(|| {
            guard(|| {
                self.inner
                    .set(i, terrain, start, goals, sensor_seed, max_steps)
            })
        })
    }

    /// Steps every simulation with `actions` (n, 2) in parallel; returns the batched
    /// observation dict, the rewards (all 0), which episodes terminated (success, rollover,
    /// stuck) and were truncated (timeout) as bool arrays, and the batched infos with their
    /// `event` names (an object array). A simulation whose episode ended at the last step
    /// starts it again instead (its action is ignored, its event reads "running").
    /// Non-finite actions are rejected before any simulation steps. One call does all this,
    /// because Python code run right after a step is slow: the step has just flushed its
    /// caches.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<StepResult<'py>> {
        let acts = convert::actions(actions, self.inner.len())?;
        let (b, events) = py.detach(|| guard(|| self.inner.step(&acts)))?;
        let terminated: Vec<bool> = events.iter().map(|e| e.is_terminal()).collect();
        let truncated: Vec<bool> = events.iter().map(|&e| e == Event::Timeout).collect();
        let infos = self.infos(py)?;
        let names: Vec<Py<PyAny>> = events
            .iter()
            .map(|e| PyString::intern(py, e.as_str()).into_any().unbind())
            .collect();
        infos.set_item("event", names.into_pyarray(py))?;
        Ok((
            convert::batch_observation(py, b)?,
            vec![0.0; events.len()].into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
            infos,
        ))
    }

    /// Observes every simulation without stepping.
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = py.detach(|| guard(|| self.inner.observe()))?;
        convert::batch_observation(py, b)
    }

    /// Batched info of every simulation: pose (n, 6) = (x, y, z, roll, pitch, yaw), twist
    /// (n, 6), waypoint_index (n,) int64, route_completion (n,) float32.
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::batch_info(py, self.inner.infos().map_err(batch_to_py)?)
    }

    /// State of simulation `i` as a dict.
    fn state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        convert::state(py, &self.inner.sim(i).map_err(batch_to_py)?.state())
    }

    /// Goalpoints reached by simulation `i`.
    fn waypoint_index(&self, i: usize) -> PyResult<usize> {
        Ok(self.inner.sim(i).map_err(batch_to_py)?.waypoint_index())
    }

    /// Route completion of simulation `i`.
    fn route_completion(&self, i: usize) -> PyResult<f32> {
        Ok(self.inner.sim(i).map_err(batch_to_py)?.route_completion())
    }

    /// Leaves simulation `i` out of `step` and `observe` until the next `set(i)`: it keeps
    /// its state, its action is ignored, its observation reads zeros and its event
    /// "running" (and it is neither terminated nor truncated).
    fn pause(&mut self, i: usize) -> PyResult<()> {
        self.inner.pause(i).map_err(batch_to_py)
    }

    /// Whether simulation `i` is paused.
    fn is_paused(&self, i: usize) -> PyResult<bool> {
        self.inner.is_paused(i).map_err(batch_to_py)
    }

    /// Snapshot of simulation `i`.
    fn snapshot(&self, i: usize) -> PyResult<PySimSnapshot> {
        let inner = self.inner.snapshot(i).map_err(batch_to_py)?;
        Ok(PySimSnapshot { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}
