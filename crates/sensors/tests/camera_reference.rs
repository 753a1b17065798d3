//! The camera's shortcuts (per-frame horizon bounds, column coherence) against
//! the straightforward renderer: one `cast_scene` per pixel, shaded the same way.

use parry3d::math::{Mat3, Pose, Rotation, Vector};
use sensors::{
    cast_scene, Camera, CameraConfig, HitKind, Scene, GOAL_COLOUR, GROUND_COLOURS, SKY_HORIZON,
    SKY_ZENITH,
};

mod common;

/// Shading constants, copied from `camera.rs` (private there).
const SUN: Vector = Vector::new(0.372_597_15, 0.279_447_86, 0.884_918_2);
const AMBIENT: f32 = 0.35;
const GOAL_AMBIENT: f32 = 0.8;

/// The bench's scene: 256 × 256 bumpy samples over 100 m, three goal spheres.
fn scene() -> Scene {
    common::bench_scene()
}

fn rgb(c: [u8; 3]) -> Vector {
    Vector::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// Renders pixel by pixel with `cast_scene` from 0 to the far plane. Also
/// flags the pixels whose ray grazes a sphere's silhouette, where the camera's unit-ray sphere test and
/// `cast_scene`'s general one may round to opposite answers. Counts the pixels
/// that see a sphere.
fn reference(cam: &Camera, scene: &Scene, body: &Pose) -> (Vec<u8>, Vec<bool>, usize) {
    let cfg = cam.config();
    let (w, h, far) = (cfg.width, cfg.height, cfg.max_range);
    let pose = *body * cfg.mount;
    let rot = Mat3::from_quat(pose.rotation);
    let o = pose.translation;
    let f = 0.5 * w as f32 / (0.5 * cfg.hfov).tan();
    let hf = &scene.terrain;
    let n = w * h;
    let mut out = vec![0u8; 3 * n];
    let mut grazing = vec![false; n];
    let mut on_spheres = 0;
    for row in 0..h {
        for col in 0..w {
            let px = col as f32 + 0.5 - 0.5 * w as f32;
            let py = row as f32 + 0.5 - 0.5 * h as f32;
            let d = rot * Vector::new(f, -px, -py).normalize();
            let (sh, sz) = (rgb(SKY_HORIZON), rgb(SKY_ZENITH));
            let sky = sh + (sz - sh) * d.z.clamp(0.0, 1.0);
            let c = match cast_scene(scene, o, d, far) {
                None => sky,
                Some(hit) => {
                    let (base, ambient) = match hit.kind {
                        HitKind::Terrain => {
                            let p = o + d * hit.t;
                            let class = hf.surface_at(p.x, p.y);
                            (rgb(GROUND_COLOURS[class as usize]), AMBIENT)
                        }
                        HitKind::Sphere(_) => {
                            on_spheres += 1;
                            (rgb(GOAL_COLOUR), GOAL_AMBIENT)
                        }
                    };
                    let lit = base * (ambient + (1.0 - ambient) * hit.normal.dot(SUN).max(0.0));
                    let fog = (hit.t / far).min(1.0).powi(2);
                    lit + (sky - lit) * fog
                }
            };
            let p = row * w + col;
            grazing[p] = scene.spheres.iter().any(|s| {
                // |r² − miss²| is the quadratic's discriminant, computed as
                // b² − c with b² ≈ |oc|²: f32 resolves it to a few ulp of |oc|².
                let oc = s.center - o;
                let miss2 = oc.cross(d).length_squared();
                (miss2 - s.radius * s.radius).abs() < 1e-6 * oc.length_squared()
            });
            out[p] = (c.x + 0.5) as i32 as u8;
            out[n + p] = (c.y + 0.5) as i32 as u8;
            out[2 * n + p] = (c.z + 0.5) as i32 as u8;
        }
    }
    (out, grazing, on_spheres)
}

/// Tiny deterministic generator (xorshift), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// The bench's 16 poses (body tilted to the ground normal) and `extra` random
/// ones: anywhere on the terrain, random heading, tilted to the ground plus up
/// to ±20° of extra roll and pitch.
fn poses(scene: &Scene, extra: usize) -> Vec<Pose> {
    let hf = &scene.terrain;
    let mut out = common::bench_poses(hf);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for _ in 0..extra {
        let (x, y) = (90.0 * rng.next() - 45.0, 90.0 * rng.next() - 45.0);
        let yaw = std::f32::consts::TAU * rng.next();
        let (roll, pitch) = (0.7 * rng.next() - 0.35, 0.7 * rng.next() - 0.35);
        let tilt = Rotation::from_rotation_arc(Vector::Z, hf.normal_at(x, y));
        let p = Vector::new(x, y, hf.height_at(x, y) + 0.1 + 0.5 * rng.next());
        let r = tilt
            * Rotation::from_rotation_z(yaw)
            * Rotation::from_rotation_y(pitch)
            * Rotation::from_rotation_x(roll);
        out.push(Pose::from_parts(p, r));
    }
    out
}

/// Pixels (of `n`) whose colour differs, and the largest channel difference,
/// leaving out the `skip` ones.
fn diff(a: &[u8], b: &[u8], skip: &[bool], n: usize) -> (usize, u8) {
    let (mut count, mut worst) = (0, 0);
    for p in (0..n).filter(|&p| !skip[p]) {
        let d = (0..3)
            .map(|c| a[c * n + p].abs_diff(b[c * n + p]))
            .max()
            .unwrap();
        count += (d > 0) as usize;
        worst = worst.max(d);
    }
    (count, worst)
}

#[test]
fn render_matches_per_pixel_cast_scene() {
    let scene = scene();
    let cams = [
        Camera::new(CameraConfig::default()).unwrap(),
        // A level mount and a wide, non-square one: other slopes along the columns.
        Camera::new(CameraConfig {
            mount: Pose::translation(0.2, 0.0, 0.3),
            ..Default::default()
        })
        .unwrap(),
        Camera::new(CameraConfig {
            width: 80,
            height: 48,
            hfov: 2.0,
            mount: Pose::from_parts(Vector::new(0.2, 0.0, 0.6), Rotation::from_rotation_y(0.4)),
            max_range: 40.0,
        })
        .unwrap(),
    ];
    let poses = poses(&scene, 40);
    let (mut shade, mut other, mut pixels, mut on_spheres) = (0, 0, 0, 0);
    for cam in &cams {
        let n = cam.config().width * cam.config().height;
        let mut img = vec![0u8; 3 * n];
        for (k, pose) in poses.iter().enumerate() {
            cam.render(&scene, pose, &mut img).unwrap();
            let (want, grazing, seen) = reference(cam, &scene, pose);
            on_spheres += seen;
            let (count, d) = diff(&img, &want, &grazing, n);
            assert!(count <= 1, "pose {k}: {count} pixels differ, by up to {d}");
            if d == 1 {
                shade += count;
            } else if d > 1 {
                other += count;
            }
            pixels += n;
        }
    }
    eprintln!("of {pixels} pixels, {shade} differ by one shade and {other} by more; {on_spheres} see a sphere");
    // The goal spheres' pixel boxes are exercised too.
    assert!(on_spheres > 200, "only {on_spheres} sphere pixels");
    // The camera starts each ray at its horizon bound and `cast_scene` at 0, so
    // the two split a ray at different, differently rounded cell-edge
    // parameters. That may flip a pixel by one shade of fog, or, for a ray that
    // grazes a ridge or lands on the edge between two samples' surface classes,
    // turn it into the neighbouring colour. Both are rare (2 + 2 of the 673 792
    // pixels here); anything more is a real difference.
    assert!(
        shade * 20_000 <= pixels,
        "{shade} of {pixels} pixels differ by one shade"
    );
    assert!(
        other * 100_000 <= pixels,
        "{other} of {pixels} pixels differ by more"
    );
}

/// 160 frames of the bench's scene and poses, for instruction counts:
/// `valgrind --tool=cachegrind <test binary> --ignored --exact profile_frames`.
#[test]
#[ignore]
fn profile_frames() {
    let scene = scene();
    let poses = poses(&scene, 0);
    let cam = Camera::new(CameraConfig::default()).unwrap();
    let mut img = vec![0u8; cam.buffer_len()];
    let mut sum = 0u64;
    for k in 0..160 {
        cam.render(&scene, &poses[k % 16], &mut img).unwrap();
        sum += img.iter().map(|&b| b as u64).sum::<u64>();
    }
    std::hint::black_box(sum);
}

#[test]
fn column_ranges_render_exactly_the_whole_frames_columns() {
    let scene = scene();
    // 80 columns: ranges of 1, 16 and 47, one crossing where a 64-wide strip ends.
    let cam = Camera::new(CameraConfig {
        width: 80,
        height: 48,
        ..Default::default()
    })
    .unwrap();
    let (w, h) = (80, 48);
    let mut whole = vec![0u8; 3 * w * h];
    for pose in poses(&scene, 10) {
        cam.render(&scene, &pose, &mut whole).unwrap();
        // One frame for all ranges (its horizon bounds filled by the earlier ones),
        // and a fresh frame per range: both must give the whole frame's pixels.
        let mut shared = cam.frame(&scene, &pose).unwrap();
        for cols in [0..1, 1..17, 17..64, 33..80, 0..80] {
            let wc = cols.len();
            let mut part = vec![0u8; 3 * h * wc];
            let mut fresh = cam.frame(&scene, &pose).unwrap();
            for frame in [&mut shared, &mut fresh] {
                frame.render_columns(cols.clone(), &mut part).unwrap();
                for ch in 0..3 {
                    for row in 0..h {
                        let got = &part[(ch * h + row) * wc..][..wc];
                        let want = &whole[(ch * h + row) * w + cols.start..][..wc];
                        assert_eq!(got, want, "cols {cols:?}, channel {ch}, row {row}");
                    }
                }
            }
        }
    }
    let mut buf = vec![0u8; 3 * h * 80];
    let mut frame = cam.frame(&scene, &Pose::identity()).unwrap();
    for bad in [5..5, 70..81] {
        assert!(frame.render_columns(bad, &mut buf).is_err());
    }
}
