//! The whole environment step as the learners see it, on the default terrain (100 m at
//! 0.25 m, difficulty 1.0): physics for 0.1 s + LiDAR + camera + IMU, `predict(horizon=2)`,
//! and procedural terrain generation. One core (no rayon here).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Sim, SimConfig};

fn sim() -> Sim {
    let terrain = Arc::new(generate(0, &TerrainConfig::default()).unwrap());
    Sim::new(
        terrain,
        [0.0, 0.0, 0.0],
        vec![[30.0, 30.0]],
        SimConfig::default(),
    )
    .unwrap()
}

/// A slow weave so the robot keeps driving over fresh ground and never settles.
fn action(i: u64) -> [f32; 2] {
    [1.0, 0.6 * ((i as f32) * 0.05).sin()]
}

fn bench(c: &mut Criterion) {
    let mut s = sim();
    let mut obs = s.empty_observation();
    let mut i = 0u64;
    c.bench_function("env_step_full", |b| {
        b.iter(|| {
            i += 1;
            if i % 600 == 0 {
                s = sim();
            }
            s.step(action(i)).unwrap();
            s.observe_into(&mut obs).unwrap();
            black_box(&obs);
        })
    });
    let mut s = sim();
    for k in 0..20 {
        s.step(action(k)).unwrap();
    }
    c.bench_function("observe_only", |b| {
        b.iter(|| {
            s.observe_into(&mut obs).unwrap();
            black_box(&obs);
        })
    });
    c.bench_function("predict_h2", |b| {
        b.iter(|| black_box(s.predict([1.2, 0.3], 2).unwrap()))
    });
    let mut group = c.benchmark_group("terrain");
    group.sample_size(10);
    group.bench_function("generate_100m_0.25m", |b| {
        b.iter(|| black_box(generate(7, &TerrainConfig::default()).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
