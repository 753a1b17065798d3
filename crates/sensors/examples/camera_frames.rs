//! Renders camera frames from the bench's 16 poses, for instruction counting:
//!
//! ```text
//! cargo build --release --example camera_frames -p sensors
//! valgrind --tool=callgrind target/release/examples/camera_frames 64
//! ```
//!
//! Prints a checksum of every frame so two builds can be compared pixel for pixel.
use std::sync::Arc;

use parry3d::math::{Pose, Rotation, Vector};
use sensors::{Camera, CameraConfig, Scene, Sphere};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .map_or(64, |a| a.parse().expect("frames: a positive integer"));
    let goal = |x: f32, y: f32| Sphere {
        center: Vector::new(x, y, 1.5),
        radius: 0.5,
    };
    let scene = Scene::new(Arc::new(common::bumpy(256, 100.0 / 255.0))).with_spheres(vec![
        goal(10.0, 5.0),
        goal(-20.0, 12.0),
        goal(3.0, -25.0),
    ]);
    let hf = &scene.terrain;
    let poses: Vec<Pose> = (0..16)
        .map(|k| {
            let a = k as f32 * 0.39;
            let (x, y) = (30.0 * (1.7 * a).cos(), 30.0 * (1.1 * a).sin());
            let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
            let p = Vector::new(x, y, hf.height_at(x, y) + 0.1);
            Pose::from_parts(p, tilt * Rotation::from_rotation_z(a * 2.3))
        })
        .collect();
    let camera = Camera::new(CameraConfig::default()).unwrap();
    let mut image = vec![0u8; camera.buffer_len()];
    let mut sum = 0u64;
    for k in 0..frames {
        camera.render(&scene, &poses[k % 16], &mut image).unwrap();
        // FNV-1a over the frame: any changed pixel changes it.
        sum = image.iter().fold(sum ^ k as u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
        });
    }
    println!("{frames} frames, checksum {sum:016x}");
}
