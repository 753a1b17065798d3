//! [`Job`]: one simulation's share of a batched step, and the column ranges its camera
//! frame is rendered in, which any thread may take.

use std::sync::{Mutex, MutexGuard, PoisonError};

use terrain_sim::{Action, Event, SimError};

use crate::slot::Slot;

/// Camera frames are rendered in this many column ranges ([`part_cols`]), which any
/// thread may take, so a thread done with its own simulations helps with the others'
/// frames instead of waiting.
pub const CAMERA_PARTS: usize = 5;

/// One simulation's share of a batched step: its outputs are disjoint slices of the
/// batch's buffers.
pub struct Job<'a> {
    /// The simulation's index in the batch.
    pub index: usize,
    /// Step with this action (or reset, where the episode has ended), or only observe.
    pub action: Option<Action>,
    /// The simulation.
    pub slot: &'a mut Slot,
    /// The frame, written by whichever threads render its column ranges.
    pub camera: Mutex<&'a mut [u8]>,
    /// The LiDAR ranges.
    pub lidar: &'a mut [f32],
    /// The IMU reading.
    pub imu: &'a mut [f32],
    /// The goal vector.
    pub goal: &'a mut [f32],
    /// The proprioception vector.
    pub proprio: &'a mut [f32],
    /// The step's event ([`Event::Running`] where only observing).
    pub event: &'a mut Event,
    /// How the step and the rendering went.
    pub result: Mutex<Result<(), SimError>>,
}

impl Job<'_> {
    /// Steps the simulation and reads every sensor but the camera.
    pub fn run(&mut self) {
        let result = self.step_and_observe();
        *self
            .result
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner) = result;
    }

    fn step_and_observe(&mut self) -> Result<(), SimError> {
        let slot = &mut *self.slot;
        if let Some(a) = self.action {
            *self.event = slot.advance(a)?;
        }
        let mut imu6 = [0.0; 6];
        let mut goal2 = [0.0; 2];
        let mut proprio4 = [0.0; 4];
        slot.sim
            .observe_all_but_camera(self.lidar, &mut imu6, &mut goal2, &mut proprio4)?;
        self.imu.copy_from_slice(&imu6);
        self.goal.copy_from_slice(&goal2);
        self.proprio.copy_from_slice(&proprio4);
        Ok(())
    }

    /// Renders the column ranges `ks` of the `(h, w)` frame, after [`Job::run`].
    pub fn render_parts(&self, ks: &mut dyn Iterator<Item = usize>, (h, w): (usize, usize)) {
        if lock(&self.result).is_err() {
            return ks.for_each(drop); // the step failed, and the batch with it
        }
        let rendered = self.slot.sim.camera_frame().and_then(|mut frame| {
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

    /// The job's outcome, once the batch is done.
    pub fn into_result(self) -> Result<(), SimError> {
        self.result
            .into_inner()
            .unwrap_or_else(PoisonError::into_inner)
    }
}

/// Column range of part `k` of a frame `w` wide (empty for some parts of very narrow
/// frames). Parts shrink towards the last (24, 16, 12, 8 and 4 of 64 columns), so
/// the threads finish a batch on short ones: at n = 2 this cut the time a batch
/// waits for its last thread from 31 to 10 µs on median, against 4 equal parts
/// (timestamps over 500 batches). Each range costs a little set-up, so few, large
/// ones first.
pub fn part_cols(k: usize, w: usize) -> std::ops::Range<usize> {
    const BOUNDS: [usize; CAMERA_PARTS + 1] = [0, 24, 40, 52, 60, 64];
    BOUNDS[k] * w / 64..BOUNDS[k + 1] * w / 64
}

/// Locks `m`; a panic elsewhere fails the batch anyway, so poisoning is moot.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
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
