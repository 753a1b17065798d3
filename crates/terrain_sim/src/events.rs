//! The rollover and stuck detectors, as plain data so a [`crate::Snapshot`] carries them.
//!
//! - **Rollover**: `|roll| > limit` or `|pitch| > limit` (ZYX Euler angles), or the body's
//!   z axis points below the horizon (upside down, whatever the Euler angles say).
//! - **Stuck**: over the last `window` control steps motion was commanded at every step
//!   (`|v_cmd| ≥` [`STUCK_MIN_COMMAND`]) yet the chassis origin's path length (summed over the
//!   control steps, in 3-D) stayed below `min(min_progress, ½ · commanded travel)`. The
//!   `½ · commanded travel` term keeps a free robot creeping slowly from ever counting as
//!   stuck; pure rotation (`v = 0`) never counts as commanded motion.

/// Smallest commanded `|v|` (m/s) that counts as "motion commanded" for the stuck detector.
pub const STUCK_MIN_COMMAND: f32 = 0.05;

/// Rollover test on attitude. `up_z` is the world z component of the body z axis.
pub fn is_rolled_over(rpy: [f32; 3], up_z: f32, limit: f32) -> bool {
    rpy[0].abs() > limit || rpy[1].abs() > limit || up_z < 0.0
}

/// Sliding-window stuck detector over control steps.
#[derive(Clone, Debug, PartialEq)]
pub struct StuckDetector {
    window: usize,
    min_progress: f32,
    control_dt: f32,
    /// Ring buffer of `(path length of the step (m), commanded |v| (m/s))`.
    history: Vec<(f32, f32)>,
    head: usize,
    len: usize,
}

impl StuckDetector {
    /// A detector over `window` control steps of `control_dt` seconds each.
    pub fn new(window: usize, min_progress: f32, control_dt: f32) -> Self {
        let window = window.max(1);
        Self {
            window,
            min_progress,
            control_dt,
            history: vec![(0.0, 0.0); window],
            head: 0,
            len: 0,
        }
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    /// Records one control step (distance moved, commanded `|v|`) and reports whether
    /// the robot is stuck.
    pub fn update(&mut self, moved: f32, commanded_speed: f32) -> bool {
        self.history[self.head] = (moved, commanded_speed.abs());
        self.head = (self.head + 1) % self.window;
        self.len = (self.len + 1).min(self.window);
        if self.len < self.window {
            return false;
        }
        let mut path = 0.0;
        let mut commanded = 0.0;
        for &(d, v) in &self.history {
            if v < STUCK_MIN_COMMAND {
                return false;
            }
            path += d;
            commanded += v * self.control_dt;
        }
        path < self.min_progress.min(0.5 * commanded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stuck_needs_a_full_window_of_commanded_motion() {
        let mut s = StuckDetector::new(30, 0.15, 0.1);
        for _ in 0..29 {
            assert!(!s.update(0.0, 1.0));
        }
        assert!(s.update(0.0, 1.0));
        // One step without command in the window clears it.
        assert!(!s.update(0.0, 0.0));
    }

    #[test]
    fn slow_free_creep_is_not_stuck() {
        // 0.05 m/s for 3 s covers 0.15 m; the threshold is min(0.15, 0.075).
        let mut s = StuckDetector::new(30, 0.15, 0.1);
        for _ in 0..100 {
            assert!(!s.update(0.005, 0.05));
        }
        // But covering a third of it is.
        let mut s = StuckDetector::new(30, 0.15, 0.1);
        let stuck = (0..30).map(|_| s.update(0.002, 0.05)).last().unwrap();
        assert!(stuck);
    }

    #[test]
    fn rollover_limits() {
        assert!(!is_rolled_over([0.9, -0.9, 3.0], 0.5, 1.0));
        assert!(is_rolled_over([1.1, 0.0, 0.0], 0.5, 1.0));
        assert!(is_rolled_over([0.0, -1.1, 0.0], 0.5, 1.0));
        assert!(is_rolled_over([0.0, 0.0, 0.0], -0.1, 1.0));
    }
}
