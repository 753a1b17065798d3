//! Shared test fixtures: a deterministic bumpy terrain.
#![allow(dead_code)]

use sensors::{Heightfield, SurfaceClass};

/// `n × n` samples at `cell` metres: a few sines (hills of ±2.5 m and ripples),
/// surface classes banded by height so every class appears.
pub fn bumpy(n: usize, cell: f32) -> Heightfield {
    let mut h = Vec::with_capacity(n * n);
    let half = 0.5 * (n - 1) as f32 * cell;
    for r in 0..n {
        for c in 0..n {
            let (x, y) = (c as f32 * cell - half, r as f32 * cell - half);
            h.push(
                1.5 * (0.09 * x).sin() * (0.07 * y).cos()
                    + 0.8 * (0.23 * x + 0.4).sin() * (0.19 * y - 0.3).sin()
                    + 0.25 * (0.9 * x + 1.3 * y).sin()
                    + 0.05 * (3.1 * x).cos() * (2.7 * y).sin(),
            );
        }
    }
    let surface = h
        .iter()
        .map(|&z: &f32| SurfaceClass::ALL[((z + 2.6) / 1.3).clamp(0.0, 3.0) as usize])
        .collect();
    Heightfield::new(n, n, cell, h)
        .unwrap()
        .with_surface(surface)
        .unwrap()
}

/// The bench scene: the 256 × 256 bumpy terrain (100 m at 0.39 m) with three goal
/// spheres of radius 0.5 m at 1.5 m height.
pub fn bench_scene() -> sensors::Scene {
    let goal = |x: f32, y: f32| sensors::Sphere {
        center: parry3d::math::Vector::new(x, y, 1.5),
        radius: 0.5,
    };
    sensors::Scene::new(std::sync::Arc::new(bumpy(256, 100.0 / 255.0))).with_spheres(vec![
        goal(10.0, 5.0),
        goal(-20.0, 12.0),
        goal(3.0, -25.0),
    ])
}

/// The bench's 16 poses spread over the terrain, 0.1 m above it, the body tilted to
/// the local ground normal.
pub fn bench_poses(hf: &Heightfield) -> Vec<parry3d::math::Pose> {
    use parry3d::math::{Pose, Rotation, Vector};
    (0..16)
        .map(|k| {
            let a = k as f32 * 0.39;
            let (x, y) = (30.0 * (1.7 * a).cos(), 30.0 * (1.1 * a).sin());
            let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
            let p = Vector::new(x, y, hf.height_at(x, y) + 0.1);
            Pose::from_parts(p, tilt * Rotation::from_rotation_z(a * 2.3))
        })
        .collect()
}
