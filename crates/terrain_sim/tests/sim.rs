//! `Sim` = world + sensors + route: IMU against mechanics, predict() leaves no trace,
//! observations are pure functions of state, and route events fire where they should.

use std::sync::Arc;

use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Event, Heightfield, Observation, RobotState, Sim, SimConfig};

fn flat() -> Arc<Heightfield> {
    Arc::new(Heightfield::flat(161, 161, 0.25, 0.0).unwrap())
}

fn quiet() -> SimConfig {
    SimConfig {
        imu_noise: 0.0,
        ..SimConfig::default()
    }
}

fn bits(s: &RobotState) -> Vec<u32> {
    s.position
        .iter()
        .chain(&s.quaternion)
        .chain(&s.lin_vel_body)
        .chain(&s.ang_vel_body)
        .chain(&s.wheel_speeds)
        .map(|v| v.to_bits())
        .collect()
}

fn obs_bits(o: &Observation) -> (Vec<u8>, Vec<u32>) {
    let floats = o
        .lidar
        .iter()
        .chain(&o.imu)
        .chain(&o.goal)
        .chain(&o.proprio)
        .map(|v| v.to_bits())
        .collect();
    (o.camera.clone(), floats)
}

#[test]
fn imu_at_rest_reads_gravity_and_no_rotation() {
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[10.0, 0.0]], quiet()).unwrap();
    for _ in 0..20 {
        sim.step([0.0, 0.0]).unwrap();
    }
    let imu = sim.observe().unwrap().imu;
    for (axis, w) in imu[..3].iter().enumerate() {
        assert!(w.abs() < 1e-3, "gyro[{axis}] = {w} rad/s at rest");
    }
    assert!(imu[0..2].iter().all(|w| w.abs() < 1e-3));
    assert!(
        imu[3].abs() < 0.05 && imu[4].abs() < 0.05,
        "horizontal force {imu:?}"
    );
    assert!(
        (imu[5] - 9.81).abs() < 0.05,
        "specific force z = {} (expect +9.81)",
        imu[5]
    );
}

#[test]
fn imu_gyro_reads_the_spin_rate() {
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[10.0, 0.0]], quiet()).unwrap();
    for _ in 0..30 {
        sim.step([0.0, 1.0]).unwrap();
    }
    let obs = sim.observe().unwrap();
    let yaw_rate = sim.state().ang_vel_body[2];
    // The gyro is the mean body rate over the step: it must match the physics' own rate
    // and be close to the command (skid-steer slip makes the turn a little slower).
    assert!(
        (obs.imu[2] - yaw_rate).abs() < 0.05,
        "gyro {} vs body {}",
        obs.imu[2],
        yaw_rate
    );
    assert!(
        obs.imu[2] > 0.6 && obs.imu[2] < 1.1,
        "gyro z = {} for ω = 1",
        obs.imu[2]
    );
}

#[test]
fn proprio_driving_straight_reads_the_command() {
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[15.0, 0.0]], quiet()).unwrap();
    assert_eq!(
        sim.observe().unwrap().proprio,
        [0.0; 4],
        "at rest before any step"
    );
    for _ in 0..30 {
        sim.step([1.0, 0.0]).unwrap();
    }
    let p = sim.observe().unwrap().proprio;
    eprintln!("proprio driving straight at 1 m/s: {p:?}");
    // Steady state on flat ground: the motors track eq. 2's 1/0.098 = 10.204 rad/s on every
    // wheel, so odometry gives v = 0.098·10.204 = 1 and ω = 0; the chassis really moves at it.
    assert!((p[0] - 1.0).abs() < 0.02, "odometry v {p:?}");
    assert!(p[1].abs() < 0.02, "odometry ω {p:?}");
    assert!((sim.state().lin_vel_body[0] - p[0]).abs() < 0.05, "{p:?}");
    assert_eq!(p[2..], [1.0, 0.0], "previous action");
}

#[test]
fn proprio_spinning_in_place_reads_the_yaw_command_with_its_sign() {
    for omega in [1.0f32, -1.0] {
        let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[15.0, 0.0]], quiet()).unwrap();
        for _ in 0..30 {
            sim.step([0.0, omega]).unwrap();
        }
        let p = sim.observe().unwrap().proprio;
        let gyro = sim.state().ang_vel_body[2];
        eprintln!("proprio spinning at ω = {omega}: {p:?}, body yaw rate {gyro}");
        // Left wheels back, right ones forward at ω·d/2/r_w = 1.9163 rad/s for ω = +1: odometry
        // gives v = 0 and ω = 0.098·(1.9163 + 1.9163)/0.37559 = +1 (turning left, like the gyro,
        // which reads less: skid-steer slip, ≈ 0.76 here, is what odometry cannot see).
        assert!(p[0].abs() < 0.02, "odometry v {p:?} for ω = {omega}");
        assert!(
            (p[1] - omega).abs() < 0.05,
            "odometry ω {p:?} for ω = {omega}"
        );
        assert_eq!(p[1].signum(), gyro.signum(), "{p:?}");
        assert_eq!(p[2..], [0.0, omega], "previous action");
    }
}

#[test]
fn proprio_previous_action_is_the_clamped_action_just_stepped() {
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[15.0, 0.0]], quiet()).unwrap();
    for a in [[0.5, 0.25], [3.0, -7.0], [-1.25, 0.0]] {
        sim.step(a).unwrap();
        let want = [a[0].clamp(-2.0, 2.0), a[1].clamp(-2.0, 2.0)];
        assert_eq!(sim.observe().unwrap().proprio[2..], want);
        assert_eq!(sim.proprio()[2..], want);
    }
    // A rejected action steps nothing and leaves the previous one.
    assert!(sim.step([f32::NAN, 0.0]).is_err());
    assert_eq!(sim.proprio()[2..], [-1.25, 0.0]);
}

#[test]
fn proprio_restores_and_predicts_bit_exactly() {
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[15.0, 0.0]], quiet()).unwrap();
    for i in 0..10 {
        sim.step([1.0, 0.5 * (i as f32).sin()]).unwrap();
    }
    let snap = sim.snapshot();
    let before = sim.proprio().map(f32::to_bits);
    for _ in 0..5 {
        sim.step([-1.5, 1.5]).unwrap();
    }
    assert_ne!(sim.proprio().map(f32::to_bits), before);
    sim.restore(&snap);
    assert_eq!(sim.proprio().map(f32::to_bits), before);
    // predict holds its action, so every predicted step's previous action is that action.
    let predicted = sim.predict([0.75, -0.5], 4).unwrap();
    for (obs, _, _) in &predicted {
        assert_eq!(obs.proprio[2..], [0.75, -0.5]);
    }
    assert_eq!(sim.proprio().map(f32::to_bits), before);
    // A restored snapshot taken before any step reads zeros again (the autoreset of VecSim).
    let mut fresh = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[15.0, 0.0]], quiet()).unwrap();
    let start = fresh.snapshot();
    fresh.step([1.0, 1.0]).unwrap();
    fresh.restore(&start);
    assert_eq!(fresh.proprio().map(f32::to_bits), [0u32; 4]);
}

#[test]
fn imu_noise_is_seeded_and_zero_sigma_is_exact() {
    let noisy = SimConfig {
        imu_noise: 0.05,
        sensor_seed: 9,
        ..SimConfig::default()
    };
    let run = |cfg: SimConfig| {
        let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[10.0, 0.0]], cfg).unwrap();
        sim.step([0.5, 0.1]).unwrap();
        sim.observe().unwrap().imu
    };
    assert_eq!(run(noisy.clone()), run(noisy.clone()));
    let exact = run(quiet());
    assert_ne!(run(noisy), exact);
}

#[test]
fn observing_twice_gives_identical_observations() {
    let cfg = SimConfig {
        imu_noise: 0.01,
        lidar: sensors::LidarConfig {
            noise_std: 0.02,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[10.0, 0.0]], cfg).unwrap();
    sim.step([1.0, 0.0]).unwrap();
    assert_eq!(
        obs_bits(&sim.observe().unwrap()),
        obs_bits(&sim.observe().unwrap())
    );
}

#[test]
fn predict_leaves_the_sim_bit_identical_and_matches_step() {
    let terrain = Arc::new(
        generate(
            4,
            &TerrainConfig {
                size: 40.0,
                difficulty: 0.7,
                ..TerrainConfig::default()
            },
        )
        .unwrap(),
    );
    let mut sim = Sim::new(
        terrain,
        [0.0, 0.0, 0.3],
        vec![[8.0, 3.0]],
        SimConfig::default(),
    )
    .unwrap();
    for i in 0..15 {
        sim.step([1.2, 0.3 * (i as f32 * 0.7).sin()]).unwrap();
    }
    let before = (bits(&sim.state()), obs_bits(&sim.observe().unwrap()));
    let predicted = sim.predict([1.5, -0.4], 3).unwrap();
    assert_eq!(predicted.len(), 3);
    assert_eq!(
        (bits(&sim.state()), obs_bits(&sim.observe().unwrap())),
        before
    );

    // The first predicted step is exactly what stepping produces now, and so are the rest.
    for (obs, state, event) in &predicted {
        let e = sim.step([1.5, -0.4]).unwrap();
        assert_eq!(e, *event);
        assert_eq!(bits(&sim.state()), bits(state));
        assert_eq!(obs_bits(&sim.observe().unwrap()), obs_bits(obs));
    }
}

#[test]
fn driving_through_goalpoints_reports_waypoint_then_success() {
    let mut sim = Sim::new(
        flat(),
        [0.0, 0.0, 0.0],
        vec![[3.0, 0.0], [6.0, 0.0]],
        quiet(),
    )
    .unwrap();
    let mut events = vec![];
    for _ in 0..100 {
        let e = sim.step([1.0, 0.0]).unwrap();
        if e != Event::Running {
            events.push(e);
        }
        if e == Event::Success {
            break;
        }
    }
    assert_eq!(events, vec![Event::Waypoint, Event::Success]);
    assert_eq!(sim.route_completion(), 1.0);
    // Goal vector: the robot sits within the reach radius of the last goalpoint.
    assert!(sim.goal_vector()[0] <= 1.0);
}

#[test]
fn goal_vector_is_distance_and_wrapped_heading() {
    let sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[-4.0, -3.0]], quiet()).unwrap();
    let [d, heading] = sim.goal_vector();
    assert!((d - 5.0).abs() < 0.05, "distance {d}");
    let expect = (-3.0f32).atan2(-4.0); // behind and to the right: about −143°
    assert!(
        (heading - expect).abs() < 0.02,
        "heading {heading} vs {expect}"
    );
}

#[test]
fn timeout_fires_at_max_steps() {
    let cfg = SimConfig {
        max_steps: 5,
        ..quiet()
    };
    let mut sim = Sim::new(flat(), [0.0, 0.0, 0.0], vec![[10.0, 0.0]], cfg).unwrap();
    let events: Vec<Event> = (0..5).map(|_| sim.step([0.0, 0.0]).unwrap()).collect();
    assert_eq!(events[3], Event::Running);
    assert_eq!(events[4], Event::Timeout);
}

#[test]
fn off_terrain_goal_and_bad_config_are_errors() {
    assert!(Sim::new(flat(), [0.0, 0.0, 0.0], vec![[500.0, 0.0]], quiet()).is_err());
    assert!(Sim::new(flat(), [0.0, 0.0, 0.0], vec![], quiet()).is_err());
    let bad = SimConfig {
        reach_radius: -1.0,
        ..quiet()
    };
    assert!(Sim::new(flat(), [0.0, 0.0, 0.0], vec![[5.0, 0.0]], bad).is_err());
}
