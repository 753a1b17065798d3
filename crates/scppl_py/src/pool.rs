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

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock, PoisonError, RwLock};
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

/// Runs `first` on every job and then each of its parts `0..parts`, on the calling
/// thread and the pool's workers together. Thread `t` of the `T` at work (the caller
/// is 0, worker `w` is `1 + w`) takes jobs `t, t + T, …` first, so a simulation is
/// stepped on the same core batch after batch and its memory stays in that core's
/// cache (against handing the slowest job out first: batches 1–8 % faster at n = 2 in
/// nine of nine in-process A/B runs, within ±3 % at n = 8). After its own jobs, a
/// thread takes any job not yet taken, each job's parts not yet taken, and once no
/// job is left, parts of the others as their `first` is done. So a thread whose jobs
/// were quick helps with the slower ones instead of waiting, and a worker that is
/// slow to start simply gets less. The helpers then stay awake for `warm`'s window.
///
/// A thread runs the parts it takes of one job in one call, `part(job, ks)`, which
/// must run every part `ks` yields: `ks` takes the next one each time it is advanced,
/// so set-up shared by a job's parts is paid once per thread, not once per part.
pub fn run_all<J: Send + Sync>(
    jobs: &mut [J],
    parts: usize,
    first: impl Fn(&mut J) + Sync,
    part: impl Fn(&J, &mut dyn Iterator<Item = usize>) + Sync,
    warm: &KeepWarm,
) {
    let batch = warm.begin();
    let jobs: Vec<Staged<J>> = jobs.iter_mut().map(Staged::new).collect();
    let pool = pool();
    let helpers = (jobs.len() * (1 + parts))
        .saturating_sub(1)
        .min(pool.current_num_threads());
    let threads = helpers + 1;
    // `claimed`: the index of a job already taken for this thread.
    let work = |t: usize, claimed: Option<usize>| {
        let own = (t..jobs.len()).step_by(threads);
        let others = own.chain(0..jobs.len()).filter(|&i| jobs[i].claim());
        for job in claimed.into_iter().chain(others).map(|i| &jobs[i]) {
            job.run_first(&first);
            job.run_parts(parts, &part);
        }
        while jobs.iter().any(|j| j.parts_left(parts)) {
            for job in jobs.iter().filter(|j| j.ready.load(Ordering::Acquire)) {
                job.run_parts(parts, &part);
            }
            std::hint::spin_loop();
        }
    };
    // The caller's first job is its own before any helper starts: helpers without
    // jobs of their own would otherwise race it for job 0.
    let caller_first = jobs.first().filter(|j| j.claim()).map(|_| 0);
    let busy = AtomicUsize::new(helpers);
    pool.in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| {
                work(1 + rayon::current_thread_index().unwrap_or(0), None);
                // Queued from a pool thread, the spinner lands on this thread's own
                // queue and runs as soon as this task returns: no wake-up needed.
                batch.queue_spinner();
                busy.fetch_sub(1, Ordering::Release);
            });
        }
        work(0, caller_first);
        // The scope would wait for the helpers asleep: wait awake, up to the window.
        batch.spin_until(|| busy.load(Ordering::Acquire) == 0);
    });
}

/// A job of [`run_all`] and how far it has got.
struct Staged<'a, J> {
    /// Written by `first` (one thread), then read by the parts (any threads); the
    /// parts start only once `ready`, so no thread ever waits on this lock.
    job: RwLock<&'a mut J>,
    /// A thread has taken the job, to run its `first`.
    taken: AtomicBool,
    /// `first` has returned (or panicked: then the batch fails, but must still end).
    ready: AtomicBool,
    /// The next part to take; every part at or past `parts` is taken.
    next_part: AtomicUsize,
}

impl<'a, J> Staged<'a, J> {
    fn new(job: &'a mut J) -> Self {
        Self {
            job: RwLock::new(job),
            taken: AtomicBool::new(false),
            ready: AtomicBool::new(false),
            next_part: AtomicUsize::new(0),
        }
    }

    /// Takes the job; false when another thread already has.
    fn claim(&self) -> bool {
        !self.taken.swap(true, Ordering::Relaxed)
    }

    fn run_first(&self, first: impl Fn(&mut J)) {
        /// Marks the job ready when dropped, also while unwinding from a panic.
        struct Ready<'r>(&'r AtomicBool);
        impl Drop for Ready<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let _ready = Ready(&self.ready);
        first(&mut self.job.write().unwrap_or_else(PoisonError::into_inner));
    }

    fn run_parts(&self, parts: usize, part: impl Fn(&J, &mut dyn Iterator<Item = usize>)) {
        let take = || {
            let k = self.next_part.fetch_add(1, Ordering::Relaxed);
            (k < parts).then_some(k)
        };
        if let Some(k) = take() {
            let mut ks = std::iter::once(k).chain(std::iter::from_fn(take));
            part(
                &self.job.read().unwrap_or_else(PoisonError::into_inner),
                &mut ks,
            );
        }
    }

    fn parts_left(&self, parts: usize) -> bool {
        self.next_part.load(Ordering::Relaxed) < parts
    }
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
    use std::sync::{mpsc, Mutex, MutexGuard};

    /// The pool is shared, and these tests time its threads: they take turns, so no
    /// test's batch waits behind another's spinner.
    fn one_at_a_time() -> MutexGuard<'static, ()> {
        static TURN: Mutex<()> = Mutex::new(());
        TURN.lock().unwrap_or_else(PoisonError::into_inner)
    }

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
        let _turn = one_at_a_time();
        // An hour's window: only the next batch (or dropping) can release a spinner.
        let warm = Arc::new(KeepWarm::with_window(Duration::from_secs(3600)));
        // Two jobs: one helper, which queues its spinner before its task returns.
        run_all(&mut [(); 2], 0, |_| {}, |_, ks| ks.for_each(drop), &warm);
        // The spinner holds a clone of the clock until it returns.
        assert_eq!(Arc::strong_count(&warm.clock), 2);
        // The next batch's helper runs on the spinner's thread, so the batch returns
        // only once the spinner has.
        let (sent, got) = mpsc::channel();
        let w = Arc::clone(&warm);
        std::thread::spawn(move || {
            run_all(&mut [(); 2], 0, |_| {}, |_, ks| ks.for_each(drop), &w);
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
        );
        assert_eq!(Arc::strong_count(&warm.clock), 2, "the spinner is still up");
        assert!(spinners_gone(&warm.clock), "then it expires");
    }

    #[test]
    fn run_all_runs_every_job_and_then_every_part_exactly_once() {
        let _turn = one_at_a_time();
        let warm = KeepWarm::new(200);
        for (n, parts) in [(0, 3), (1, 0), (1, 4), (2, 1), (7, 3), (64, 2)] {
            // Per job: times `first` ran, then one counter per part (which also
            // records whether `first` had run before it).
            type Job = (u32, Vec<AtomicUsize>);
            let mut jobs: Vec<Job> = (0..n)
                .map(|_| (0, (0..parts).map(|_| AtomicUsize::new(0)).collect()))
                .collect();
            let part = |j: &Job, ks: &mut dyn Iterator<Item = usize>| {
                for k in ks {
                    j.1[k].fetch_add(if j.0 == 1 { 1 } else { 100 }, Ordering::Relaxed);
                }
            };
            run_all(&mut jobs, parts, |j| j.0 += 1, part, &warm);
            for (i, (first, done)) in jobs.iter().enumerate() {
                assert_eq!(*first, 1, "job {i} of {n}");
                let done: Vec<usize> = done.iter().map(|d| d.load(Ordering::Relaxed)).collect();
                assert_eq!(done, vec![1; parts], "job {i} of {n}: its parts");
            }
        }
    }

    #[test]
    fn a_thread_done_early_takes_the_parts_of_a_slower_job() {
        let _turn = one_at_a_time();
        // The caller's job is slow to start its parts; the helper's job has none
        // left after its own, so it must render the caller's.
        let warm = KeepWarm::new(200);
        let mut jobs = [(0u8, 0usize), (1, 0)];
        let who: Vec<Mutex<Option<bool>>> = (0..8).map(|_| Mutex::new(None)).collect();
        let first = |j: &mut (u8, usize)| {
            j.1 = usize::from(rayon::current_thread_index().is_none());
            if j.1 == 1 {
                std::thread::sleep(Duration::from_millis(50));
            }
        };
        let part = |j: &(u8, usize), ks: &mut dyn Iterator<Item = usize>| {
            for k in ks {
                if j.1 == 1 {
                    *who[k].lock().unwrap() = Some(rayon::current_thread_index().is_some());
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        };
        run_all(&mut jobs, 8, first, part, &warm);
        let by_helper = who
            .iter()
            .filter(|w| *w.lock().unwrap() == Some(true))
            .count();
        assert!(
            by_helper >= 2,
            "the helper took {by_helper} of the slow job's parts"
        );
    }

    #[test]
    fn the_caller_steps_the_same_jobs_every_batch() {
        let _turn = one_at_a_time();
        // Four equal jobs: without a thread's own jobs first, whichever thread is
        // free first would take jobs 2 and 3, so the caller's share would vary.
        let warm = KeepWarm::new(200);
        let mut shares = Vec::new();
        for _ in 0..10 {
            let mut jobs: Vec<(usize, bool)> = (0..4).map(|i| (i, false)).collect();
            let first = |j: &mut (usize, bool)| {
                j.1 = rayon::current_thread_index().is_none();
                std::thread::sleep(Duration::from_millis(20));
            };
            run_all(&mut jobs, 0, first, |_, ks| ks.for_each(drop), &warm);
            let mine: Vec<usize> = jobs.iter().filter(|j| j.1).map(|j| j.0).collect();
            shares.push(mine);
        }
        assert_eq!(
            shares[0].first(),
            Some(&0),
            "the caller's first job is job 0"
        );
        assert!(shares.iter().all(|s| *s == shares[0]), "{shares:?}");
    }

    #[test]
    fn a_zero_window_spawns_nothing_and_windows_are_capped() {
        let _turn = one_at_a_time();
        let warm = KeepWarm::new(0);
        run_all(&mut [(); 8], 0, |_| {}, |_, ks| ks.for_each(drop), &warm);
        assert_eq!(Arc::strong_count(&warm.clock), 1);
        assert_eq!(
            KeepWarm::new(u64::MAX).window,
            Duration::from_micros(MAX_SPIN_US)
        );
    }
}
