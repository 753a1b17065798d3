//! Camera against flat-ground geometry whose horizon is computed by hand.
use std::sync::Arc;

use parry3d::math::{Pose, Rotation, Vector};
use sensors::{
    Camera, CameraConfig, Heightfield, Scene, SensorError, Sphere, SKY_HORIZON, SKY_ZENITH,
};

const W: usize = 64;
const H: usize = 64;
/// Chassis origin height; the camera sits 0.3 m above it.
const BODY_Z: f32 = 0.1;

/// Flat ground, 401 × 401 samples at 0.25 m (x, y ∈ [−50, 50] m), all grass.
fn flat() -> Scene {
    Scene::new(Arc::new(Heightfield::flat(401, 401, 0.25, 0.0).unwrap()))
}

/// A camera mounted 0.2 m forward, 0.3 m up, looking along body x.
fn level_camera() -> Camera {
    Camera::new(CameraConfig {
        mount: Pose::translation(0.2, 0.0, 0.3),
        ..Default::default()
    })
    .unwrap()
}

fn render(cam: &Camera, scene: &Scene, pose: Pose) -> Vec<u8> {
    let mut out = vec![0; cam.buffer_len()];
    cam.render(scene, &pose, &mut out).unwrap();
    out
}

fn px(img: &[u8], row: usize, col: usize) -> [u8; 3] {
    let i = row * W + col;
    [img[i], img[W * H + i], img[2 * W * H + i]]
}

/// Sky pixels lie on the line from SKY_HORIZON to SKY_ZENITH (to rounding).
fn is_sky(p: [u8; 3]) -> bool {
    let (h, z) = (SKY_HORIZON.map(f32::from), SKY_ZENITH.map(f32::from));
    let s = ((h[0] - f32::from(p[0])) / (h[0] - z[0])).clamp(0.0, 1.0);
    (0..3).all(|c| (h[c] + (z[c] - h[c]) * s - f32::from(p[c])).abs() <= 1.5)
}

/// First row (from the top) in `col` that is not sky.
fn horizon_row(img: &[u8], col: usize) -> usize {
    (0..H).find(|&r| !is_sky(px(img, r, col))).unwrap_or(H)
}

fn at(z: f32, rot: Rotation) -> Pose {
    Pose::from_parts(Vector::new(0.0, 0.0, z), rot)
}

#[test]
fn level_camera_sees_sky_above_and_ground_below_the_middle_row() {
    let img = render(
        &level_camera(),
        &flat(),
        Pose::translation(0.0, 0.0, BODY_Z),
    );
    for col in 0..W {
        assert!(
            is_sky(px(&img, 0, col)),
            "top row col {col}: {:?}",
            px(&img, 0, col)
        );
        let g = px(&img, H - 1, col);
        assert!(
            !is_sky(g) && g[1] > g[0] && g[1] > g[2],
            "bottom row col {col}: {g:?} not grass"
        );
        // Rays through row 31 point up, through row 32 down: the horizon is at H/2.
        let r = horizon_row(&img, col);
        assert!((31..=33).contains(&r), "col {col}: horizon at row {r}");
    }
}

#[test]
fn pitching_down_moves_the_horizon_up() {
    let alpha = 10f32.to_radians();
    let img = render(
        &level_camera(),
        &flat(),
        at(BODY_Z, Rotation::from_rotation_y(alpha)),
    );
    // Horizon at the row whose ray rises by α: H/2 − f·tan α, f = (W/2)/tan(45°) = 32.
    let truth = H as f32 / 2.0 - 32.0 * alpha.tan(); // ≈ 26.4
    for col in [16, 31, 32, 48] {
        let r = horizon_row(&img, col) as f32;
        assert!(
            (r - truth).abs() <= 1.5,
            "col {col}: horizon {r}, expected {truth}"
        );
    }
    // The default mount pitches the camera down 10° as well.
    let default = Camera::new(CameraConfig::default()).unwrap();
    let img = render(&default, &flat(), Pose::translation(0.0, 0.0, BODY_Z));
    assert!(horizon_row(&img, 32) < 30);
}

#[test]
fn rolling_left_side_up_tilts_the_horizon_down_on_the_left() {
    let phi = 15f32.to_radians();
    let img = render(
        &level_camera(),
        &flat(),
        at(BODY_Z, Rotation::from_rotation_x(phi)),
    );
    // A pixel at offset px from the centre column is level where py = −px·tan φ
    // (py down from the centre): left columns see the horizon lower in the image.
    for col in [0, 16, 47, 63] {
        let offset = col as f32 + 0.5 - W as f32 / 2.0;
        let truth = H as f32 / 2.0 - offset * phi.tan();
        let r = horizon_row(&img, col) as f32;
        assert!(
            (r - truth).abs() <= 1.5,
            "col {col}: horizon {r}, expected {truth}"
        );
    }
    assert!(horizon_row(&img, 0) > horizon_row(&img, 63) + 10);
}

#[test]
fn goal_sphere_straight_ahead_is_green_at_the_centre() {
    let scene = flat().with_spheres(vec![Sphere {
        center: Vector::new(6.0, 0.0, 0.4),
        radius: 0.5,
    }]);
    let img = render(&level_camera(), &scene, Pose::translation(0.0, 0.0, BODY_Z));
    let green = |p: [u8; 3]| p[1] > 140 && p[0] < 110 && p[2] < 130;
    for (r, c) in [(31, 31), (31, 32), (32, 31), (32, 32)] {
        assert!(green(px(&img, r, c)), "({r},{c}) = {:?}", px(&img, r, c));
    }
    // The sphere subtends ±4.8°: ±2.7 px, so pixels 8 px off centre are not green.
    assert!(!green(px(&img, 31, 40)) && !green(px(&img, 31, 23)));
    let without = render(
        &level_camera(),
        &flat(),
        Pose::translation(0.0, 0.0, BODY_Z),
    );
    assert!(!green(px(&without, 31, 31)));
}

#[test]
fn bad_config_and_buffer_are_errors() {
    let bad = CameraConfig {
        width: 0,
        ..Default::default()
    };
    assert!(matches!(
        Camera::new(bad),
        Err(SensorError::InvalidConfig {
            field: "camera.width",
            ..
        })
    ));
    let bad = CameraConfig {
        hfov: 4.0,
        ..Default::default()
    };
    assert!(Camera::new(bad)
        .unwrap_err()
        .to_string()
        .contains("camera.hfov"));
    let cam = level_camera();
    let mut out = vec![0; 100];
    assert_eq!(
        cam.render(&flat(), &Pose::identity(), &mut out),
        Err(SensorError::BufferLength {
            what: "camera",
            expected: 3 * W * H,
            got: 100
        })
    );
}
