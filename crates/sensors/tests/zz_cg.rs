mod common;
use std::sync::Arc;
use parry3d::math::{Pose, Rotation, Vector};
use sensors::*;
#[test]
fn cg() {
    let goal = |x: f32, y: f32| Sphere { center: Vector::new(x, y, 1.5), radius: 0.5 };
    let scene = Scene::new(Arc::new(common::bumpy(256, 100.0 / 255.0))).with_spheres(vec![goal(10.0, 5.0), goal(-20.0, 12.0), goal(3.0, -25.0)]);
    let hf = &scene.terrain;
    let poses: Vec<Pose> = (0..16).map(|k| {
        let a = k as f32 * 0.39;
        let (x, y) = (30.0 * (1.7 * a).cos(), 30.0 * (1.1 * a).sin());
        let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
        Pose::from_parts(Vector::new(x, y, hf.height_at(x, y) + 0.1), tilt * Rotation::from_rotation_z(a * 2.3))
    }).collect();
    let which = std::env::var("WHICH").unwrap_or_default();
    if which == "lidar" {
        let mut lidar = Lidar::new(LidarConfig::default(), 0).unwrap();
        let mut out = vec![0.0; 675];
        for _ in 0..10 { for p in &poses { lidar.scan(&scene, p, &mut out).unwrap(); } }
    } else if which == "camera" {
        let cam = Camera::new(CameraConfig::default()).unwrap();
        let mut img = vec![0u8; cam.buffer_len()];
        for p in &poses { cam.render(&scene, p, &mut img).unwrap(); }
    }
}
