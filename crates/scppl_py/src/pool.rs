//! The worker pool batched steps run on, and keeping it awake between steps.
//!
//! The pool has one thread fewer than the machine has cores, because the calling
//! thread works too: more would leave threads fighting over cores.
//!
//! On a virtual machine, waking a sleeping CPU takes tens of µs, up to a seventh of a
//! step. So nobody sleeps in a batch: the caller waits for its helpers by spinning,
//! and each helper, once out of jobs, spins until the next batch or until a window
//! has passed since this one returned. Spinning burns those cores for at most the
//! window, so it is bounded and can be turned off (window 0).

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
/// slow to start simply gets fewer. The helpers then stay awake for `warm`'s window.
pub fn run_all<J: Send>(jobs: &mut [J], run: impl Fn(&mut J) + Sync, warm: &KeepWarm) {
    let batch = warm.begin();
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
    let busy = AtomicUsize::new(helpers);
    pool.in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| {
                take();
                // Queued from a pool thread, the spinner lands on this thread's own
                // queue and runs as soon as this task returns: no wake-up needed.
                batch.queue_spinner();
                busy.fetch_sub(1, Ordering::Release);
            });
        }
        take();
        // The scope itself waits for its helpers asleep.
        batch.spin_until(|| busy.load(Ordering::Acquire) == 0);
    });
}

/// The longest window a caller may ask for, in microseconds.
pub const MAX_SPIN_US: u64 = 100_000;

/// Keeps the pool's workers awake between the batches of one caller.
pub struct KeepWarm {
    clock: Arc<Clock>,
    window: Duration,
}

/// What the spinners watch: which batch is the latest and whether it has returned.
struct Clock {
    /// Bumped when a batch begins; spinners queued by earlier batches then return.
    batch: AtomicU64,
    /// When the latest batch returned, in ns since `zero`; `u64::MAX` while it runs.
    returned_ns: AtomicU64,
    zero: Instant,
}

impl Clock {
    fn now_ns(&self) -> u64 {
        self.zero.elapsed().as_nanos() as u64
    }

    /// Whether a spinner queued by batch `batch` should stop.
    fn spin_over(&self, batch: u64, window: Duration) -> bool {
        let returned = self.returned_ns.load(Ordering::Acquire);
        self.batch.load(Ordering::Acquire) != batch
            || (returned != u64::MAX
                && self.now_ns() > returned.saturating_add(window.as_nanos() as u64))
    }
}

impl KeepWarm {
    /// Spinners that wait up to `window_us` microseconds for the next batch.
    pub fn new(window_us: u64) -> Self {
        Self::with_window(Duration::from_micros(window_us.min(MAX_SPIN_US)))
    }

    fn with_window(window: Duration) -> Self {
        Self {
            clock: Arc::new(Clock {
                batch: AtomicU64::new(0),
                returned_ns: AtomicU64::new(u64::MAX),
                zero: Instant::now(),
            }),
            window,
        }
    }

    /// Starts a batch: the previous batch's spinners return, and their threads take
    /// this batch's jobs. Dropping the guard marks the batch as returned.
    fn begin(&self) -> Batch<'_> {
        self.clock.returned_ns.store(u64::MAX, Ordering::Release);
        let id = self.clock.batch.fetch_add(1, Ordering::AcqRel) + 1;
        Batch { warm: self, id }
    }
}

impl Drop for KeepWarm {
    fn drop(&mut self) {
        self.clock.batch.fetch_add(1, Ordering::Release);
    }
}

/// A running batch (see [`KeepWarm::begin`]).
struct Batch<'a> {
    warm: &'a KeepWarm,
    id: u64,
}

impl Batch<'_> {
    /// Spins until `done()` or for at most the window.
    fn spin_until(&self, done: impl Fn() -> bool) {
        let until = Instant::now() + self.warm.window;
        while !done() && Instant::now() < until {
            std::hint::spin_loop();
        }
    }

    /// Queues a task that spins until the next batch begins or the window has passed
    /// since this one returned.
    fn queue_spinner(&self) {
        if self.warm.window.is_zero() {
            return;
        }
        let (clock, window, id) = (Arc::clone(&self.warm.clock), self.warm.window, self.id);
        pool().spawn(move || {
            while !clock.spin_over(id, window) {
                std::hint::spin_loop();
            }
        });
    }
}

impl Drop for Batch<'_> {
    fn drop(&mut self) {
        let clock = &self.warm.clock;
        clock.returned_ns.store(clock.now_ns(), Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// Waits (up to 30 s) until no spinner holds `clock` any more.
    fn spinners_gone(clock: &Arc<Clock>) -> bool {
        let until = Instant::now() + Duration::from_secs(30);
        while Arc::strong_count(clock) > 1 {
            if Instant::now() > until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    #[test]
    fn the_next_batch_releases_the_spinners_long_before_their_window() {
        // An hour's window: only the next batch (or dropping) can release a spinner.
        let warm = Arc::new(KeepWarm::with_window(Duration::from_secs(3600)));
        // Two jobs: one helper, which queues its spinner before its task returns.
        run_all(&mut [(); 2], |_| {}, &warm);
        // The spinner holds a clone of the clock until it returns.
        assert_eq!(Arc::strong_count(&warm.clock), 2);
        // The next batch's helper runs on the spinner's thread, so the batch returns
        // only once the spinner has.
        let (sent, got) = mpsc::channel();
        let w = Arc::clone(&warm);
        std::thread::spawn(move || {
            run_all(&mut [(); 2], |_| {}, &w);
            drop(w);
            sent.send(()).unwrap();
        });
        assert!(got.recv_timeout(Duration::from_secs(30)).is_ok());
        let warm = Arc::into_inner(warm).expect("the batch's thread has let go");
        let clock = Arc::clone(&warm.clock);
        drop(warm);
        assert!(spinners_gone(&clock), "dropping released the spinner");
    }

    #[test]
    fn the_window_counts_from_when_the_batch_returns() {
        // The caller's job outlasts the window; the helper's is instant. A window
        // counted from when the helper ran out of jobs would be over at the return.
        let warm = KeepWarm::with_window(Duration::from_millis(500));
        let slow_on_caller = |_: &mut ()| {
            if rayon::current_thread_index().is_none() {
                std::thread::sleep(Duration::from_millis(800));
            }
        };
        run_all(&mut [(); 2], slow_on_caller, &warm);
        assert_eq!(Arc::strong_count(&warm.clock), 2, "the spinner is still up");
        assert!(spinners_gone(&warm.clock), "then it expires");
    }

    #[test]
    fn run_all_runs_every_job_exactly_once() {
        let warm = KeepWarm::new(200);
        for n in [0, 1, 2, 7, 64] {
            let mut jobs: Vec<(usize, u32)> = (0..n).map(|i| (i, 0)).collect();
            run_all(&mut jobs, |j| j.1 += 1, &warm);
            assert!(
                jobs.iter().enumerate().all(|(i, j)| *j == (i, 1)),
                "{n}: {jobs:?}"
            );
        }
    }

    #[test]
    fn a_zero_window_spawns_nothing_and_windows_are_capped() {
        let warm = KeepWarm::new(0);
        run_all(&mut [(); 8], |_| {}, &warm);
        assert_eq!(Arc::strong_count(&warm.clock), 1);
        assert_eq!(
            KeepWarm::new(u64::MAX).window,
            Duration::from_micros(MAX_SPIN_US)
        );
    }
}
