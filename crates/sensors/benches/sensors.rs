//! Sensor hot-path benchmarks on a 256 × 256-sample bumpy terrain (100 m at 0.39 m),
//! the scene size the issue compares against (Embree: 675 LiDAR rays ≈ 120 µs).
//!
//! `cargo bench -p sensors`; each iteration renders from the next of 16 poses
//! spread over the terrain, the body tilted to the local ground normal.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use sensors::{cast_ray, Camera, CameraConfig, Lidar, LidarConfig};

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let scene = common::bench_scene();
    let poses = common::bench_poses(&scene.terrain);
    let mut k = 0;
    let mut next = || {
        k = (k + 1) % poses.len();
        &poses[k]
    };

    let mut lidar = Lidar::new(LidarConfig::default(), 0).unwrap();
    let mut ranges = vec![0.0; 675];
    let mut g = c.benchmark_group("lidar");
    g.throughput(Throughput::Elements(675));
    g.bench_function("scan_675", |b| {
        b.iter(|| lidar.scan(&scene, next(), &mut ranges).unwrap())
    });
    // The same 675 beams through parry's HeightField and through our marcher.
    let cfg = LidarConfig::default();
    let beams: Vec<Vector> = (0..675)
        .map(|i| Vector::new(cfg.beam_yaw(i).cos(), cfg.beam_yaw(i).sin(), 0.0))
        .collect();
    let (phf, ppose) = scene.terrain.to_parry();
    g.bench_function("parry_675", |b| {
        b.iter(|| {
            let s = *next() * cfg.mount;
            for d in &beams {
                let ray = Ray::new(s.translation, s.rotation * *d);
                black_box(phf.cast_ray(&ppose, &ray, 30.0, true));
            }
        })
    });
    g.bench_function("cast_ray_675", |b| {
        b.iter(|| {
            let s = *next() * cfg.mount;
            for d in &beams {
                black_box(cast_ray(
                    &scene.terrain,
                    s.translation,
                    s.rotation * *d,
                    30.0,
                ));
            }
        })
    });
    g.finish();

    let camera = Camera::new(CameraConfig::default()).unwrap();
    let mut image = vec![0u8; camera.buffer_len()];
    let mut g = c.benchmark_group("camera");
    g.throughput(Throughput::Elements(64 * 64));
    g.bench_function("frame_64x64", |b| {
        b.iter(|| camera.render(&scene, next(), &mut image).unwrap())
    });
    // The same frames in four column ranges through one `Frame`, as a thread of the
    // vector env renders the ranges it takes: the difference is what splitting a
    // frame costs.
    g.bench_function("frame_64x64_in_4_ranges", |b| {
        b.iter(|| {
            let mut frame = camera.frame(&scene, next()).unwrap();
            for (k, part) in image.chunks_mut(3 * 64 * 16).enumerate() {
                frame.render_columns(16 * k..16 * (k + 1), part).unwrap();
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
