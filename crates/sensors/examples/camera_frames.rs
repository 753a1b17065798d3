//! Renders camera frames from the bench's 16 poses, for instruction counting:
//!
//! ```text
//! cargo build --release --example camera_frames -p sensors
//! valgrind --tool=callgrind target/release/examples/camera_frames 64
//! ```
//!
//! Prints a checksum of every frame so two builds can be compared pixel for pixel.

use sensors::{Camera, CameraConfig};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .map_or(64, |a| a.parse().expect("frames: a positive integer"));
    let scene = common::bench_scene();
    let poses = common::bench_poses(&scene.terrain);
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
