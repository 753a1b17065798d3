mod common;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use parry3d::math::{Pose, Rotation, Vector};
use sensors::*;
use sensors::raycast::STEPS;
#[test]
fn stats() {
    let scene = Scene::new(Arc::new(common::bumpy(256, 100.0 / 255.0)));
    let hf = &scene.terrain;
    let poses: Vec<Pose> = (0..16).map(|k| {
        let a = k as f32 * 0.39;
        let (x, y) = (30.0 * (1.7 * a).cos(), 30.0 * (1.1 * a).sin());
        let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
        Pose::from_parts(Vector::new(x, y, hf.height_at(x, y) + 0.1), tilt * Rotation::from_rotation_z(a * 2.3))
    }).collect();
    let cfg = CameraConfig::default();
    let f = 32.0f32;
    let mut rows = vec![0u64; 64];
    for p in &poses {
        let cam = *p * cfg.mount;
        for r in 0..64 { for c in 0..64 {
            let d = cam.rotation * Vector::new(f, -(c as f32 + 0.5 - 32.0), -(r as f32 + 0.5 - 32.0)).normalize();
            STEPS.store(0, Relaxed);
            cast_ray(hf, cam.translation, d, 60.0);
            rows[r] += STEPS.load(Relaxed);
        }}
    }
    let per: Vec<String> = rows.iter().map(|&s| format!("{:.0}", s as f64 / (16.0 * 64.0))).collect();
    eprintln!("steps per ray by row: {}", per.join(" "));
    eprintln!("mean {:.2}", rows.iter().sum::<u64>() as f64 / (16.0*4096.0));
}
