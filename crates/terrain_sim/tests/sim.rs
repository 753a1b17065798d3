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
