//! [`VecSim`]: n simulations stepped in one call, in parallel across cores, with their
//! observations written straight into batched buffers.

use std::sync::{Arc, Mutex};

use terrain_sim::{Action, Event, Heightfield, Sim, SimConfig, SimSnapshot};

use crate::error::{BatchError, Result};
use crate::job::{Job, CAMERA_PARTS};
use crate::output::{BatchInfo, BatchObservation};
use crate::pool::run_all;
use crate::slot::Slot;
use crate::warm::{KeepWarm, MAX_SPIN_US};

/// The largest batch.
pub const MAX_SIMS: usize = 4096;

/// A batch of independent simulations with identical sensor settings.
pub struct VecSim {
    slots: Vec<Option<Slot>>,
    /// Every simulation's config but its sensor seed and step limit.
    config: SimConfig,
    warm: KeepWarm,
    /// At most this many threads step a batch, the caller included (0: all).
    threads: usize,
}

impl VecSim {
    /// `n` empty slots (1 to [`MAX_SIMS`]) for simulations configured as `config`; after
    /// each batch the pool's workers stay awake for `spin_us` µs (0 to [`MAX_SPIN_US`]).
    pub fn new(n: usize, config: SimConfig, spin_us: u64) -> Result<Self> {
        check_range("n", n as u64, 1, MAX_SIMS as u64)?;
        check_range("spin_us", spin_us, 0, MAX_SPIN_US)?;
        config.validate()?;
        Ok(Self {
            slots: (0..n).map(|_| None).collect(),
            config,
            warm: KeepWarm::new(spin_us),
            threads: 0,
        })
    }

    /// Steps batches on at most `threads` threads, the caller included: 1 keeps a batch
    /// on the calling thread (where several processes already share the cores; a
    /// helper on the same core only costs switches), 0 (the default) uses every pool
    /// thread as well.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads;
    }

    /// The thread limit of [`VecSim::set_threads`].
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Simulations in the batch.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false: a batch holds at least one simulation.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The config every simulation shares (its sensor seed and step limit are per slot).
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The config simulation `i` is built with by [`VecSim::set`].
    pub fn slot_config(&self, sensor_seed: u64, max_steps: Option<u64>) -> SimConfig {
        SimConfig {
            sensor_seed,
            max_steps: max_steps.unwrap_or(self.config.max_steps),
            ..self.config.clone()
        }
    }

    /// (Re)builds simulation `i` on `terrain`, the robot at `start = [x, y, yaw]`, driving
    /// through `goals`, with its own sensor seed and step limit (default: the batch's).
    pub fn set(
        &mut self,
        i: usize,
        terrain: Arc<Heightfield>,
        start: [f32; 3],
        goals: Vec<[f32; 2]>,
        sensor_seed: u64,
        max_steps: Option<u64>,
    ) -> Result<()> {
        self.check_index(i)?;
        let config = self.slot_config(sensor_seed, max_steps);
        let sim = Sim::new(terrain, start, goals, config)
            .map_err(|source| BatchError::Sim { index: i, source })?;
        self.slots[i] = Some(Slot::new(sim));
        Ok(())
    }

    /// Simulation `i`.
    pub fn sim(&self, i: usize) -> Result<&Sim> {
        self.check_index(i)?;
        self.slots[i]
            .as_ref()
            .map(|s| &s.sim)
            .ok_or(BatchError::Unset(i))
    }

    /// Steps every simulation with its action, in parallel, and observes it. A simulation
    /// whose episode ended at the last step starts it again instead (its action ignored,
    /// its event [`Event::Running`]). Every action is checked before any simulation steps:
    /// a wrong count or a non-finite action fails the batch and changes nothing.
    pub fn step(&mut self, actions: &[[f32; 2]]) -> Result<(BatchObservation, Vec<Event>)> {
        if actions.len() != self.slots.len() {
            return Err(BatchError::ActionCount {
                n: self.slots.len(),
                got: actions.len(),
            });
        }
        let checked = actions
            .iter()
            .enumerate()
            .map(|(index, &a)| {
                Action::new(a).map_err(|source| BatchError::Action { index, source })
            })
            .collect::<Result<Vec<Action>>>()?;
        self.run(Some(&checked))
    }

    /// Observes every simulation without stepping.
    pub fn observe(&mut self) -> Result<BatchObservation> {
        Ok(self.run(None)?.0)
    }

    /// Every simulation's pose, twist and route progress.
    pub fn infos(&self) -> Result<BatchInfo> {
        let n = self.slots.len();
        let mut info = BatchInfo {
            pose: Vec::with_capacity(6 * n),
            twist: Vec::with_capacity(6 * n),
            waypoint_index: Vec::with_capacity(n),
            route_completion: Vec::with_capacity(n),
        };
        for i in 0..n {
            let sim = self.sim(i)?;
            let s = sim.state();
            info.pose.extend(s.position.iter().chain(&s.rpy));
            info.twist
                .extend(s.lin_vel_body.iter().chain(&s.ang_vel_body));
            info.waypoint_index.push(sim.waypoint_index());
            info.route_completion.push(sim.route_completion());
        }
        Ok(info)
    }

    /// Leaves simulation `i` out of [`VecSim::step`] and [`VecSim::observe`] until the
    /// next [`VecSim::set`] of `i`: it keeps its state, its action is ignored, its
    /// observation reads zeros and its event [`Event::Running`]. A batch whose routes end
    /// at different times pauses the finished ones instead of stepping them for nothing.
    pub fn pause(&mut self, i: usize) -> Result<()> {
        self.sim(i)?;
        if let Some(slot) = self.slots[i].as_mut() {
            slot.pause();
        }
        Ok(())
    }

    /// Whether simulation `i` is paused ([`VecSim::pause`]).
    pub fn is_paused(&self, i: usize) -> Result<bool> {
        self.sim(i)?;
        Ok(self.slots[i].as_ref().is_some_and(|s| s.paused))
    }

    /// A snapshot of simulation `i`.
    pub fn snapshot(&self, i: usize) -> Result<SimSnapshot> {
        Ok(self.sim(i)?.snapshot())
    }

    /// Returns simulation `i` to a snapshot of it; the next step resets it where the
    /// snapshot's last step ended the episode.
    pub fn restore(&mut self, i: usize, snapshot: &SimSnapshot) -> Result<()> {
        self.sim(i)?;
        if let Some(slot) = self.slots[i].as_mut() {
            slot.restore(snapshot);
        }
        Ok(())
    }

    fn check_index(&self, i: usize) -> Result<()> {
        if i < self.slots.len() {
            Ok(())
        } else {
            Err(BatchError::Index {
                index: i,
                n: self.slots.len(),
            })
        }
    }

    /// Steps (when `actions` is given) and observes every simulation in parallel.
    fn run(&mut self, actions: Option<&[Action]>) -> Result<(BatchObservation, Vec<Event>)> {
        let n = self.slots.len();
        let slots = self
            .slots
            .iter_mut()
            .enumerate()
            .map(|(i, s)| s.as_mut().ok_or(BatchError::Unset(i)))
            .collect::<Result<Vec<&mut Slot>>>()?;
        let (h, w) = (self.config.camera.height, self.config.camera.width);
        let mut b = BatchObservation::zeros(n, (h, w), self.config.lidar.rays);
        let mut events = vec![Event::Running; n];
        let mut jobs: Vec<Job> = slots
            .into_iter()
            .zip(b.camera.chunks_mut(3 * h * w))
            .zip(b.lidar.chunks_mut(b.rays))
            .zip(b.imu.chunks_mut(6))
            .zip(b.goal.chunks_mut(2))
            .zip(b.proprio.chunks_mut(4))
            .zip(events.iter_mut())
            .enumerate()
            .filter(|(_, ((((((slot, _), _), _), _), _), _))| !slot.paused)
            .map(
                |(i, ((((((slot, camera), lidar), imu), goal), proprio), event))| Job {
                    index: i,
                    action: actions.map(|a| a[i]),
                    slot,
                    camera: Mutex::new(camera),
                    lidar,
                    imu,
                    goal,
                    proprio,
                    event,
                    result: Mutex::new(Ok(())),
                },
            )
            .collect();
        // The calling thread steps simulations too, so it never sits idle and the first
        // job pays no thread wake-up (costly on virtual CPUs). Jobs stay in index order:
        // `run_all` gives each thread the same simulations every batch.
        let render = |j: &Job, ks: &mut dyn Iterator<Item = usize>| j.render_parts(ks, (h, w));
        run_all(
            &mut jobs,
            CAMERA_PARTS,
            Job::run,
            render,
            &self.warm,
            self.threads,
        )?;
        for job in jobs {
            let index = job.index;
            job.into_result()
                .map_err(|source| BatchError::Sim { index, source })?;
        }
        Ok((b, events))
    }
}

/// Checks that a batch setting lies in `[lo, hi]`.
fn check_range(field: &'static str, got: u64, lo: u64, hi: u64) -> Result<()> {
    if (lo..=hi).contains(&got) {
        Ok(())
    } else {
        Err(BatchError::Config { field, lo, hi, got })
    }
}
