//! `cast_ray` / `cast_scene` on geometry whose answer is known by hand.
use std::sync::Arc;

use parry3d::math::Vector;
use sensors::{cast_ray, cast_scene, Heightfield, HitKind, Scene, Sphere};

/// 81 × 81 samples at 0.25 m (x, y ∈ [−10, 10] m), z = 0.5 x + 1 (a plane).
fn ramp() -> Heightfield {
    let n = 81;
    let h = (0..n * n)
        .map(|i| 0.5 * (-10.0 + (i % n) as f32 * 0.25) + 1.0)
        .collect();
    Heightfield::new(n, n, 0.25, h).unwrap()
}

#[test]
fn straight_down_and_up_from_below_hit_the_plane() {
    let hf = ramp();
    // At x = 2 the plane is at z = 2: from z = 5 straight down the hit is 3 m away.
    let t = cast_ray(
        &hf,
        Vector::new(2.0, 1.3, 5.0),
        Vector::new(0.0, 0.0, -1.0),
        10.0,
    )
    .unwrap();
    assert!((t - 3.0).abs() < 1e-4, "{t}");
    // From below (z = 0.5) going up, the surface is 1.5 m away.
    let t = cast_ray(
        &hf,
        Vector::new(2.0, -4.1, 0.5),
        Vector::new(0.0, 0.0, 1.0),
        10.0,
    )
    .unwrap();
    assert!((t - 1.5).abs() < 1e-4, "{t}");
}

#[test]
fn horizontal_ray_meets_the_rising_plane() {
    let hf = ramp();
    // From (−8, 0, 0) along +x: 0.5 x + 1 = 0 at x = −2, so t = 6 (and t scales with |dir|).
    let o = Vector::new(-8.0, 0.3, 0.0);
    let t = cast_ray(&hf, o, Vector::X, 20.0).unwrap();
    assert!((t - 6.0).abs() < 1e-4, "{t}");
    let t = cast_ray(&hf, o, Vector::X * 2.0, 20.0).unwrap();
    assert!((t - 3.0).abs() < 1e-4, "{t}");
    assert_eq!(cast_ray(&hf, o, Vector::X, 5.9), None, "beyond max_t");
    assert_eq!(
        cast_ray(&hf, o, -Vector::X, 20.0),
        None,
        "away from the ramp, off the grid"
    );
    assert_eq!(
        cast_ray(&hf, Vector::new(f32::NAN, 0.0, 0.0), Vector::X, 20.0),
        None
    );
}

#[test]
fn scene_reports_the_nearer_of_sphere_and_terrain() {
    let scene = Scene::new(Arc::new(ramp())).with_spheres(vec![Sphere {
        center: Vector::new(-5.0, 0.3, 0.0),
        radius: 0.5,
    }]);
    let o = Vector::new(-8.0, 0.3, 0.0);
    let hit = cast_scene(&scene, o, Vector::X, 20.0).unwrap();
    assert_eq!(hit.kind, HitKind::Sphere(0));
    assert!(
        (hit.t - 2.5).abs() < 1e-5 && (hit.normal + Vector::X).length() < 1e-5,
        "{hit:?}"
    );
    // Aimed past the sphere, the terrain is hit, with the plane's normal ∝ (−0.5, 0, 1).
    let hit = cast_scene(&scene, Vector::new(-8.0, 3.0, 0.0), Vector::X, 20.0).unwrap();
    assert_eq!(hit.kind, HitKind::Terrain);
    assert!((hit.normal - Vector::new(-0.5, 0.0, 1.0).normalize()).length() < 1e-5);
    // From inside the sphere it is not seen.
    let hit = cast_scene(&scene, Vector::new(-5.0, 0.3, 0.0), Vector::X, 20.0).unwrap();
    assert_eq!(hit.kind, HitKind::Terrain);
}
