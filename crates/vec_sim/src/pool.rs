//! The worker pool batched steps run on, and [`run_all`], which spreads one batch over it.
//!
//! The pool has one thread fewer than the machine has cores, because the calling
//! thread works too: more would leave threads fighting over cores. Between batches the
//! workers stay awake for a window ([`KeepWarm`], `warm.rs`).

use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{OnceLock, PoisonError, RwLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::warm::KeepWarm;

/// A job of a batch panicked; the batch ran to its end and then failed with this message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a batch job panicked: {0}")]
pub struct Panicked(pub String);

/// The message a panic was raised with (`"unknown panic"` when it is not a string).
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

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
///
/// A panic in `first` or `part`, on any thread, does not end the batch early: every
/// other job and part still runs exactly once, and then the batch returns the panic
/// as [`Panicked`] instead of unwinding into the caller.
///
/// At most `max_threads` threads work on the batch, the caller included (0: the caller
/// and every pool thread); 1 runs it all on the calling thread, for a process that is
/// itself one of several sharing the cores.
pub fn run_all<J: Send + Sync>(
    jobs: &mut [J],
    parts: usize,
    first: impl Fn(&mut J) + Sync,
    part: impl Fn(&J, &mut dyn Iterator<Item = usize>) + Sync,
    warm: &KeepWarm,
    max_threads: usize,
) -> Result<(), Panicked> {
    let batch = warm.begin();
    let jobs: Vec<Staged<J>> = jobs.iter_mut().map(Staged::new).collect();
    let pool = pool();
    let cap = match max_threads {
        0 => pool.current_num_threads(),
        n => n - 1,
    };
    let helpers = (jobs.len() * (1 + parts))
        .saturating_sub(1)
        .min(pool.current_num_threads())
        .min(cap);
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
    // The scope re-raises a helper's panic once every helper is done; the jobs then
    // are in whatever state the panic left them, which the caller learns from the error.
    catch_unwind(AssertUnwindSafe(|| {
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
        })
    }))
    .map_err(|payload| Panicked(panic_message(payload.as_ref())))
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

/// The pool is shared, and the tests time its threads: they take turns, so no test's
/// batch waits behind another's spinner.
#[cfg(test)]
pub(crate) fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());
    TURN.lock().unwrap_or_else(PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use std::time::Duration;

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
            for max_threads in [0, 1] {
                for j in jobs.iter_mut() {
                    j.0 = 0;
                    j.1.iter().for_each(|d| d.store(0, Ordering::Relaxed));
                }
                run_all(&mut jobs, parts, |j| j.0 += 1, part, &warm, max_threads).unwrap();
                for (i, (first, done)) in jobs.iter().enumerate() {
                    assert_eq!(*first, 1, "job {i} of {n}, {max_threads} threads");
                    let done: Vec<usize> = done.iter().map(|d| d.load(Ordering::Relaxed)).collect();
                    assert_eq!(done, vec![1; parts], "job {i} of {n}: its parts");
                }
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
        run_all(&mut jobs, 8, first, part, &warm, 0).unwrap();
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
            run_all(&mut jobs, 0, first, |_, ks| ks.for_each(drop), &warm, 0).unwrap();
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

    /// Per job: its index, how often `first` ran, and one counter per part.
    type Counted = (usize, u32, Vec<AtomicUsize>);

    fn counted(n: usize, parts: usize) -> Vec<Counted> {
        (0..n)
            .map(|i| (i, 0, (0..parts).map(|_| AtomicUsize::new(0)).collect()))
            .collect()
    }

    #[test]
    fn a_panicking_job_fails_the_batch_after_every_other_job_ran_once() {
        let _turn = one_at_a_time();
        let warm = KeepWarm::new(200);
        for (n, bad) in [(1, 0), (2, 0), (2, 1), (5, 3), (16, 15)] {
            let mut jobs = counted(n, 3);
            let first = |j: &mut Counted| {
                j.1 += 1;
                if j.0 == bad {
                    panic!("job {bad} failed");
                }
            };
            let part = |j: &Counted, ks: &mut dyn Iterator<Item = usize>| {
                for k in ks {
                    j.2[k].fetch_add(1, Ordering::Relaxed);
                }
            };
            let result = run_all(&mut jobs, 3, first, part, &warm, 0);
            assert_eq!(
                result,
                Err(Panicked(format!("job {bad} failed"))),
                "n = {n}"
            );
            for (i, first_runs, done) in &jobs {
                assert_eq!(*first_runs, 1, "job {i} of {n}");
                let done: Vec<usize> = done.iter().map(|d| d.load(Ordering::Relaxed)).collect();
                assert_eq!(done, vec![1; 3], "job {i} of {n}: its parts");
            }
        }
    }

    #[test]
    fn a_panicking_part_fails_the_batch_and_the_pool_works_on() {
        let _turn = one_at_a_time();
        let warm = KeepWarm::new(200);
        let mut jobs = counted(4, 5);
        let part = |j: &Counted, ks: &mut dyn Iterator<Item = usize>| {
            for k in ks {
                j.2[k].fetch_add(1, Ordering::Relaxed);
                if (j.0, k) == (2, 1) {
                    panic!("{}", String::from("part 1 of job 2"));
                }
            }
        };
        let result = run_all(&mut jobs, 5, |j| j.1 += 1, part, &warm, 0);
        assert_eq!(result, Err(Panicked("part 1 of job 2".into())));
        // A thread takes a part only as it advances `ks`: the parts of job 2 after the
        // one that panicked are left to the other threads, so each part still ran once.
        for (i, first_runs, done) in &jobs {
            assert_eq!(*first_runs, 1, "job {i}");
            assert!(
                done.iter().all(|d| d.load(Ordering::Relaxed) == 1),
                "job {i}"
            );
        }
        let mut again = counted(4, 5);
        run_all(
            &mut again,
            5,
            |j| j.1 += 1,
            |_, ks| ks.for_each(drop),
            &warm,
            0,
        )
        .unwrap();
        assert!(
            again.iter().all(|j| j.1 == 1),
            "the next batch runs normally"
        );
    }
}
