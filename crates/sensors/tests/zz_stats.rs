mod common;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use parry3d::math::{Pose, Rotation, Vector};
use sensors::*;
use sensors::raycast::STATS;
fn dump(name: &str) {
    let v: Vec<u64> = STATS.iter().map(|a| a.swap(0, Relaxed)).collect();
    let rays = v[31] as f64;
    let skip: Vec<String> = (0..9).map(|k| format!("{:.2}", v[k] as f64 / rays)).collect();
    let ov: Vec<String> = (0..9).map(|k| format!("{:.2}", v[10 + k] as f64 / rays)).collect();
    eprintln!("{name}: rays {rays} skips/level {skip:?}\n   overlaps/level {ov:?} ascends {:.2}", v[30] as f64 / rays);
}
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
    let mut lidar = Lidar::new(LidarConfig::default(), 0).unwrap();
    let mut out = vec![0.0; 675];
    dump("init");
    for p in &poses { lidar.scan(&scene, p, &mut out).unwrap(); }
    dump("lidar");
    let cam = Camera::new(CameraConfig::default()).unwrap();
    let mut img = vec![0u8; cam.buffer_len()];
    for p in &poses { cam.render(&scene, p, &mut img).unwrap(); }
    dump("camera");
}
