//! The batched step the vector env runs, on the default terrain (100 m at 0.25 m,
//! difficulty 1.0): `VecSim::step` of n simulations (physics + every sensor, next-step
//! autoreset) across the pool, against the same n simulations stepped and observed one
//! after another on the calling thread. Their ratio is the batch's speed-up.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Heightfield, Sim, SimConfig};
use vec_sim::VecSim;

/// Start and goal of simulation `i`: apart, so each drives over its own ground.
fn route(i: usize) -> ([f32; 3], Vec<[f32; 2]>) {
    let x = -30.0 + 12.0 * i as f32;
    ([x, -30.0, 1.5], vec![[x, 30.0]])
}

/// A slow weave so the robots keep driving over fresh ground and never settle.
fn action(i: usize, k: u64) -> [f32; 2] {
    [1.0, 0.6 * ((k as f32) * 0.05 + i as f32).sin()]
}

fn batch(n: usize, terrain: &Arc<Heightfield>) -> VecSim {
    // The vector env's default window: the workers stay awake between iterations.
    let mut vec = VecSim::new(n, SimConfig::default(), 200).unwrap();
    for i in 0..n {
        let (start, goals) = route(i);
        vec.set(i, terrain.clone(), start, goals, i as u64, None)
            .unwrap();
    }
    vec
}

fn bench(c: &mut Criterion) {
    let terrain = Arc::new(generate(0, &TerrainConfig::default()).unwrap());
    let mut group = c.benchmark_group("batch_step");
    for n in [1usize, 2, 4] {
        let mut vec = batch(n, &terrain);
        let mut k = 0u64;
        group.bench_function(BenchmarkId::new("vec_sim", n), |b| {
            b.iter(|| {
                k += 1;
                let actions: Vec<[f32; 2]> = (0..n).map(|i| action(i, k)).collect();
                black_box(vec.step(&actions).unwrap());
            })
        });
        let mut sims: Vec<Sim> = (0..n)
            .map(|i| {
                let (start, goals) = route(i);
                let cfg = SimConfig {
                    sensor_seed: i as u64,
                    ..SimConfig::default()
                };
                Sim::new(terrain.clone(), start, goals, cfg).unwrap()
            })
            .collect();
        let mut obs: Vec<_> = sims.iter().map(Sim::empty_observation).collect();
        let mut k = 0u64;
        group.bench_function(BenchmarkId::new("one_by_one", n), |b| {
            b.iter(|| {
                k += 1;
                for (i, (sim, o)) in sims.iter_mut().zip(&mut obs).enumerate() {
                    // Rebuilt well before the 2000-step limit, like the env_step bench.
                    if k % 600 == 0 {
                        let (start, goals) = route(i);
                        *sim =
                            Sim::new(terrain.clone(), start, goals, sim.config().clone()).unwrap();
                    }
                    sim.step(action(i, k)).unwrap();
                    sim.observe_into(o).unwrap();
                }
                black_box(&obs);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
