//! Physics hot-path benchmarks: one 0.1 s control step, and snapshot + restore.
//!
//! `cargo bench -p terrain_sim --bench sim` (pin to one core with `taskset -c 0` to match
//! the DESIGN.md §9 "one core" targets: step ≤ 200 µs, snapshot + restore ≤ 20 µs).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Heightfield, World, WorldConfig};

fn terrain() -> Arc<Heightfield> {
    // The default 100 m × 100 m map at 0.25 m, difficulty 0.5.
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

fn bench_step(c: &mut Criterion) {
    let t = terrain();
    let flat = Arc::new(Heightfield::flat(401, 401, 0.25, 0.0).unwrap());
    let mut w = driving_world(t.clone());
    let snap = w.snapshot();
    let mut k = 0u32;
    c.bench_function("world_step_0.1s_terrain", |b| {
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
    c.bench_function("world_step_0.1s_flat", |b| {
        b.iter(|| {
            k += 1;
            if k % 100 == 0 {
                w.restore(&snap);
            }
            black_box(w.step(black_box([1.0, 0.3])).unwrap())
        })
    });
}

fn bench_snapshot(c: &mut Criterion) {
    let mut w = driving_world(terrain());
    c.bench_function("snapshot", |b| b.iter(|| black_box(w.snapshot())));
    let snap = w.snapshot();
    c.bench_function("restore", |b| b.iter(|| w.restore(black_box(&snap))));
    c.bench_function("snapshot_plus_restore", |b| {
        b.iter(|| {
            let s = w.snapshot();
            w.restore(black_box(&s));
        })
    });
    // What predict(horizon = 2) costs in physics: snapshot, two steps, restore.
    c.bench_function("predict_h2_physics", |b| {
        b.iter(|| {
            let s = w.snapshot();
            w.step([1.0, 0.0]).unwrap();
            w.step([1.0, 0.0]).unwrap();
            w.restore(&s);
        })
    });
}

criterion_group!(benches, bench_step, bench_snapshot);
criterion_main!(benches);
