//! Physics hot-path benchmarks: one 0.1 s control step, and snapshot + restore.
//!
//! `cargo bench -p terrain_sim --bench sim` (pin to one core with `taskset -c 0` to match
//! the "one core" speed targets of docs/benchmarks.md: step ≤ 200 µs, snapshot + restore ≤ 20 µs).
//!
//! Every benchmark runs twice: `wall/…` measures wall-clock time (criterion's default);
//! `cpu/…` measures this thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), which stays honest
//! on a shared, oversubscribed machine where wall time also counts time spent descheduled.

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, Criterion};
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Heightfield, World, WorldConfig};

/// Thread CPU time as a criterion measurement (values in nanoseconds, like `WallTime`).
struct ThreadCpu {
    wall: WallTime,
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

extern "C" {
    fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
}

/// Linux `CLOCK_THREAD_CPUTIME_ID`.
const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

fn thread_cpu_now() -> Duration {
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes into it.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

impl Measurement for ThreadCpu {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        thread_cpu_now()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_cpu_now().saturating_sub(start)
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        self.wall.formatter()
    }
}

fn terrain() -> Arc<Heightfield> {
    // The default 100 m × 100 m map at 0.25 m, difficulty 1.0.
    Arc::new(generate(0, &TerrainConfig::default()).unwrap())
}

/// A world that has been driving for a while, so contacts and warm starts are live.
fn driving_world(terrain: Arc<Heightfield>) -> World {
    let mut w = World::new(terrain, WorldConfig::default(), [0.0, 0.0, 0.0]).unwrap();
    for _ in 0..20 {
        w.step([1.0, 0.2]).unwrap();
    }
    w
}

fn bench_step<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let t = terrain();
    let flat = Arc::new(Heightfield::flat(401, 401, 0.25, 0.0).unwrap());
    let mut w = driving_world(t.clone());
    let snap = w.snapshot();
    let mut k = 0u32;
    c.bench_function(&format!("{prefix}/world_step_0.1s_terrain"), |b| {
        b.iter(|| {
            // Stay near the start: rewind every 100 steps (restore cost is < 1 % of this).
            k += 1;
            if k % 100 == 0 {
                w.restore(&snap);
            }
            black_box(w.step(black_box([1.0, 0.3])).unwrap())
        })
    });
    let mut w = driving_world(flat);
    let snap = w.snapshot();
    c.bench_function(&format!("{prefix}/world_step_0.1s_flat"), |b| {
        b.iter(|| {
            k += 1;
            if k % 100 == 0 {
                w.restore(&snap);
            }
            black_box(w.step(black_box([1.0, 0.3])).unwrap())
        })
    });
}

fn bench_snapshot<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let mut w = driving_world(terrain());
    c.bench_function(&format!("{prefix}/snapshot"), |b| {
        b.iter(|| black_box(w.snapshot()))
    });
    let snap = w.snapshot();
    c.bench_function(&format!("{prefix}/restore"), |b| {
        b.iter(|| w.restore(black_box(&snap)))
    });
    c.bench_function(&format!("{prefix}/snapshot_plus_restore"), |b| {
        b.iter(|| {
            let s = w.snapshot();
            w.restore(black_box(&s));
        })
    });
    // What predict(horizon = 2) costs in physics: snapshot, two steps, restore.
    c.bench_function(&format!("{prefix}/predict_h2_physics"), |b| {
        b.iter(|| {
            let s = w.snapshot();
            w.step([1.0, 0.0]).unwrap();
            w.step([1.0, 0.0]).unwrap();
            w.restore(&s);
        })
    });
}

fn wall(c: &mut Criterion) {
    bench_step(c, "wall");
    bench_snapshot(c, "wall");
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    bench_step(c, "cpu");
    bench_snapshot(c, "cpu");
}

criterion_group!(wall_benches, wall);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpu { wall: WallTime });
    targets = cpu
}
criterion_main!(wall_benches, cpu_benches);
