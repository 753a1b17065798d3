//! Validation of the Jackal physics against hand-computed truth (issue 2's list).
//!
//! Run with `--nocapture` to see each measured figure.

use std::f32::consts::PI;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::Vector;
use terrain_sim::robot::{self, BASE_HEIGHT, CHASSIS_SIZE, TRACK};
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Heightfield, PhysicsEvent, SimError, World, WorldConfig};

const STEPS_PER_S: usize = 10;

/// A square grid of `n × n` samples at `cell` m with heights `f(x, y)`.
fn grid(n: usize, cell: f32, f: impl Fn(f32, f32) -> f32) -> Arc<Heightfield> {
    let flat = Heightfield::flat(n, n, cell, 0.0).unwrap();
    let mut h = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            h.push(f(flat.x_of_col(c), flat.y_of_row(r)));
        }
    }
    Arc::new(Heightfield::new(n, n, cell, h).unwrap())
}

fn flat() -> Arc<Heightfield> {
    grid(161, 0.25, |_, _| 0.0) // 40 m × 40 m
}

fn world(terrain: Arc<Heightfield>, config: WorldConfig, start: [f32; 3]) -> World {
    World::new(terrain, config, start).unwrap()
}

fn drive(w: &mut World, action: [f32; 2], seconds: f32) -> Vec<PhysicsEvent> {
    let n = (seconds * STEPS_PER_S as f32).round() as usize;
    (0..n).map(|_| w.step(action).unwrap()).collect()
}

fn xy(w: &World) -> [f32; 2] {
    let p = w.state().position;
    [p[0], p[1]]
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn wrap(a: f32) -> f32 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Angle (rad) between the body z axis and a unit vector.
fn tilt_from(w: &World, n: [f32; 3]) -> f32 {
    let up = w.chassis_pose().rotation * Vector::Z;
    (up.x * n[0] + up.y * n[1] + up.z * n[2])
        .clamp(-1.0, 1.0)
        .acos()
}

// ---------------------------------------------------------------- frames and mapping

/// A 1 m × 1 m plateau 0.5 m high around grid index (row 30, col 50) of a 81 × 81 grid at
/// 0.1 m: by our convention that is x = (50 − 40)·0.1 = +1.0, y = (30 − 40)·0.1 = −1.0.
/// The robot started there settles on the plateau, `BASE_HEIGHT` above *our* grid's height —
/// it would fall to 0 under a transposed or mirrored mapping into rapier.
#[test]
fn array_index_maps_to_world_xy_in_the_physics() {
    let n = 81;
    let mut h = vec![0.0; n * n];
    for r in 25..=35 {
        for c in 45..=55 {
            h[r * n + c] = 0.5;
        }
    }
    let hf = Arc::new(Heightfield::new(n, n, 0.1, h).unwrap());
    let (x, y) = (hf.x_of_col(50), hf.y_of_row(30));
    assert!((x - 1.0).abs() < 1e-6 && (y + 1.0).abs() < 1e-6);
    let mut w = world(hf.clone(), WorldConfig::default(), [x, y, 0.0]);
    assert!((w.surface_height(x, y).unwrap() - 0.5).abs() < 1e-6);
    assert!(w.surface_height(x, -y).unwrap().abs() < 1e-6);
    assert!(w.surface_height(y, x).unwrap().abs() < 1e-6);
    drive(&mut w, [0.0, 0.0], 2.0);
    let z = w.state().position[2];
    eprintln!("plateau: base z = {z:.4} (expect 0.5 + {BASE_HEIGHT})");
    assert!(
        (z - hf.height_at(x, y) - BASE_HEIGHT).abs() < 0.01,
        "z = {z}"
    );
}

#[test]
fn imu_reads_gravity_reaction_at_rest() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, 0.0, 0.0]);
    drive(&mut w, [0.0, 0.0], 2.0);
    let (g, a) = w.imu_mean();
    eprintln!("imu at rest: gyro {g:?}, specific force {a:?}");
    assert!(g.iter().all(|v| v.abs() < 1e-3), "{g:?}");
    assert!(
        a[0].abs() < 0.05 && a[1].abs() < 0.05 && (a[2] - 9.81).abs() < 0.05,
        "{a:?}"
    );
}

/// In a steady left turn the IMU reads the yaw rate on +z (equal to the heading change per
/// step) and the centripetal specific force on +y (toward the centre, ≈ v·ω_z).
#[test]
fn imu_in_a_steady_turn() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, -3.0, 0.0]);
    drive(&mut w, [1.0, 0.5], 3.0);
    let yaw0 = w.state().rpy[2];
    w.step([1.0, 0.5]).unwrap();
    let s = w.state();
    let (g, a) = w.imu_mean();
    let yaw_rate = wrap(s.rpy[2] - yaw0) / 0.1;
    let centripetal = s.lin_vel_body[0] * yaw_rate;
    eprintln!("imu in turn: gyro z {:.4} vs heading rate {yaw_rate:.4}; a_y {:.4} vs v·ω {centripetal:.4}", g[2], a[1]);
    assert!(
        (g[2] - yaw_rate).abs() < 0.02 * yaw_rate,
        "{g:?} vs {yaw_rate}"
    );
    assert!(
        a[1] > 0.0 && (a[1] - centripetal).abs() < 0.15 * centripetal,
        "{a:?} vs {centripetal}"
    );
    assert!((a[2] - 9.81).abs() < 0.1, "{a:?}");
}

// ---------------------------------------------------------------- flat ground driving

/// v = 1 m/s for 5 s covers 5 m ± 10 % (the 20 m/s² ramp costs only 2.5 cm) with a heading
/// drift under 3°.
#[test]
fn straight_line_on_flat_ground() {
    let mut w = world(flat(), WorldConfig::default(), [-5.0, 0.0, 0.0]);
    let start = xy(&w);
    let yaw0 = w.state().rpy[2];
    drive(&mut w, [1.0, 0.0], 5.0);
    let d = dist(start, xy(&w));
    let drift = wrap(w.state().rpy[2] - yaw0).abs().to_degrees();
    let p = w.state().position;
    eprintln!(
        "straight: distance {d:.4} m, heading drift {drift:.4}°, end ({:.3}, {:.3})",
        p[0], p[1]
    );
    assert!((4.5..=5.5).contains(&d), "distance {d}");
    assert!(
        p[0] > start[0] + 4.5,
        "must drive along +x (body forward), got {p:?}"
    );
    assert!(drift < 3.0, "drift {drift}°");
}

/// v = 0, ω = 1 rad/s: yaw increases (counter-clockwise = left) and the centre stays within 0.3 m.
#[test]
fn spin_in_place_turns_left_about_the_centre() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, 0.0, 0.0]);
    let start = xy(&w);
    let mut yaw = 0.0;
    let mut last = w.state().rpy[2];
    let mut max_off: f32 = 0.0;
    for _ in 0..50 {
        w.step([0.0, 1.0]).unwrap();
        let now = w.state().rpy[2];
        yaw += wrap(now - last);
        last = now;
        max_off = max_off.max(dist(start, xy(&w)));
    }
    eprintln!(
        "spin: yaw after 5 s {yaw:.3} rad (commanded 5.0), centre moved at most {max_off:.4} m"
    );
    assert!(yaw > 1.0, "must turn left, turned {yaw}");
    assert!(max_off < 0.3, "centre moved {max_off}");
}

/// Least-squares circle through points: returns the radius (Kåsa fit).
fn circle_radius(pts: &[[f32; 2]]) -> f32 {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + p[0] as f64 / n, a.1 + p[1] as f64 / n)
    });
    let (mut suu, mut suv, mut svv, mut suuu, mut svvv, mut suvv, mut svuu) =
        (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let (u, v) = (p[0] as f64 - mx, p[1] as f64 - my);
        suu += u * u;
        suv += u * v;
        svv += v * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let b1 = 0.5 * (suuu + suvv);
    let b2 = 0.5 * (svvv + svuu);
    let det = suu * svv - suv * suv;
    let uc = (b1 * svv - b2 * suv) / det;
    let vc = (suu * b2 - suv * b1) / det;
    ((uc * uc + vc * vc + (suu + svv) / n).sqrt()) as f32
}

/// v = 1, ω = 0.5: the kinematic radius is 2 m; skid-steer slip widens it, to between 2 and
/// 4 m (the Jackal's controller assumes ~3 m).
#[test]
fn arc_radius_is_wider_than_kinematic() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, -3.0, 0.0]);
    drive(&mut w, [1.0, 0.5], 2.0); // settle into the turn
    let mut pts = Vec::new();
    for _ in 0..100 {
        w.step([1.0, 0.5]).unwrap();
        pts.push(xy(&w));
    }
    let r = circle_radius(&pts);
    let s = w.state();
    eprintln!(
        "arc: turning radius {r:.3} m (kinematic 2.0), speed {:.3} m/s, yaw rate {:.3} rad/s",
        s.lin_vel_body[0], s.ang_vel_body[2]
    );
    assert!((2.0..=4.0).contains(&r), "radius {r}");
    assert!(s.ang_vel_body[2] > 0.0);
}

/// Zero command for 10 s on flat ground: the chassis moves less than 1 cm.
#[test]
fn zero_command_holds_still() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, 0.0, 0.7]);
    let p0 = w.state().position;
    drive(&mut w, [0.0, 0.0], 10.0);
    let p = w.state().position;
    let d = ((p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2) + (p[2] - p0[2]).powi(2)).sqrt();
    eprintln!(
        "zero command: moved {:.5} m in 3-D ({:.6} m horizontally)",
        d,
        dist([p0[0], p0[1]], [p[0], p[1]])
    );
    assert!(d < 0.01, "moved {d}");
}

// ---------------------------------------------------------------- slopes

/// A plane rising along +x at `deg` degrees, 20 m × 20 m at 0.25 m.
fn slope(deg: f32) -> Arc<Heightfield> {
    let g = deg.to_radians().tan();
    grid(81, 0.25, move |x, _| g * x)
}

fn slope_normal(deg: f32) -> [f32; 3] {
    let t = deg.to_radians();
    [-t.sin(), 0.0, t.cos()]
}

/// Parked on a 15° slope facing up it (yaw 0) and across it (yaw 90°), zero command, 5 s:
/// slides < 0.2 m and reads pitch (up) or roll (across) of 15° ± 3°.
#[test]
fn parked_on_15_degree_slope() {
    for (yaw, name) in [(0.0f32, "facing up"), (PI / 2.0, "across")] {
        let mut w = world(slope(15.0), WorldConfig::default(), [0.0, 0.0, yaw]);
        let start = w.state().position;
        let events = drive(&mut w, [0.0, 0.0], 5.0);
        let s = w.state();
        let slide = dist([start[0], start[1]], [s.position[0], s.position[1]]);
        let [roll, pitch, _] = s.rpy.map(f32::to_degrees);
        eprintln!("15° slope {name}: slide {slide:.4} m, roll {roll:.2}°, pitch {pitch:.2}°");
        assert!(slide < 0.2, "{name}: slid {slide}");
        let angle = if yaw == 0.0 { -pitch } else { -roll }; // nose up = negative pitch; left (downhill) low = negative roll
        assert!((angle - 15.0).abs() <= 3.0, "{name}: angle {angle}");
        assert!(events.iter().all(|e| *e == PhysicsEvent::Running));
    }
}

/// On a 40° cross slope with friction 0.5 (tan 40° = 0.84 > 0.5) the robot does not stay
/// put: it slides more than 0.5 m in 5 s, or tips.
#[test]
fn forty_degree_cross_slope_slides_or_tips() {
    let mut w = world(slope(40.0), WorldConfig::default(), [0.0, 0.0, PI / 2.0]);
    let start = w.state().position;
    let events = drive(&mut w, [0.0, 0.0], 5.0);
    let s = w.state();
    let slide = dist([start[0], start[1]], [s.position[0], s.position[1]]);
    let tipped = events.contains(&PhysicsEvent::Rollover);
    eprintln!(
        "40° cross slope: slide {slide:.3} m, rollover {tipped}, roll {:.1}°",
        s.rpy[0].to_degrees()
    );
    assert!(slide > 0.5 || tipped, "stayed put: slide {slide}");
}

/// The static roll stability angle atan((TRACK/2) / h_cg) = atan(0.1878 / 0.1271) = 55.9°.
#[test]
fn static_stability_angle_by_hand() {
    let a = ((TRACK / 2.0) / robot::cg_height(robot::CHASSIS_MASS))
        .atan()
        .to_degrees();
    assert!((a - 55.9).abs() < 0.1, "{a}");
}

/// Parked across a 62° slope (past 55.9°) with friction 3 > tan 62° = 1.88, so it cannot
/// slide first: it rolls over — the body z leaves the slope normal by more than 60° — and
/// raises `Rollover`. At 45° (inside the stability angle) with the same friction it stays
/// upright on its wheels and raises nothing.
#[test]
fn past_the_stability_angle_it_rolls_over() {
    let cfg = WorldConfig {
        friction: 3.0,
        ..WorldConfig::default()
    };
    let mut w = world(slope(62.0), cfg.clone(), [0.0, 0.0, PI / 2.0]);
    let n = slope_normal(62.0);
    let mut max_tilt: f32 = 0.0;
    let mut rollover = false;
    for _ in 0..50 {
        rollover |= w.step([0.0, 0.0]).unwrap() == PhysicsEvent::Rollover;
        max_tilt = max_tilt.max(tilt_from(&w, n));
    }
    eprintln!(
        "62° cross slope: max tilt off the slope normal {:.1}°, rollover {rollover}",
        max_tilt.to_degrees()
    );
    assert!(rollover);
    assert!(
        max_tilt.to_degrees() > 60.0,
        "did not tip: {}",
        max_tilt.to_degrees()
    );

    let mut w = world(slope(45.0), cfg, [0.0, 0.0, PI / 2.0]);
    let start = xy(&w);
    let n = slope_normal(45.0);
    let mut max_tilt: f32 = 0.0;
    for _ in 0..50 {
        assert_eq!(w.step([0.0, 0.0]).unwrap(), PhysicsEvent::Running);
        max_tilt = max_tilt.max(tilt_from(&w, n));
    }
    let slide = dist(start, xy(&w));
    eprintln!(
        "45° cross slope, friction 3: max tilt {:.2}°, slide {slide:.4} m",
        max_tilt.to_degrees()
    );
    assert!(max_tilt.to_degrees() < 10.0);
}

/// Driving at 1 m/s into a 0.5 m step (≈ 5 wheel radii) 1.5 m ahead: the robot does not
/// climb it and raises `Stuck`. (Against 0.3–0.4 m walls the ball wheels, pressed at axle
/// height, can walk the nose up the wall and flip the robot backwards — a rollover, which is
/// physical for a wall contact above ~0.155 m; 0.5 m keeps this test about entrapment.)
#[test]
fn a_step_is_not_climbed_and_reports_stuck() {
    let step_x = 1.5;
    let hf = grid(201, 0.05, move |x, _| if x > step_x { 0.5 } else { 0.0 }); // 10 m × 10 m
    let mut w = world(hf, WorldConfig::default(), [0.0, 0.0, 0.0]);
    let mut first_stuck = None;
    let mut max_x: f32 = f32::MIN;
    for k in 0..150 {
        let ev = w.step([1.0, 0.0]).unwrap();
        assert_ne!(ev, PhysicsEvent::Rollover, "flipped at step {k}");
        max_x = max_x.max(w.state().position[0]);
        if ev == PhysicsEvent::Stuck && first_stuck.is_none() {
            first_stuck = Some(k as f32 / STEPS_PER_S as f32);
        }
    }
    let z = w.state().position[2];
    eprintln!("step: furthest base x {max_x:.3} (step at {step_x}), final z {z:.3}, stuck at {first_stuck:?} s");
    assert!(max_x < step_x, "climbed: x = {max_x}");
    assert!(z < 0.2, "climbed: z = {z}");
    assert!(first_stuck.is_some(), "never reported stuck");
}

// ---------------------------------------------------------------- robustness

/// The chassis box's eight corners in the world.
fn chassis_corners(w: &World) -> Vec<[f32; 3]> {
    let pose = w.chassis_pose();
    let [sx, sy, sz] = CHASSIS_SIZE;
    let mut out = Vec::new();
    for cx in [-0.5, 0.5] {
        for cy in [-0.5, 0.5] {
            for cz in [0.0, 1.0] {
                let p = pose.transform_point(Vector::new(cx * sx, cy * sy, cz * sz));
                out.push([p.x, p.y, p.z]);
            }
        }
    }
    out
}

/// 60 s of random actions (each held 0.5–2 s) on generated terrain at difficulty 1: every
/// step succeeds, the state stays finite, and no chassis corner ever sinks more than 2 cm
/// (contact compliance) below the physics surface.
#[test]
fn random_driving_on_rough_terrain_stays_sane() {
    let cfg = TerrainConfig {
        size: 60.0,
        cell_size: 0.25,
        difficulty: 1.0,
        walls: Vec::new(),
    };
    let hf = Arc::new(generate(11, &cfg).unwrap());
    let mut w = world(hf, WorldConfig::default(), [0.0, 0.0, 0.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut k = 0;
    let mut worst: f32 = f32::MAX;
    let mut events = [0usize; 3];
    while k < 600 {
        let a = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
        let hold = rng.random_range(5..20);
        for _ in 0..hold {
            let ev = w.step(a).unwrap();
            events[ev as usize] += 1;
            let s = w.state();
            assert!(
                s.position
                    .iter()
                    .chain(&s.quaternion)
                    .chain(&s.lin_vel_body)
                    .all(|v| v.is_finite()),
                "non-finite at step {k}"
            );
            for c in chassis_corners(&w) {
                if let Some(h) = w.surface_height(c[0], c[1]) {
                    worst = worst.min(c[2] - h);
                }
            }
            k += 1;
        }
    }
    let p = w.state().position;
    eprintln!("random 60 s: lowest corner clearance {worst:.4} m, end {p:?}, events [running, rollover, stuck] = {events:?}");
    assert!(worst > -0.02, "chassis sank {worst} below the surface");
}

/// NaN and infinite actions are errors and leave the world exactly as it was; finite
/// out-of-range actions are clamped to |v| ≤ 2, |ω| ≤ 2 (same trajectory as the bound).
#[test]
fn bad_actions_rejected_out_of_range_clamped() {
    let mut w = world(flat(), WorldConfig::default(), [0.0, 0.0, 0.0]);
    w.step([0.5, 0.5]).unwrap();
    let before = w.state();
    let imu = w.imu_mean();
    for bad in [
        [f32::NAN, 0.0],
        [0.0, f32::NAN],
        [f32::INFINITY, 0.0],
        [0.0, f32::NEG_INFINITY],
    ] {
        assert!(
            matches!(w.step(bad), Err(SimError::NonFiniteAction { .. })),
            "{bad:?}"
        );
        assert_eq!(w.state(), before);
        assert_eq!(w.imu_mean(), imu);
    }
    let snap = w.snapshot();
    drive(&mut w, [7.0, -9.0], 1.0);
    let clamped = w.state();
    w.restore(&snap);
    drive(&mut w, [2.0, -2.0], 1.0);
    assert_eq!(w.state(), clamped);
    w.restore(&snap);
    drive(&mut w, [1.9, -2.0], 1.0);
    assert_ne!(w.state(), clamped);
}

#[test]
fn bad_config_and_start_are_typed_errors() {
    let bad = WorldConfig {
        friction: -1.0,
        ..WorldConfig::default()
    };
    match World::new(flat(), bad, [0.0, 0.0, 0.0]) {
        Err(SimError::Config { field, .. }) => assert_eq!(field, "friction"),
        other => panic!("{:?}", other.err()),
    }
    let bad = WorldConfig {
        substeps: 0,
        ..WorldConfig::default()
    };
    assert!(matches!(
        World::new(flat(), bad, [0.0, 0.0, 0.0]),
        Err(SimError::Config {
            field: "substeps",
            ..
        })
    ));
    assert!(matches!(
        World::new(flat(), WorldConfig::default(), [25.0, 0.0, 0.0]),
        Err(SimError::OffTerrain { what: "start", .. })
    ));
    assert!(World::new(flat(), WorldConfig::default(), [f32::NAN, 0.0, 0.0]).is_err());
}

/// The chassis centre of mass is the URDF's (0.012, 0.002, 0.067) m in base_link.
#[test]
fn chassis_centre_of_mass_is_the_urdf_one() {
    let w = world(flat(), WorldConfig::default(), [0.0, 0.0, 0.0]);
    let com = w.chassis_com_body();
    let expect = robot::CHASSIS_COM;
    for i in 0..3 {
        assert!((com[i] - expect[i]).abs() < 1e-5, "{com:?}");
    }
}
