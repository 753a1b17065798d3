//! The ray marcher agrees with parry's own `HeightField` ray cast, and our grid
//! maps onto parry's y-up frame sample for sample.
mod common;

use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sensors::cast_ray;

#[test]
fn parry_mapping_puts_every_sample_where_ours_is() {
    let hf = common::bumpy(7, 0.5);
    let (phf, pose) = hf.to_parry();
    let (rows, cols) = (hf.rows(), hf.cols());
    for i in 0..rows - 1 {
        for j in 0..cols - 1 {
            let (a, b) = phf.triangles_at(i, j);
            for tri in [a.unwrap(), b.unwrap()] {
                for p in [tri.a, tri.b, tri.c] {
                    let w = pose.transform_point(p);
                    // Find the sample at this world (x, y) and compare heights.
                    let (u, v) = hf.grid_coords(w.x, w.y);
                    let (c, r) = (u.round() as usize, v.round() as usize);
                    assert!((u - c as f32).abs() < 1e-4 && (v - r as f32).abs() < 1e-4);
                    assert!((w.z - hf.height(r, c)).abs() < 1e-5, "{w:?} vs ({r},{c})");
                }
            }
        }
    }
    // Parry row 0 is our last row (max y).
    let (t, _) = phf.triangles_at(0, 0);
    let y = pose.transform_point(t.unwrap().a).y;
    assert!((y - hf.y_of_row(rows - 1)).abs() < 1e-5);
}

#[test]
fn ten_thousand_random_rays_agree_with_parry_within_0_1_mm() {
    let hf = common::bumpy(256, 0.39);
    let (phf, pose) = hf.to_parry();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let half = 0.5 * hf.size_x();
    let (mut hits, mut worst) = (0, 0.0f32);
    for k in 0..10_000 {
        let (x, y) = (rng.random_range(-half..half), rng.random_range(-half..half));
        let o = Vector::new(x, y, hf.height_at(x, y) + rng.random_range(0.05..4.0));
        let yaw: f32 = rng.random_range(-3.15..3.15);
        let el: f32 = rng.random_range(-1.4..0.2);
        let d = Vector::new(el.cos() * yaw.cos(), el.cos() * yaw.sin(), el.sin());
        let max_t = 60.0;
        let ours = cast_ray(&hf, o, d, max_t);
        let theirs = phf.cast_ray(&pose, &Ray::new(o, d), max_t, true);
        match (ours, theirs) {
            (Some(a), Some(b)) => {
                hits += 1;
                worst = worst.max((a - b).abs());
                assert!(
                    (a - b).abs() < 1e-4,
                    "ray {k}: ours {a} parry {b} o={o:?} d={d:?}"
                );
            }
            (None, None) => {}
            _ => panic!("ray {k}: ours {ours:?} parry {theirs:?} o={o:?} d={d:?}"),
        }
    }
    // Most rays point down at the ground: the test must exercise hits.
    assert!(hits > 8_000, "only {hits} hits");
    eprintln!("{hits} hits, worst |Δt| = {worst:e} m");
}
