//! The worker pool batched steps run on, and keeping it awake between steps.
//!
//! The pool has one thread fewer than the machine has cores, because the calling
//! thread works too: more would leave threads fighting over cores.
//!
//! A worker that finds no work soon sleeps, and on a virtual machine waking a
//! sleeping CPU takes around 100 µs, a seventh of a step. So after each batched step
//! the workers spin for a short window, and the next step's jobs find them awake.
//! Spinning burns those cores for at most the window, so it is bounded and can be
//! turned off (window 0).

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use rayon::{ThreadPool, ThreadPoolBuilder};

/// The shared pool: `cores − 1` threads (at least one), built on first use.
pub fn pool() -> &'static ThreadPool {
    static POOL: OnceLock<ThreadPool> = OnceLock::new();
    POOL.get_or_init(|| {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        ThreadPoolBuilder::new()
            .num_threads(cores.saturating_sub(1).max(1))
            .thread_name(|i| format!("scppl-vec-{i}"))
            .build()
            .expect("could not start the vector env's worker threads")
    })
}

/// Runs every job once, on the calling thread and the pool's workers together:
/// each takes the next job not yet taken until none are left, so a worker that is
/// slow to start simply gets fewer.
pub fn run_all<J: Send>(jobs: &mut [J], run: impl Fn(&mut J) + Sync) {
    let next = AtomicUsize::new(0);
    let jobs: Vec<Mutex<&mut J>> = jobs.iter_mut().map(Mutex::new).collect();
    let take = || {
        while let Some(job) = jobs.get(next.fetch_add(1, Ordering::Relaxed)) {
            // Each job is taken exactly once, so its lock is never contended.
            run(&mut job.lock().unwrap_or_else(|e| e.into_inner()));
        }
    };
    let pool = pool();
    let helpers = jobs.len().saturating_sub(1).min(pool.current_num_threads());
    pool.in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| take());
        }
        take();
    });
}

/// The longest window a caller may ask for, in microseconds.
pub const MAX_SPIN_US: u64 = 100_000;

/// Spinners for one batch of simulations.
pub struct KeepWarm {
    /// Bumped whenever a warm spell ends; each spinner spins while it is unchanged.
    epoch: Arc<AtomicU64>,
    window: Duration,
}

impl KeepWarm {
    /// Spinners that wait up to `window_us` microseconds for the next step.
    pub fn new(window_us: u64) -> Self {
        Self::with_window(Duration::from_micros(window_us.min(MAX_SPIN_US)))
    }

    fn with_window(window: Duration) -> Self {
        Self {
            epoch: Arc::new(AtomicU64::new(0)),
            window,
        }
    }

    /// Ends the current warm spell, so its spinners return and their workers take
    /// the jobs that follow. Call before handing the pool new work.
    pub fn end(&self) {
        self.epoch.fetch_add(1, Ordering::Release);
    }

    /// Starts a spinner on each of up to `workers` of the pool's threads.
    pub fn start(&self, workers: usize) {
        if self.window.is_zero() {
            return;
        }
        let pool = pool();
        let spell = self.epoch.load(Ordering::Acquire);
        for _ in 0..workers.min(pool.current_num_threads()) {
            let (epoch, window) = (Arc::clone(&self.epoch), self.window);
            pool.spawn(move || {
                let until = Instant::now() + window;
                while epoch.load(Ordering::Acquire) == spell && Instant::now() < until {
                    std::hint::spin_loop();
                }
            });
        }
    }
}

impl Drop for KeepWarm {
    fn drop(&mut self) {
        self.end();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Waits (up to `deadline`) until no spinner holds the epoch any more.
    fn spinners_gone(warm: &KeepWarm, deadline: Duration) -> bool {
        let until = Instant::now() + deadline;
        while Arc::strong_count(&warm.epoch) > 1 {
            if Instant::now() > until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    #[test]
    fn ending_the_spell_releases_spinners_long_before_their_window() {
        // An hour's window: only `end` can release the spinner within the deadline.
        let warm = KeepWarm::with_window(Duration::from_secs(3600));
        warm.start(1);
        // The spinner holds a clone of the epoch from its spawn until it returns.
        assert_eq!(Arc::strong_count(&warm.epoch), 2);
        warm.end();
        assert!(spinners_gone(&warm, Duration::from_secs(30)));
    }

    #[test]
    fn run_all_runs_every_job_exactly_once() {
        for n in [0, 1, 2, 7, 64] {
            let mut jobs: Vec<(usize, u32)> = (0..n).map(|i| (i, 0)).collect();
            run_all(&mut jobs, |j| j.1 += 1);
            assert!(
                jobs.iter().enumerate().all(|(i, j)| *j == (i, 1)),
                "{n}: {jobs:?}"
            );
        }
    }

    #[test]
    fn a_zero_window_spawns_nothing_and_windows_are_capped() {
        let warm = KeepWarm::new(0);
        warm.start(8);
        assert_eq!(Arc::strong_count(&warm.epoch), 1);
        assert_eq!(
            KeepWarm::new(u64::MAX).window,
            Duration::from_micros(MAX_SPIN_US)
        );
    }
}
