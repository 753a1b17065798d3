//! [`Sim`]: one world, its sensor rig and a route of goalpoints — what an environment
//! steps, observes, snapshots and predicts with.
//!
//! Sensor noise is drawn from streams seeded by `(sensor_seed, step)`, so an observation
//! is a pure function of the simulation state: observing twice gives the same values, and
//! a restored snapshot observes exactly as the original did.

use std::sync::Arc;

use parry3d::math::Vector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sensors::{Camera, CameraConfig, Heightfield, Imu, Lidar, LidarConfig, Scene, Sphere};

use crate::action::IntoAction;
use crate::error::{check_range, Result, SimError};
use crate::robot;
use crate::snapshot::Snapshot;
use crate::state::{PhysicsEvent, RobotState};
use crate::world::{World, WorldConfig};

/// IMU gyro saturation (rad/s): ±2000 °/s.
pub const GYRO_RANGE: f32 = 34.906_586;
/// IMU accelerometer saturation (m/s²): ±16 g.
pub const ACCEL_RANGE: f32 = 156.906_5;

/// Wheel-odometry saturation `[v m/s, ω rad/s]`: twice the command limits. The motors
/// track eq. 2, so odometry stays near the (±2) command; only wheels driven past the
/// motors' torque limit (a fall, a steep descent) read more, and the clamp keeps those
/// inside the observation space, as the IMU's does.
pub const ODOMETRY_RANGE: [f32; 2] = [
    2.0 * robot::MAX_LINEAR_SPEED,
    2.0 * robot::MAX_ANGULAR_SPEED,
];

/// What a control step ended in, route progress included.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Event {
    /// Nothing notable.
    Running,
    /// A goalpoint other than the last was reached.
    Waypoint,
    /// The last goalpoint was reached.
    Success,
    /// The robot rolled over (terminal).
    Rollover,
    /// The robot made no progress while commanded to move (terminal).
    Stuck,
    /// The step limit was reached (truncation).
    Timeout,
}

impl Event {
    /// Lower-case name, as in the Python `info["event"]`.
    pub fn as_str(self) -> &'static str {
        match self {
            Event::Running => "running",
            Event::Waypoint => "waypoint",
            Event::Success => "success",
            Event::Rollover => "rollover",
            Event::Stuck => "stuck",
            Event::Timeout => "timeout",
        }
    }

    /// Whether the episode ends here by success or failure (not by timeout).
    pub fn is_terminal(self) -> bool {
        matches!(self, Event::Success | Event::Rollover | Event::Stuck)
    }
}

/// Everything that configures a [`Sim`] besides its terrain and route.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Physics and robot settings.
    pub world: WorldConfig,
    /// LiDAR settings.
    pub lidar: LidarConfig,
    /// Camera settings.
    pub camera: CameraConfig,
    /// IMU noise σ (rad/s and m/s²); 0 turns it off.
    pub imu_noise: f32,
    /// Seed of the sensor-noise streams.
    pub sensor_seed: u64,
    /// A goalpoint counts as reached within this planar distance (m).
    pub reach_radius: f32,
    /// Step limit of an episode; reaching it reports [`Event::Timeout`].
    pub max_steps: u64,
    /// Radius of the green goal spheres the camera sees (m).
    pub goal_marker_radius: f32,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            lidar: LidarConfig::default(),
            camera: CameraConfig::default(),
            imu_noise: 0.005,
            sensor_seed: 0,
            reach_radius: 1.0,
            max_steps: 2000,
            goal_marker_radius: 0.3,
        }
    }
}

impl SimConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        self.world.validate()?;
        self.lidar.validate().map_err(SimError::from)?;
        self.camera.validate().map_err(SimError::from)?;
        check_range("imu_noise", self.imu_noise, 0.0, 10.0)?;
        check_range("reach_radius", self.reach_radius, 0.01, 100.0)?;
        check_range("goal_marker_radius", self.goal_marker_radius, 0.0, 10.0)?;
        if self.max_steps == 0 {
            return Err(SimError::Config {
                field: "max_steps",
                message: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// One observation: every modality in the layout the Python side exposes.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// RGB, channel-first `(3, height, width)`, row-major.
    pub camera: Vec<u8>,
    /// `rays` normalised ranges in [0, 1] (1 = no return).
    pub lidar: Vec<f32>,
    /// `[ωx, ωy, ωz, ax, ay, az]` in the body frame.
    pub imu: [f32; 6],
    /// Distance (m) and heading (rad, in [−π, π]) to the current goalpoint.
    pub goal: [f32; 2],
    /// Proprioception ([`Sim::proprio`]): `[v_odom, ω_odom, v_prev, ω_prev]`.
    pub proprio: [f32; 4],
}

/// Route progress: part of every snapshot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Progress {
    reached: usize,
    last_event: Event,
}

/// The world, its sensors and its route.
pub struct Sim {
    world: World,
    scene: Scene,
    lidar: Lidar,
    camera: Camera,
    imu: Imu,
    config: SimConfig,
    goals: Vec<[f32; 2]>,
    progress: Progress,
}

/// A [`Sim`]'s whole mutable state (physics, detectors, route progress); the terrain is shared.
#[derive(Clone)]
pub struct SimSnapshot {
    world: Snapshot,
    progress: Progress,
}

impl SimSnapshot {
    /// Control step at which the snapshot was taken.
    pub fn step(&self) -> u64 {
        self.world.step()
    }
}

impl Sim {
    /// Builds a simulation on `terrain` with the robot at `start = [x, y, yaw]` and a route
    /// through `goals` (world x, y in metres, in order).
    pub fn new(
        terrain: Arc<Heightfield>,
        start: [f32; 3],
        goals: Vec<[f32; 2]>,
        config: SimConfig,
    ) -> Result<Self> {
        config.validate()?;
        if goals.is_empty() {
            return Err(SimError::Config {
                field: "goalpoints",
                message: "need at least one goalpoint".into(),
            });
        }
        for g in &goals {
            let on_terrain = g[0].is_finite() && g[1].is_finite() && terrain.contains(g[0], g[1]);
            if !on_terrain {
                return Err(SimError::OffTerrain {
                    what: "goalpoint",
                    x: g[0],
                    y: g[1],
                });
            }
        }
        let lidar = Lidar::new(config.lidar, config.sensor_seed).map_err(SimError::from)?;
        let camera = Camera::new(config.camera).map_err(SimError::from)?;
        let imu = Imu::new(config.imu_noise, config.sensor_seed).map_err(SimError::from)?;
        let world = World::new(terrain.clone(), config.world.clone(), start)?;
        let mut sim = Self {
            world,
            scene: Scene::new(terrain),
            lidar,
            camera,
            imu,
            config,
            goals,
            progress: Progress {
                reached: 0,
                last_event: Event::Running,
            },
        };
        sim.update_goal_markers();
        Ok(sim)
    }

    /// Advances one 0.1 s control step holding `action = (v, ω)` and updates route progress.
    /// A non-finite action is an error and leaves the simulation untouched; raw values are
    /// checked by [`Action::new`](crate::Action::new), a checked [`Action`](crate::Action) is
    /// taken as it is.
    pub fn step(&mut self, action: impl IntoAction) -> Result<Event> {
        let physics = self.world.step(action.into_action()?)?;
        let event = match physics {
            PhysicsEvent::Rollover => Event::Rollover,
            PhysicsEvent::Stuck => Event::Stuck,
            PhysicsEvent::Running => self.advance_route(),
        };
        let event = if event == Event::Running && self.world.state().step >= self.config.max_steps {
            Event::Timeout
        } else {
            event
        };
        self.progress.last_event = event;
        Ok(event)
    }

    fn advance_route(&mut self) -> Event {
        if self.progress.reached >= self.goals.len() {
            return Event::Success;
        }
        let p = self.world.state().position;
        let g = self.goals[self.progress.reached];
        let d = ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2)).sqrt();
        if d > self.config.reach_radius {
            return Event::Running;
        }
        self.progress.reached += 1;
        self.update_goal_markers();
        if self.progress.reached == self.goals.len() {
            Event::Success
        } else {
            Event::Waypoint
        }
    }

    /// Green spheres for the goalpoints not reached yet, resting on the surface.
    fn update_goal_markers(&mut self) {
        let r = self.config.goal_marker_radius;
        let terrain = self.scene.terrain.clone();
        self.scene.spheres = self.goals[self.progress.reached.min(self.goals.len())..]
            .iter()
            .map(|g| Sphere {
                center: Vector::new(g[0], g[1], terrain.height_at(g[0], g[1]) + r),
                radius: r,
            })
            .collect();
    }

    /// Renders every sensor into `obs` (no allocation when its buffers already have the size).
    pub fn observe_into(&mut self, obs: &mut Observation) -> Result<()> {
        let (w, h) = (self.config.camera.width, self.config.camera.height);
        obs.camera.resize(3 * w * h, 0);
        obs.lidar.resize(self.config.lidar.rays, 0.0);
        self.observe_slices(
            &mut obs.camera,
            &mut obs.lidar,
            &mut obs.imu,
            &mut obs.goal,
            &mut obs.proprio,
        )
    }

    /// Renders every sensor into caller-provided slices: `camera` of `3·H·W` bytes
    /// (channel-first), `lidar` of `rays` values, then the IMU, goal and proprioception
    /// vectors.
    pub fn observe_slices(
        &mut self,
        camera: &mut [u8],
        lidar: &mut [f32],
        imu: &mut [f32; 6],
        goal: &mut [f32; 2],
        proprio: &mut [f32; 4],
    ) -> Result<()> {
        self.observe_all_but_camera(lidar, imu, goal, proprio)?;
        self.camera_frame()?
            .render_columns(0..self.config.camera.width, camera)
            .map_err(SimError::from)
    }

    /// The LiDAR, IMU, goal and proprioception vectors of [`Sim::observe_slices`],
    /// without the camera.
    pub fn observe_all_but_camera(
        &mut self,
        lidar: &mut [f32],
        imu: &mut [f32; 6],
        goal: &mut [f32; 2],
        proprio: &mut [f32; 4],
    ) -> Result<()> {
        let step = self.world.state().step;
        let pose = self.world.chassis_pose();
        self.lidar
            .set_rng(noise_stream(self.config.sensor_seed, step, 1));
        self.lidar
            .scan(&self.scene, &pose, lidar)
            .map_err(SimError::from)?;
        let (gyro, force) = self.world.imu_mean();
        self.imu
            .set_rng(noise_stream(self.config.sensor_seed, step, 2));
        *imu = self.imu.read(gyro, force);
        // A real IMU saturates (the Jackal's: ±2000 °/s, ±16 g); so does ours, which also
        // keeps contact-impulse spikes inside the observation space.
        for (i, v) in imu.iter_mut().enumerate() {
            let limit = if i < 3 { GYRO_RANGE } else { ACCEL_RANGE };
            *v = v.clamp(-limit, limit);
        }
        *goal = self.goal_vector();
        *proprio = self.proprio();
        Ok(())
    }

    /// Proprioception, noise-free: `[v_odom, ω_odom, v_prev, ω_prev]` =
    /// - `v_odom` (m/s): forward speed from wheel odometry, `r_w`·mean of the four wheels'
    ///   spin rates ([`robot::wheel_odometry`]); what the wheels say, not how the chassis
    ///   moves, so a robot spinning its wheels in place reads the commanded speed here
    ///   while its IMU and LiDAR say it stands still;
    /// - `ω_odom` (rad/s, + = left): yaw rate from wheel odometry,
    ///   `r_w·(mean(right) − mean(left))/TRACK` (more than the gyro's in a skid-steer turn);
    ///   both odometry entries are clamped to ±[`ODOMETRY_RANGE`];
    /// - `v_prev` (m/s), `ω_prev` (rad/s): the action requested at the last step, as
    ///   checked and clamped to ±2 ([`World::last_action`]); zeros before the first step.
    ///
    /// A pure function of the state (snapshot, restore and predict reproduce it bit for bit).
    pub fn proprio(&self) -> [f32; 4] {
        let [v, omega] = robot::wheel_odometry(self.world.wheel_speeds());
        let [v_prev, omega_prev] = self.world.last_action();
        [
            v.clamp(-ODOMETRY_RANGE[0], ODOMETRY_RANGE[0]),
            omega.clamp(-ODOMETRY_RANGE[1], ODOMETRY_RANGE[1]),
            v_prev,
            omega_prev,
        ]
    }

    /// The camera's view of the current state, to render a range of its columns at a
    /// time ([`sensors::Frame::render_columns`]). Takes `&self`, so threads may render
    /// disjoint columns of one frame at once, each through its own `Frame`.
    pub fn camera_frame(&self) -> Result<sensors::Frame<'_>> {
        self.camera
            .frame(&self.scene, &self.world.chassis_pose())
            .map_err(SimError::from)
    }

    /// A fresh observation of the current state.
    pub fn observe(&mut self) -> Result<Observation> {
        let mut obs = self.empty_observation();
        self.observe_into(&mut obs)?;
        Ok(obs)
    }

    /// Zeroed buffers of the right sizes for [`Sim::observe_into`].
    pub fn empty_observation(&self) -> Observation {
        let (w, h) = (self.config.camera.width, self.config.camera.height);
        Observation {
            camera: vec![0; 3 * w * h],
            lidar: vec![0.0; self.config.lidar.rays],
            imu: [0.0; 6],
            goal: [0.0; 2],
            proprio: [0.0; 4],
        }
    }

    /// (distance, heading in [−π, π]) from the robot to the current goalpoint (the last
    /// one once the route is done).
    pub fn goal_vector(&self) -> [f32; 2] {
        let s = self.world.state();
        let g = self.goals[self.progress.reached.min(self.goals.len() - 1)];
        let (dx, dy) = (g[0] - s.position[0], g[1] - s.position[1]);
        let heading = wrap_angle(dy.atan2(dx) - s.rpy[2]);
        [(dx * dx + dy * dy).sqrt(), heading]
    }

    /// Rolls `horizon` control steps ahead holding `action`, observing each, then restores:
    /// the simulation is bit-identical afterwards. Returns `(observation, state, event)` per step.
    pub fn predict(
        &mut self,
        action: impl IntoAction,
        horizon: usize,
    ) -> Result<Vec<(Observation, RobotState, Event)>> {
        let action = action.into_action()?;
        let snap = self.snapshot();
        let result = (|| {
            let mut out = Vec::with_capacity(horizon);
            for _ in 0..horizon {
                let event = self.step(action)?;
                out.push((self.observe()?, self.world.state(), event));
                if event.is_terminal() {
                    break;
                }
            }
            Ok(out)
        })();
        self.restore(&snap);
        result
    }

    /// Captures the whole mutable state.
    pub fn snapshot(&self) -> SimSnapshot {
        SimSnapshot {
            world: self.world.snapshot(),
            progress: self.progress,
        }
    }

    /// Returns to a snapshot taken from this simulation.
    pub fn restore(&mut self, snap: &SimSnapshot) {
        self.world.restore(&snap.world);
        if self.progress.reached != snap.progress.reached {
            self.progress = snap.progress;
            self.update_goal_markers();
        }
        self.progress = snap.progress;
    }

    /// The robot's privileged state.
    pub fn state(&self) -> RobotState {
        self.world.state()
    }
    /// Goalpoints reached so far (the index of the current one).
    pub fn waypoint_index(&self) -> usize {
        self.progress.reached
    }
    /// Fraction of goalpoints reached.
    pub fn route_completion(&self) -> f32 {
        self.progress.reached as f32 / self.goals.len() as f32
    }
    /// The event of the last step.
    pub fn last_event(&self) -> Event {
        self.progress.last_event
    }
    /// The route's goalpoints.
    pub fn goals(&self) -> &[[f32; 2]] {
        &self.goals
    }
    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// The physics world (read-only).
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The static scene the sensors see.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}

/// A noise stream for `(seed, step, channel)`: observations are pure functions of state.
fn noise_stream(seed: u64, step: u64, channel: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(channel);
    rng.set_word_pos(u128::from(step) << 20);
    rng
}

/// Wraps an angle into [−π, π].
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    let mut x = (a + std::f32::consts::PI).rem_euclid(two_pi) - std::f32::consts::PI;
    if x < -std::f32::consts::PI {
        x += two_pi;
    }
    x
}
