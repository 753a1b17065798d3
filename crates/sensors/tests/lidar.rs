//! LiDAR against geometry whose answer is computed by hand.
mod common;

use std::sync::Arc;

use parry3d::math::{Pose, Rotation, Vector};
use sensors::{cast_ray, Heightfield, Lidar, LidarConfig, Scene, SensorError};

const CELL: f32 = 0.25;
/// Chassis origin height above the ground in these tests; the sensor is 0.25 m above it.
const BODY_Z: f32 = 0.1;

/// 201 × 201 samples at 0.25 m: x, y ∈ [−25, 25] m; heights from `f(x)`.
fn ground(f: impl Fn(f32) -> f32) -> Scene {
    let n = 201;
    let h = (0..n * n)
        .map(|i| f(-25.0 + (i % n) as f32 * CELL))
        .collect();
    Scene::new(Arc::new(Heightfield::new(n, n, CELL, h).unwrap()))
}

fn scan(scene: &Scene, pose: Pose) -> (LidarConfig, Vec<f32>) {
    let cfg = LidarConfig::default();
    let mut out = vec![f32::NAN; cfg.rays];
    Lidar::new(cfg, 0)
        .unwrap()
        .scan(scene, &pose, &mut out)
        .unwrap();
    (cfg, out)
}

#[test]
fn wall_ahead_is_seen_at_its_distance() {
    // A 2 m step at x = 5 m (the ramp of the triangulated step spans one cell).
    let scene = ground(|x| if x >= 5.0 - 1e-3 { 2.0 } else { 0.0 });
    let (cfg, out) = scan(&scene, Pose::translation(0.0, 0.0, BODY_Z));
    assert!(
        (out[337] * 30.0 - 5.0).abs() <= CELL,
        "ray 337: {}",
        out[337] * 30.0
    );
    for (i, &r) in out.iter().enumerate() {
        let yaw = cfg.beam_yaw(i);
        if yaw.cos() > 0.2 {
            // The wall is the plane x = 5: a beam at yaw ψ meets it after 5 / cos ψ.
            let truth = 5.0 / yaw.cos();
            assert!(
                (r * 30.0 - truth).abs() <= CELL / yaw.cos(),
                "ray {i}: {} vs {truth}",
                r * 30.0
            );
        } else if yaw.cos() < 0.0 {
            assert_eq!(r, 1.0, "ray {i} points away from the wall");
        }
    }
}

#[test]
fn level_sensor_over_open_flat_ground_sees_nothing() {
    let scene = ground(|_| 0.0);
    let (_, out) = scan(&scene, Pose::translation(0.0, 0.0, BODY_Z));
    assert!(out.iter().all(|&r| r == 1.0), "{out:?}");
}

#[test]
fn pitched_down_sensor_hits_the_ground_at_h_over_tan_alpha() {
    let scene = ground(|_| 0.0);
    let alpha = 5f32.to_radians(); // positive pitch = nose down (REP-103)
    let pose = Pose::from_parts(
        Vector::new(0.0, 0.0, BODY_Z),
        Rotation::from_rotation_y(alpha),
    );
    let (_, out) = scan(&scene, pose);
    // The mount offset (0, 0, 0.25) tilts with the body.
    let h = BODY_Z + 0.25 * alpha.cos();
    let horizontal = out[337] * 30.0 * alpha.cos();
    let truth = h / alpha.tan(); // ≈ 3.99 m
    assert!(
        (horizontal - truth).abs() <= CELL,
        "{horizontal} vs {truth}"
    );
    // Beams towards the back point up and see nothing.
    assert_eq!(out[0], 1.0);
    assert_eq!(out[674], 1.0);
}

#[test]
fn rolled_left_side_up_sees_ground_on_the_right_only() {
    let scene = ground(|_| 0.0);
    let phi = 10f32.to_radians(); // positive roll = left side up (REP-103)
    let pose = Pose::from_parts(
        Vector::new(0.0, 0.0, BODY_Z),
        Rotation::from_rotation_x(phi),
    );
    let (cfg, out) = scan(&scene, pose);
    let (right, left) = (112, 562); // beams nearest yaw −90° and +90°
    assert!((cfg.beam_yaw(right) + 90f32.to_radians()).abs() < 0.01);
    assert!((cfg.beam_yaw(left) - 90f32.to_radians()).abs() < 0.01);
    assert_eq!(out[left], 1.0, "left beams tilt up");
    // A right beam at yaw ψ descends at sin φ · |sin ψ| per metre from height h.
    let h = BODY_Z + 0.25 * phi.cos();
    let drop = phi.sin() * cfg.beam_yaw(right).sin().abs();
    let truth = h / drop; // ≈ 2.0 m
    assert!(
        (out[right] * 30.0 - truth).abs() <= CELL,
        "{} vs {truth}",
        out[right] * 30.0
    );
}

#[test]
fn range_noise_is_seeded_and_zero_sigma_is_exact() {
    let scene = ground(|x| if x >= 5.0 - 1e-3 { 2.0 } else { 0.0 });
    let pose = Pose::translation(0.0, 0.0, BODY_Z);
    let noisy = LidarConfig {
        noise_std: 0.05,
        ..Default::default()
    };
    let run = |cfg: LidarConfig, seed| {
        let mut out = vec![0.0; cfg.rays];
        Lidar::new(cfg, seed)
            .unwrap()
            .scan(&scene, &pose, &mut out)
            .unwrap();
        out
    };
    let exact = run(LidarConfig::default(), 1);
    assert_eq!(run(noisy, 3), run(noisy, 3));
    assert_ne!(run(noisy, 3), run(noisy, 4));
    assert_ne!(run(noisy, 3)[337], exact[337]);
    assert_eq!(
        exact,
        run(LidarConfig::default(), 2),
        "σ = 0 ignores the seed"
    );
    assert_eq!(run(noisy, 3)[0], 1.0, "no return stays 1.0 under noise");
}

#[test]
fn bad_config_and_buffer_are_errors() {
    let bad = LidarConfig {
        rays: 1,
        ..Default::default()
    };
    assert!(matches!(
        Lidar::new(bad, 0),
        Err(SensorError::InvalidConfig {
            field: "lidar.rays",
            ..
        })
    ));
    let bad = LidarConfig {
        max_range: -1.0,
        ..Default::default()
    };
    let err = Lidar::new(bad, 0).unwrap_err();
    assert!(err.to_string().contains("lidar.max_range"), "{err}");
    let scene = ground(|_| 0.0);
    let mut lidar = Lidar::new(LidarConfig::default(), 0).unwrap();
    let mut short = vec![0.0; 10];
    assert_eq!(
        lidar.scan(&scene, &Pose::identity(), &mut short),
        Err(SensorError::BufferLength {
            what: "lidar",
            expected: 675,
            got: 10
        })
    );
}

#[test]
fn scan_equals_one_ray_cast_per_beam_on_bumpy_terrain() {
    // The scan cuts the terrain with the beam plane; it must find exactly the hit
    // an independent ray cast finds, for tilted poses all over a bumpy map.
    let scene = Scene::new(Arc::new(common::bumpy(256, 100.0 / 255.0)));
    let hf = &scene.terrain;
    let cfg = LidarConfig {
        fov: std::f32::consts::TAU,
        rays: 721,
        ..Default::default()
    };
    for (cfg, label) in [(LidarConfig::default(), "default"), (cfg, "full circle")] {
        let mut lidar = Lidar::new(cfg, 0).unwrap();
        let mut out = vec![0.0; cfg.rays];
        let (mut hits, mut misses, mut worst, mut loose) = (0, 0, 0.0f32, 0);
        for k in 0..40 {
            let a = k as f32 * 0.77;
            let (x, y) = (45.0 * (1.3 * a).sin(), 45.0 * (0.7 * a).cos());
            let tilt = Rotation::from_euler(
                parry3d::glamx::EulerRot::ZYX,
                a,
                0.3 * a.sin(),
                0.4 * a.cos(),
            );
            let pose = Pose::from_parts(Vector::new(x, y, hf.height_at(x, y) + 0.1), tilt);
            lidar.scan(&scene, &pose, &mut out).unwrap();
            let sensor = pose * cfg.mount;
            for (i, &r) in out.iter().enumerate() {
                let (s, c) = cfg.beam_yaw(i).sin_cos();
                let d = sensor.rotation * Vector::new(c, s, 0.0);
                match cast_ray(hf, sensor.translation, d, cfg.max_range) {
                    Some(t) => {
                        hits += 1;
                        let err = (r * cfg.max_range - t).abs();
                        worst = worst.max(err);
                        loose += (err > 1e-4) as usize;
                        // Beams grazing the ground amplify rounding; 2 mm is still far below a cell.
                        assert!(err < 2e-3, "{label} pose {k} beam {i}: {} vs {t}", r * 30.0);
                    }
                    None => {
                        misses += 1;
                        assert_eq!(r, 1.0, "{label} pose {k} beam {i}");
                    }
                }
            }
        }
        eprintln!("{label}: {hits} hits, {misses} misses, worst {worst:e} m, {loose} over 0.1 mm");
        assert!(
            hits > 1000 && misses > 1000,
            "{label}: {hits} hits, {misses} misses"
        );
        assert!(
            loose * 1000 < hits,
            "{label}: {loose} of {hits} hits off by over 0.1 mm"
        );
    }
}
