//! `VecSim`: n simulations stepped in one call, in parallel across cores (rayon), with
//! batched observations written straight into the arrays handed to numpy.

use std::sync::{Mutex, MutexGuard, PoisonError};

use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use terrain_sim::{Event, Sim, SimError, SimSnapshot};

use crate::convert::shaped;
use crate::errors::{guard, raise, Kind};
use crate::pool::{run_all, KeepWarm, MAX_SPIN_US};
use crate::sim::{sim_config, PySimSnapshot};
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
    slots: Vec<Option<Slot>>,
    kwargs: Kwargs,
    warm: KeepWarm,
}

/// One simulation of the batch, with what it needs to start its episode again.
struct Slot {
    sim: Sim,
    /// The simulation as [`PyVecSim::set`] built it: restoring it starts the episode
    /// again, exactly as rebuilding would.
    start: SimSnapshot,
    /// The last step ended the episode, so the next one resets instead.
    ended: bool,
}

#[derive(Clone, Copy)]
struct Kwargs {
    friction: f32,
    imu_noise: f32,
    lidar_noise: f32,
    reach_radius: f32,
    max_steps: u64,
    camera_height: usize,
    camera_width: usize,
}

/// Camera frames are rendered in this many column ranges ([`part_cols`]), which any
/// thread may take, so a thread done with its own simulations helps with the others'
/// frames instead of waiting.
const CAMERA_PARTS: usize = 5;

/// One simulation's share of a batched step: its outputs are disjoint slices.
struct Job<'a> {
    i: usize,
    /// Step with this action (or reset, where the episode has ended), or only observe.
    action: Option<[f32; 2]>,
    slot: &'a mut Option<Slot>,
    /// The frame, written by whichever threads render its column ranges.
    camera: Mutex<&'a mut [u8]>,
    lidar: &'a mut [f32],
    imu: &'a mut [f32],
    goal: &'a mut [f32],
    event: &'a mut Event,
    result: Mutex<Result<(), SimError>>,
}

impl Job<'_> {
    /// Steps the simulation and reads every sensor but the camera.
    fn run(&mut self) {
        let result = self.step_and_observe();
        *self
            .result
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner) = result;
    }

    fn step_and_observe(&mut self) -> Result<(), SimError> {
        let slot = self.slot.as_mut().ok_or_else(|| SimError::Config {
            field: "index",
            message: format!("simulation {} was never set", self.i),
        })?;
        if let Some(a) = self.action {
            // Gymnasium's next-step autoreset: the step after an episode ends only
            // resets it, ignoring its action.
            *self.event = if slot.ended {
                slot.sim.restore(&slot.start);
                Event::Running
            } else {
                slot.sim.step(a)?
            };
            slot.ended = self.event.is_terminal() || *self.event == Event::Timeout;
        }
        let mut imu6 = [0.0; 6];
        let mut goal2 = [0.0; 2];
        slot.sim
            .observe_all_but_camera(self.lidar, &mut imu6, &mut goal2)?;
        self.imu.copy_from_slice(&imu6);
        self.goal.copy_from_slice(&goal2);
        Ok(())
    }

    /// Renders the column ranges `ks` of the `(h, w)` frame, after [`Job::run`].
    fn render_parts(&self, ks: &mut dyn Iterator<Item = usize>, (h, w): (usize, usize)) {
        let Some(slot) = self.slot.as_ref().filter(|_| lock(&self.result).is_ok()) else {
            return ks.for_each(drop); // the step failed, and the batch with it
        };
        let rendered = slot.sim.camera_frame().and_then(|mut frame| {
            for k in ks {
                let cols = part_cols(k, w);
                if cols.is_empty() {
                    continue;
                }
                let mut part = vec![0; 3 * h * cols.len()];
                frame.render_columns(cols.clone(), &mut part)?;
                let mut out = lock(&self.camera);
                for (src, dst) in part.chunks(cols.len()).zip(out.chunks_mut(w)) {
                    dst[cols.clone()].copy_from_slice(src);
                }
            }
            Ok(())
        });
        if let Err(e) = rendered {
            *lock(&self.result) = Err(e);
        }
    }
}

/// Column range of part `k` of a frame `w` wide (empty for some parts of very narrow
/// frames). Parts shrink towards the last (24, 16, 12, 8 and 4 of 64 columns), so
/// the threads finish a batch on short ones: at n = 2 this cut the time a batch
/// waits for its last thread from 31 to 10 µs on median, against 4 equal parts
/// (timestamps over 500 batches). Each range costs a little set-up, so few, large
/// ones first.
fn part_cols(k: usize, w: usize) -> std::ops::Range<usize> {
    const BOUNDS: [usize; CAMERA_PARTS + 1] = [0, 24, 40, 52, 60, 64];
    BOUNDS[k] * w / 64..BOUNDS[k + 1] * w / 64
}

/// Locks `m`; a panic elsewhere fails the batch anyway, so poisoning is moot.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

struct Batch {
    camera: Vec<u8>,
    lidar: Vec<f32>,
    imu: Vec<f32>,
    goal: Vec<f32>,
}

impl PyVecSim {
    fn sim(&self, i: usize) -> PyResult<&Sim> {
        self.slots
            .get(i)
            .and_then(Option::as_ref)
            .map(|s| &s.sim)
            .ok_or_else(|| {
                raise(
                    Kind::Config,
                    format!("index {i} has no simulation; call set({i}, ...) first"),
                )
            })
    }

    fn rays(&self) -> usize {
        terrain_sim::SimConfig::default().lidar.rays
    }

    /// Steps (when `actions` is given) and observes every simulation in parallel.
    fn run(&mut self, actions: Option<Vec<[f32; 2]>>) -> Result<(Batch, Vec<Event>), SimError> {
        let n = self.slots.len();
        let (h, w, rays) = (
            self.kwargs.camera_height,
            self.kwargs.camera_width,
            self.rays(),
        );
        let mut b = Batch {
            camera: vec![0; n * 3 * h * w],
            lidar: vec![0.0; n * rays],
            imu: vec![0.0; n * 6],
            goal: vec![0.0; n * 2],
        };
        let mut events = vec![Event::Running; n];
        let mut jobs: Vec<Job> = self
            .slots
            .iter_mut()
            .zip(b.camera.chunks_mut(3 * h * w))
            .zip(b.lidar.chunks_mut(rays))
            .zip(b.imu.chunks_mut(6))
            .zip(b.goal.chunks_mut(2))
            .zip(events.iter_mut())
            .enumerate()
            .map(|(i, (((((slot, camera), lidar), imu), goal), event))| Job {
                i,
                action: actions.as_ref().map(|a| a[i]),
                slot,
                camera: Mutex::new(camera),
                lidar,
                imu,
                goal,
                event,
                result: Mutex::new(Ok(())),
            })
            .collect();
        // The calling thread steps simulations too, so it never sits idle and the first
        // job pays no thread wake-up (costly on virtual CPUs). Jobs stay in index order:
        // `run_all` gives each thread the same simulations every batch.
        let render = |j: &Job, ks: &mut dyn Iterator<Item = usize>| j.render_parts(ks, (h, w));
        run_all(&mut jobs, CAMERA_PARTS, Job::run, render, &self.warm);
        jobs.into_iter()
            .map(|j| {
                j.result
                    .into_inner()
                    .unwrap_or_else(PoisonError::into_inner)
            })
            .collect::<Result<Vec<()>, SimError>>()?;
        Ok((b, events))
    }

    fn batch_to_py<'py>(&self, py: Python<'py>, b: Batch) -> PyResult<Bound<'py, PyDict>> {
        let n = self.slots.len();
        let (h, w) = (self.kwargs.camera_height, self.kwargs.camera_width);
        let d = PyDict::new(py);
        d.set_item("camera", shaped(py, b.camera, &[n, 3, h, w])?)?;
        d.set_item("lidar", shaped(py, b.lidar, &[n, self.rays()])?)?;
        d.set_item("imu", shaped(py, b.imu, &[n, 6])?)?;
        d.set_item("goal", shaped(py, b.goal, &[n, 2])?)?;
        Ok(d)
    }
}

#[pymethods]
impl PyVecSim {
    #[new]
    #[pyo3(signature = (n, *, friction=0.5, imu_noise=0.005, lidar_noise=0.0, reach_radius=1.0,
        max_steps=2000, camera_height=64, camera_width=64, spin_us=200))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        friction: f32,
        imu_noise: f32,
        lidar_noise: f32,
        reach_radius: f32,
        max_steps: u64,
        camera_height: usize,
        camera_width: usize,
        spin_us: u64,
    ) -> PyResult<Self> {
        if !(1..=4096).contains(&n) {
            return Err(raise(
                Kind::Config,
                format!("n must be in [1, 4096], got {n}"),
            ));
        }
        if spin_us > MAX_SPIN_US {
            return Err(raise(
                Kind::Config,
                format!("spin_us must be in [0, {MAX_SPIN_US}], got {spin_us}"),
            ));
        }
        let kwargs = Kwargs {
            friction,
            imu_noise,
            lidar_noise,
            reach_radius,
            max_steps,
            camera_height,
            camera_width,
        };
        Ok(Self {
            slots: (0..n).map(|_| None).collect(),
            kwargs,
            warm: KeepWarm::new(spin_us),
        })
    }

    /// (Re)builds simulation `i` on `terrain` with a start pose, goalpoints and sensor seed;
    /// it times out after `max_steps` steps (default: the constructor's).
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
        if i >= self.slots.len() {
            return Err(raise(
                Kind::Config,
                format!("index must be in [0, {}), got {i}", self.slots.len()),
            ));
        }
        let k = self.kwargs;
        let cfg = sim_config(
            k.friction,
            k.imu_noise,
            k.lidar_noise,
            sensor_seed,
            k.reach_radius,
            max_steps.unwrap_or(k.max_steps),
            k.camera_height,
            k.camera_width,
        );
        let goals = goalpoints.into_iter().map(|(x, y)| [x, y]).collect();
        let terrain = terrain.inner.clone();
        let start = [start_pose.0, start_pose.1, start_pose.2];
        let sim = py.detach(|| guard(|| Sim::new(terrain, start, goals, cfg)))?;
        self.slots[i] = Some(Slot {
            start: sim.snapshot(),
            sim,
            ended: false,
        });
        Ok(())
    }

    /// Steps every simulation with `actions` (n, 2) float32 in parallel; returns the batched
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
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<StepResult<'py>> {
        let view = actions.as_array();
        let n = self.slots.len();
        if view.dim() != (n, 2) {
            return Err(raise(
                Kind::Action,
                format!("actions must have shape ({n}, 2), got {:?}", view.dim()),
            ));
        }
        let acts: Vec<[f32; 2]> = view.outer_iter().map(|r| [r[0], r[1]]).collect();
        if let Some(i) = acts
            .iter()
            .position(|a| !(a[0].is_finite() && a[1].is_finite()))
        {
            return Err(raise(
                Kind::Action,
                format!("actions[{i}] is not finite: {:?}", acts[i]),
            ));
        }
        let (b, events) = py.detach(|| guard(|| self.run(Some(acts))))?;
        let terminated: Vec<bool> = events.iter().map(|e| e.is_terminal()).collect();
        let truncated: Vec<bool> = events.iter().map(|&e| e == Event::Timeout).collect();
        let infos = self.infos(py)?;
        let names: Vec<Py<PyAny>> = events
            .iter()
            .map(|e| PyString::intern(py, e.as_str()).into_any().unbind())
            .collect();
        infos.set_item("event", names.into_pyarray(py))?;
        Ok((
            self.batch_to_py(py, b)?,
            vec![0.0; n].into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
            infos,
        ))
    }

    /// Observes every simulation without stepping.
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (b, _) = py.detach(|| guard(|| self.run(None)))?;
        self.batch_to_py(py, b)
    }

    /// Batched info of every simulation: pose (n, 6) = (x, y, z, roll, pitch, yaw), twist
    /// (n, 6), waypoint_index (n,) int64, route_completion (n,) float32.
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.slots.len();
        let (mut pose, mut twist): (Vec<f32>, Vec<f32>) =
            (Vec::with_capacity(6 * n), Vec::with_capacity(6 * n));
        let (mut index, mut completion) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let sim = self.sim(i)?;
            let s = sim.state();
            pose.extend(s.position.iter().chain(&s.rpy));
            twist.extend(s.lin_vel_body.iter().chain(&s.ang_vel_body));
            index.push(sim.waypoint_index() as i64);
            completion.push(sim.route_completion());
        }
        let d = PyDict::new(py);
        d.set_item("pose", shaped(py, pose, &[n, 6])?)?;
        d.set_item("twist", shaped(py, twist, &[n, 6])?)?;
        d.set_item("waypoint_index", index.into_pyarray(py))?;
        d.set_item("route_completion", completion.into_pyarray(py))?;
        Ok(d)
    }

    /// State of simulation `i` as a dict.
    fn state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        crate::convert::state(py, &self.sim(i)?.state())
    }

    /// Goalpoints reached by simulation `i`.
    fn waypoint_index(&self, i: usize) -> PyResult<usize> {
        Ok(self.sim(i)?.waypoint_index())
    }

    /// Route completion of simulation `i`.
    fn route_completion(&self, i: usize) -> PyResult<f32> {
        Ok(self.sim(i)?.route_completion())
    }

    /// Snapshot of simulation `i`.
    fn snapshot(&self, i: usize) -> PyResult<PySimSnapshot> {
        Ok(PySimSnapshot {
            inner: self.sim(i)?.snapshot(),
        })
    }

    fn __len__(&self) -> usize {
        self.slots.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_cover_every_column_once_in_order_and_shrink() {
        for w in 1..=200 {
            let ranges: Vec<_> = (0..CAMERA_PARTS).map(|k| part_cols(k, w)).collect();
            assert_eq!(ranges[0].start, 0, "width {w}");
            assert_eq!(ranges[CAMERA_PARTS - 1].end, w, "width {w}");
            assert!(
                ranges.windows(2).all(|p| p[0].end == p[1].start),
                "{w}: {ranges:?}"
            );
            if w >= 64 {
                assert!(
                    ranges.windows(2).all(|p| p[0].len() >= p[1].len()),
                    "{ranges:?}"
                );
            }
        }
    }
}
