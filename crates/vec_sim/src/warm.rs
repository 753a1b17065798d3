//! Keeping the pool's workers awake between the batches of one caller.
//!
//! On a virtual machine, waking a sleeping CPU takes tens of µs, up to a seventh of a
//! step. So nobody sleeps in a batch: the caller waits for its helpers by spinning,
//! and each helper, once out of jobs, spins until the next batch or until a window
//! has passed since this one returned. Spinning burns those cores for at most the
//! window, so it is bounded and can be turned off (window 0).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::pool::pool;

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
    /// Spinners that wait up to `window_us` microseconds (at most [`MAX_SPIN_US`]) for the
    /// next batch.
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

    /// How long the workers stay awake after a batch.
    pub fn window(&self) -> Duration {
        self.window
    }

    /// Starts a batch: the previous batch's spinners return, and their threads take
    /// this batch's jobs. Dropping the guard marks the batch as returned.
    pub(crate) fn begin(&self) -> Batch<'_> {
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
pub(crate) struct Batch<'a> {
    warm: &'a KeepWarm,
    id: u64,
}

impl Batch<'_> {
    /// Spins until `done()` or for at most the window.
    pub(crate) fn spin_until(&self, done: impl Fn() -> bool) {
        let until = Instant::now() + self.warm.window;
        while !done() && Instant::now() < until {
            std::hint::spin_loop();
        }
    }

    /// Queues a task that spins until the next batch begins or the window has passed
    /// since this one returned.
    pub(crate) fn queue_spinner(&self) {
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
    use crate::pool::{one_at_a_time, run_all};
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

    /// A batch of `n` empty jobs.
    fn empty_batch(n: usize, warm: &KeepWarm) {
        run_all(
            &mut vec![(); n],
            0,
            |_| {},
            |_, ks| ks.for_each(drop),
            warm,
            0,
        )
        .unwrap();
    }

    #[test]
    fn the_next_batch_releases_the_spinners_long_before_their_window() {
        let _turn = one_at_a_time();
        // An hour's window: only the next batch (or dropping) can release a spinner.
        let warm = Arc::new(KeepWarm::with_window(Duration::from_secs(3600)));
        // Two jobs: one helper, which queues its spinner before its task returns.
        empty_batch(2, &warm);
        // The spinner holds a clone of the clock until it returns.
        assert_eq!(Arc::strong_count(&warm.clock), 2);
        // The next batch's helper runs on the spinner's thread, so the batch returns
        // only once the spinner has.
        let (sent, got) = mpsc::channel();
        let w = Arc::clone(&warm);
        std::thread::spawn(move || {
            empty_batch(2, &w);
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
        let _turn = one_at_a_time();
        // The caller's job outlasts the window; the helper's is instant. A window
        // counted from when the helper ran out of jobs would be over at the return.
        let warm = KeepWarm::with_window(Duration::from_millis(500));
        let slow_on_caller = |_: &mut ()| {
            if rayon::current_thread_index().is_none() {
                std::thread::sleep(Duration::from_millis(800));
            }
        };
        run_all(
            &mut [(); 2],
            0,
            slow_on_caller,
            |_, ks| ks.for_each(drop),
            &warm,
            0,
        )
        .unwrap();
        assert_eq!(Arc::strong_count(&warm.clock), 2, "the spinner is still up");
        assert!(spinners_gone(&warm.clock), "then it expires");
    }

    #[test]
    fn a_zero_window_spawns_nothing_and_windows_are_capped() {
        let _turn = one_at_a_time();
        let warm = KeepWarm::new(0);
        empty_batch(8, &warm);
        assert_eq!(Arc::strong_count(&warm.clock), 1);
        assert_eq!(
            KeepWarm::new(u64::MAX).window(),
            Duration::from_micros(MAX_SPIN_US)
        );
    }
}
