mod common;
use std::sync::Arc;
use parry3d::math::{Pose, Rotation, Vector};
use sensors::*;
fn oncpu() -> u64 { std::fs::read_to_string("/proc/thread-self/schedstat").unwrap().split_whitespace().next().unwrap().parse().unwrap() }
fn time(name: &str, mut f: impl FnMut()) {
    for _ in 0..200 { f(); }
    let mut best = Vec::new();
    for _ in 0..15 { let (c0, w0) = (oncpu(), std::time::Instant::now()); for _ in 0..200 { f(); } let c = (oncpu() - c0) as f64 / 200.0 / 1e3; let w = w0.elapsed().as_secs_f64()*1e6/200.0; best.push((c, w)); }
    best.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    eprintln!("{name}: cpu min {:.1} µs median {:.1} µs (wall median {:.1})", best[0].0, best[7].0, best[7].1);
}
#[test]
fn timing() {
    let goal = |x: f32, y: f32| Sphere { center: Vector::new(x, y, 1.5), radius: 0.5 };
    let scene = Scene::new(Arc::new(common::bumpy(256, 100.0 / 255.0))).with_spheres(vec![goal(10.0, 5.0), goal(-20.0, 12.0), goal(3.0, -25.0)]);
    let hf = &scene.terrain;
    let poses: Vec<Pose> = (0..16).map(|k| {
        let a = k as f32 * 0.39;
        let (x, y) = (30.0 * (1.7 * a).cos(), 30.0 * (1.1 * a).sin());
        let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
        Pose::from_parts(Vector::new(x, y, hf.height_at(x, y) + 0.1), tilt * Rotation::from_rotation_z(a * 2.3))
    }).collect();
    let mut lidar = Lidar::new(LidarConfig::default(), 0).unwrap();
    let mut out = vec![0.0; 675];
    let mut k = 0;
    time("lidar", || { k = (k + 1) % 16; lidar.scan(&scene, &poses[k], &mut out).unwrap(); });
    let cam = Camera::new(CameraConfig::default()).unwrap();
    let mut img = vec![0u8; cam.buffer_len()];
    time("camera", || { k = (k + 1) % 16; cam.render(&scene, &poses[k], &mut img).unwrap(); });
}
