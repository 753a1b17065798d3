//! [`World`]: the rapier3d scene of one Jackal on one terrain, advanced one 0.1 s control
//! step at a time, and its [`WorldConfig`].
//!
//! Frames (docs/architecture.md): world ENU, z up; body = the Jackal's `base_link` (x forward, y
//! left, z up, origin at the centre of the chassis box's bottom face — see [`crate::robot`]).
//!
//! Physics: a dynamic chassis box (URDF mass, CoM and inertia) and four ball wheels, each on
//! a revolute joint about the body y axis driven by a torque-limited velocity motor; the
//! wheels touch only the terrain heightfield collider. Turning is skid-steer: the wheel
//! speeds of eq. 2 are all the robot is told, and slip, sliding and tipping come out of the
//! friction contacts.

use std::sync::Arc;

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use sensors::{Heightfield, ImuAccumulator};

use crate::action::IntoAction;
use crate::collider::{self, ROBOT_GROUP, TERRAIN_GROUP};
use crate::error::{check_range, Result, SimError};
use crate::events::{self, StuckDetector};
use crate::robot::{self, CommandLimiter};
use crate::state::{PhysicsEvent, RobotState};

/// Length of one control step (s): the world runs at 10 Hz.
pub const CONTROL_DT: f32 = 0.1;
/// Gravity (m/s², along −z).
pub const GRAVITY: f32 = 9.81;

/// How the wheels are attached to the chassis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum JointModel {
    /// Four impulse revolute joints (maximal coordinates, solved with the contacts). The
    /// default: its skid-steer turning matches the Jackal (see the crate's physics tests).
    #[default]
    Impulse,
    /// One reduced-coordinate multibody (chassis root + four revolute links): the axles
    /// cannot drift, but rapier solves multibody contact friction so loosely that the robot
    /// barely turns (v = 1, ω = 0.5 gives an 11 m radius instead of 2–4 m).
    Multibody,
}

/// Physical and detector parameters of a [`World`]. Build with `WorldConfig::default()`
/// and struct-update syntax; [`WorldConfig::validate`] names the first bad field.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldConfig {
    /// Coulomb friction of wheels, chassis and terrain (the pair uses the average, so this is
    /// the wheel–ground coefficient). Default 0.5; range [0, 10].
    pub friction: f32,
    /// Torque limit of each wheel motor (N·m). Default 4: enough for the Jackal's 45° climb
    /// grade (m·g·sin 45°·r_w / 4 = 3.1 N·m) and well above what friction 0.5 can transmit
    /// (≈ 2.2 N·m), yet below the 6.5 N·m per wheel whose reaction would wheelie the chassis
    /// when the wheels are blocked (e.g. against a step). Range [0.01, 1000].
    pub motor_max_torque: f32,
    /// Chassis mass (kg); the inertia scales with it. Default 16.523; range [1, 1000].
    pub chassis_mass: f32,
    /// Physics substeps per 0.1 s control step (the physics `dt` is `0.1 / substeps`).
    /// Default [`DEFAULT_SUBSTEPS`]: the fewest that pass every validation test. Range [1, 1000].
    pub substeps: u32,
    /// Rapier solver iterations per substep. Default 4; range [1, 64].
    pub solver_iterations: u32,
    /// Rollover limit (rad) on |roll| and |pitch|. Default 1.0 rad (57.3°): just past the
    /// Jackal's static roll stability angle atan((TRACK/2)/h_cg) = 55.9°, so an attitude past
    /// it is a tip in progress, not a slope being driven. Upside down always counts. Range [0.1, π].
    pub rollover_limit: f32,
    /// Stuck window (s): how long commanded motion must go without progress. Default 3 s;
    /// range [0.1, 600] (rounded to whole control steps).
    pub stuck_window_s: f32,
    /// Progress (m of chassis path length) that must be made over the stuck window while
    /// motion is commanded (see [`crate::events`]). Default 0.15 m; range [0, 100].
    pub stuck_min_progress: f32,
    /// Natural frequency (Hz) of the soft contact constraints (rapier's contact softness,
    /// mass-normalised per contact). Default 30 Hz: stiffer contacts between the heavy chassis
    /// and the light wheels go unstable at the default substep and make a parked robot creep;
    /// softer ones sink the wheels (≈ 2.7 mm at 30 Hz) and shrink the rolling radius. Range [1, 1000].
    pub contact_frequency: f32,
    /// Damping ratio of the soft contacts. Default 1 (critical); rapier's own default (10)
    /// lets the wheel–chassis assembly vibrate and walk when parked. Range [0.05, 100].
    pub contact_damping_ratio: f32,
    /// How the wheels are jointed. Default [`JointModel::Impulse`].
    pub joints: JointModel,
}

/// Physics substeps per control step in [`WorldConfig::default`]: 4 (a 25 ms physics step,
/// each solved in 4 rapier solver iterations). The fewest that pass every validation test in
/// `tests/physics.rs`: at 3 the robot walks up the 5-wheel-radius wall of the step test and
/// flips over backwards; 4 through 10 pass them all.
pub const DEFAULT_SUBSTEPS: u32 = 4;

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            friction: 0.5,
            motor_max_torque: 4.0,
            chassis_mass: robot::CHASSIS_MASS,
            substeps: DEFAULT_SUBSTEPS,
            solver_iterations: 4,
            rollover_limit: 1.0,
            stuck_window_s: 3.0,
            stuck_min_progress: 0.15,
            contact_frequency: 30.0,
            contact_damping_ratio: 1.0,
            joints: JointModel::Impulse,
        }
    }
}

impl WorldConfig {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<()> {
        check_range("friction", self.friction, 0.0, 10.0)?;
        check_range("motor_max_torque", self.motor_max_torque, 0.01, 1000.0)?;
        check_range("chassis_mass", self.chassis_mass, 1.0, 1000.0)?;
        check_range("substeps", self.substeps as f32, 1.0, 1000.0)?;
        check_range(
            "solver_iterations",
            self.solver_iterations as f32,
            1.0,
            64.0,
        )?;
        check_range(
            "rollover_limit",
            self.rollover_limit,
            0.1,
            std::f32::consts::PI,
        )?;
        check_range("stuck_window_s", self.stuck_window_s, 0.1, 600.0)?;
        check_range("stuck_min_progress", self.stuck_min_progress, 0.0, 100.0)?;
        check_range("contact_frequency", self.contact_frequency, 1.0, 1000.0)?;
        check_range(
            "contact_damping_ratio",
            self.contact_damping_ratio,
            0.05,
            100.0,
        )?;
        Ok(())
    }

    fn stuck_window_steps(&self) -> usize {
        ((self.stuck_window_s / CONTROL_DT).round() as usize).max(1)
    }
}

/// Every rapier container the simulation mutates; cloned whole by a snapshot. Shapes are
/// `Arc`-shared, so the terrain heightfield is never copied.
#[derive(Clone)]
pub(crate) struct Physics {
    pub(crate) params: IntegrationParameters,
    pub(crate) islands: IslandManager,
    pub(crate) broad_phase: DefaultBroadPhase,
    pub(crate) narrow_phase: NarrowPhase,
    pub(crate) bodies: RigidBodySet,
    pub(crate) colliders: ColliderSet,
    pub(crate) impulse_joints: ImpulseJointSet,
    pub(crate) multibody_joints: MultibodyJointSet,
    pub(crate) soft_bodies: SoftBodySet,
    pub(crate) ccd_solver: CCDSolver,
}

/// Everything of ours (not rapier's) that `step` changes; cloned whole by a snapshot.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Control {
    pub(crate) limiter: CommandLimiter,
    pub(crate) stuck: StuckDetector,
    pub(crate) step: u64,
    pub(crate) imu_mean: ([f32; 3], [f32; 3]),
    pub(crate) last_position: Vector,
    /// The checked (clamped) `(v, ω)` requested at the last step; zeros before the first.
    pub(crate) last_action: [f32; 2],
}

/// Handles of the robot's parts (fixed for the life of a world).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Handles {
    pub(crate) chassis: RigidBodyHandle,
    pub(crate) wheels: [RigidBodyHandle; 4],
    pub(crate) wheel_colliders: [ColliderHandle; 4],
    pub(crate) terrain: ColliderHandle,
    pub(crate) multibody: [Option<MultibodyJointHandle>; 4],
    pub(crate) impulse: [Option<ImpulseJointHandle>; 4],
}

/// One Jackal on one terrain: rapier bodies, joints, contacts, and our controller and
/// event-detector state. Deterministic: the same terrain, config, start and actions give
/// the same trajectory bit for bit.
pub struct World {
    pub(crate) terrain: Arc<Heightfield>,
    pub(crate) config: WorldConfig,
    pub(crate) physics: Physics,
    pub(crate) pipeline: PhysicsPipeline,
    pub(crate) handles: Handles,
    pub(crate) control: Control,
}

fn gravity() -> Vector {
    Vector::new(0.0, 0.0, -GRAVITY)
}

impl World {
    /// Builds the world: the terrain as one heightfield collider and the Jackal at `start =
    /// [x, y, yaw]` (m, m, rad), its body z aligned with the terrain normal at `(x, y)` and
    /// lowered until its lowest part is 2 mm above the physics surface, at rest.
    ///
    /// Errors: an invalid `config` ([`SimError::Config`]), a non-finite start, or a start
    /// off the terrain ([`SimError::OffTerrain`]).
    pub fn new(terrain: Arc<Heightfield>, config: WorldConfig, start: [f32; 3]) -> Result<World> {
        config.validate()?;
        let [x, y, yaw] = start;
        if !(x.is_finite() && y.is_finite() && yaw.is_finite() && terrain.contains(x, y)) {
            return Err(SimError::OffTerrain {
                what: "start",
                x,
                y,
            });
        }

        let mut params = IntegrationParameters::default();
        params.dt = CONTROL_DT / config.substeps as f32;
        params.num_solver_iterations = config.solver_iterations as usize;
        params.contact_softness =
            SpringCoefficients::new(config.contact_frequency, config.contact_damping_ratio);
        params.static_contact_softness = params.contact_softness;

        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut impulse_joints = ImpulseJointSet::new();
        let mut multibody_joints = MultibodyJointSet::new();

        let terrain_handle =
            colliders.insert(collider::terrain_collider(&terrain, config.friction));
        let robot_groups =
            InteractionGroups::new(ROBOT_GROUP, TERRAIN_GROUP, InteractionTestMode::And);

        let pose = start_pose(&terrain, x, y, yaw);

        // Chassis: URDF box collider, URDF mass properties (inertia scaled with the mass).
        let chassis = bodies.insert(RigidBodyBuilder::dynamic().pose(pose).can_sleep(false));
        let [sx, sy, sz] = robot::CHASSIS_SIZE;
        let mass_scale = config.chassis_mass / robot::CHASSIS_MASS;
        // Collider mass properties are expressed in the collider's frame, which sits at the
        // box centre (0, 0, sz/2) of base_link.
        let chassis_mprops = MassProperties::new(
            Vector::from_array(robot::CHASSIS_COM) - Vector::new(0.0, 0.0, sz / 2.0),
            config.chassis_mass,
            Vector::from_array(robot::CHASSIS_INERTIA) * mass_scale,
        );
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(sx / 2.0, sy / 2.0, sz / 2.0)
                .translation(Vector::new(0.0, 0.0, sz / 2.0))
                .mass_properties(chassis_mprops)
                .friction(config.friction)
                .restitution(0.0)
                .collision_groups(robot_groups),
            chassis,
            &mut bodies,
        );

        let wheel_mprops = MassProperties::new(
            Vector::ZERO,
            robot::WHEEL_MASS,
            Vector::from_array(robot::WHEEL_INERTIA),
        );
        let offsets = robot::wheel_offsets();
        let mut wheels = [chassis; 4];
        let mut wheel_colliders = [terrain_handle; 4];
        let mut multibody = [None; 4];
        let mut impulse = [None; 4];
        for i in 0..4 {
            let local = Vector::from_array(offsets[i]);
            let wheel_pose = Pose::from_parts(pose.transform_point(local), pose.rotation);
            let wheel = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(wheel_pose)
                    .can_sleep(false),
            );
            wheel_colliders[i] = colliders.insert_with_parent(
                ColliderBuilder::ball(robot::WHEEL_RADIUS)
                    .mass_properties(wheel_mprops)
                    .friction(config.friction)
                    .friction_combine_rule(CoefficientCombineRule::Average)
                    .restitution(0.0)
                    .collision_groups(robot_groups),
                wheel,
                &mut bodies,
            );
            let joint = RevoluteJointBuilder::new(Vector::Y)
                .local_anchor1(local)
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false)
                .motor_model(MotorModel::ForceBased)
                .motor_velocity(0.0, MOTOR_GAIN)
                .motor_max_force(config.motor_max_torque);
            match config.joints {
                JointModel::Multibody => {
                    multibody[i] = multibody_joints.insert(chassis, wheel, joint, true);
                    if multibody[i].is_none() {
                        return Err(SimError::Diverged(
                            "multibody joint insertion failed".into(),
                        ));
                    }
                }
                JointModel::Impulse => {
                    impulse[i] = Some(impulse_joints.insert(chassis, wheel, joint, true));
                }
            }
            wheels[i] = wheel;
        }

        let handles = Handles {
            chassis,
            wheels,
            wheel_colliders,
            terrain: terrain_handle,
            multibody,
            impulse,
        };
        let rest = pose.rotation.inverse() * Vector::new(0.0, 0.0, GRAVITY);
        let control = Control {
            limiter: CommandLimiter::default(),
            stuck: StuckDetector::new(
                config.stuck_window_steps(),
                config.stuck_min_progress,
                CONTROL_DT,
            ),
            step: 0,
            imu_mean: ([0.0; 3], rest.to_array()),
            last_position: pose.translation,
            last_action: [0.0; 2],
        };
        Ok(World {
            terrain,
            config,
            physics: Physics {
                params,
                islands: IslandManager::new(),
                broad_phase: DefaultBroadPhase::new(),
                narrow_phase: NarrowPhase::new(),
                bodies,
                colliders,
                impulse_joints,
                multibody_joints,
                soft_bodies: SoftBodySet::new(),
                ccd_solver: CCDSolver::new(),
            },
            pipeline: PhysicsPipeline::new(),
            handles,
            control,
        })
    }

    /// Advances one 0.1 s control step holding `action = (v, ω)` (m/s, rad/s): raw values
    /// are checked by [`Action::new`](crate::Action::new), a checked [`Action`](crate::Action) is
    /// taken as it is.
    ///
    /// NaN or ±∞ in the action → [`SimError::NonFiniteAction`] and the world is unchanged.
    /// Finite values are clamped to `|v| ≤ 2 m/s`, `|ω| ≤ 2 rad/s`; the clamped command is
    /// then rate limited (20 m/s², 25 rad/s²) at every physics substep and mapped to wheel
    /// speeds by eq. 2. Returns the step's event (rollover takes precedence over stuck).
    /// A non-finite physics state afterwards is reported as [`SimError::Diverged`].
    pub fn step(&mut self, action: impl IntoAction) -> Result<PhysicsEvent> {
        let target = action.into_action()?.get();
        let n = self.config.substeps;
        let dt = self.physics.params.dt;
        let mut imu = ImuAccumulator::new();
        for _ in 0..n {
            let [v, omega] = self.control.limiter.advance(target, dt);
            self.set_wheel_targets(robot::wheel_speeds(v, omega));
            let before = &self.physics.bodies[self.handles.chassis];
            let (vel_before, rot_before) = (before.linvel(), *before.rotation());
            self.physics_step();
            let rb = &self.physics.bodies[self.handles.chassis];
            let rot = *rb.rotation();
            // Gyro: the rotation the chassis actually made over the substep, in its own
            // frame (a rate-integrating gyro; the solver's residual body velocity at rest is
            // not motion). Accelerometer: CoM velocity change minus gravity, body frame.
            let turn = (rot_before.inverse() * rot).to_scaled_axis() / dt;
            let a = (rb.linvel() - vel_before) / dt;
            imu.add(
                turn.to_array(),
                (rot.inverse() * (a - gravity())).to_array(),
            );
        }
        self.control.imu_mean = imu.mean();
        self.control.last_action = target;
        self.control.step += 1;

        let state = self.state();
        let finite = state
            .position
            .iter()
            .chain(&state.quaternion)
            .all(|v| v.is_finite())
            && state
                .lin_vel_body
                .iter()
                .chain(&state.ang_vel_body)
                .all(|v| v.is_finite());
        if !finite {
            return Err(SimError::Diverged(format!(
                "non-finite chassis state at step {}",
                self.control.step
            )));
        }
        let position = Vector::from_array(state.position);
        let moved = (position - self.control.last_position).length();
        self.control.last_position = position;
        let stuck = self.control.stuck.update(moved, target[0]);
        let up_z = self.chassis_pose().rotation * Vector::Z;
        Ok(
            if events::is_rolled_over(state.rpy, up_z.z, self.config.rollover_limit) {
                PhysicsEvent::Rollover
            } else if stuck {
                PhysicsEvent::Stuck
            } else {
                PhysicsEvent::Running
            },
        )
    }

    fn set_wheel_targets(&mut self, speeds: [f32; 4]) {
        let h = &self.handles;
        for (i, &speed) in speeds.iter().enumerate() {
            if let Some(j) = h.multibody[i] {
                if let Some((mb, link)) = self.physics.multibody_joints.get_mut(j) {
                    if let Some(link) = mb.link_mut(link) {
                        link.joint
                            .data
                            .set_motor_velocity(JointAxis::AngX, speed, MOTOR_GAIN);
                    }
                }
            }
            if let Some(j) = h.impulse[i] {
                if let Some(joint) = self.physics.impulse_joints.get_mut(j, true) {
                    joint
                        .data
                        .set_motor_velocity(JointAxis::AngX, speed, MOTOR_GAIN);
                }
            }
        }
    }

    fn physics_step(&mut self) {
        let p = &mut self.physics;
        self.pipeline.step(
            gravity(),
            &p.params,
            &mut p.islands,
            &mut p.broad_phase,
            &mut p.narrow_phase,
            &mut p.bodies,
            &mut p.colliders,
            &mut p.impulse_joints,
            &mut p.multibody_joints,
            &mut p.soft_bodies,
            &mut p.ccd_solver,
            &(),
            &(),
        );
    }

    /// The robot's state now (see [`RobotState`]): `position` is the `base_link` origin,
    /// velocities are those of that point, in the body frame; `wheel_speeds` are the
    /// wheels' spin rates relative to the chassis about their axles (positive rolls
    /// forward); `time = step · 0.1 s`.
    pub fn state(&self) -> RobotState {
        let bodies = &self.physics.bodies;
        let rb = &bodies[self.handles.chassis];
        let pose = *rb.position();
        let inv = pose.rotation.inverse();
        let q = pose.rotation;
        let narrow_phase = &self.physics.narrow_phase;
        let wheels_in_contact = self.handles.wheel_colliders.map(|c| {
            narrow_phase
                .contact_pair(c, self.handles.terrain)
                .is_some_and(|p| p.has_any_active_contact())
        });
        RobotState {
            position: pose.translation.to_array(),
            quaternion: [q.x, q.y, q.z, q.w],
            rpy: rpy_of(q),
            lin_vel_body: (inv * rb.velocity_at_point(pose.translation)).to_array(),
            ang_vel_body: (inv * rb.angvel()).to_array(),
            wheel_speeds: self.wheel_speeds(),
            wheels_in_contact,
            step: self.control.step,
            time: self.control.step as f64 * 0.1,
        }
    }

    /// The wheels' spin rates relative to the chassis about their axles (rad/s, positive
    /// rolls forward), in [`robot::WHEEL_NAMES`] order: [`RobotState::wheel_speeds`]
    /// without the rest of the state.
    pub fn wheel_speeds(&self) -> [f32; 4] {
        let bodies = &self.physics.bodies;
        let rb = &bodies[self.handles.chassis];
        let axle = rb.position().rotation * Vector::Y;
        self.handles
            .wheels
            .map(|h| (bodies[h].angvel() - rb.angvel()).dot(axle))
    }

    /// World-from-body pose of the chassis; the body frame is `base_link` (origin at the
    /// centre of the chassis box's bottom face, 0.0635 m above flat ground at rest).
    pub fn chassis_pose(&self) -> Pose {
        *self.physics.bodies[self.handles.chassis].position()
    }

    /// IMU reading averaged over the last control step's physics substeps: body-frame angular
    /// velocity (rad/s, from the rotation the chassis made in each substep) and specific force
    /// `a − g` at the chassis centre of mass (m/s², from its velocity change; ≈ (0, 0, +9.81)
    /// at rest). Before the first step: zero rates and the resting reading.
    pub fn imu_mean(&self) -> ([f32; 3], [f32; 3]) {
        self.control.imu_mean
    }

    /// The `(v, ω)` (m/s, rad/s) requested at the last step, as checked and clamped by
    /// [`Action::new`](crate::Action::new) (before the rate limiter); `[0, 0]` before the
    /// first step. Part of every snapshot.
    pub fn last_action(&self) -> [f32; 2] {
        self.control.last_action
    }

    /// The terrain this world was built on.
    pub fn terrain(&self) -> &Arc<Heightfield> {
        &self.terrain
    }

    /// The configuration this world was built with.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Height (m) of the physics surface (the heightfield's two triangles per cell) at world
    /// `(x, y)`; `None` off the grid.
    pub fn surface_height(&self, x: f32, y: f32) -> Option<f32> {
        collider::surface_height(&self.terrain, x, y)
    }

    /// The chassis body's centre of mass in `base_link` (m): the URDF's (0.012, 0.002, 0.067).
    pub fn chassis_com_body(&self) -> [f32; 3] {
        self.physics.bodies[self.handles.chassis]
            .mass_properties()
            .local_mprops
            .local_com
            .to_array()
    }

    /// World poses of the four wheel centres, in [`robot::WHEEL_NAMES`] order.
    pub fn wheel_poses(&self) -> [Pose; 4] {
        self.handles
            .wheels
            .map(|h| *self.physics.bodies[h].position())
    }
}

/// Velocity-motor gain (N·m per rad/s of error): high enough that the motor tracks its
/// target like a rigid constraint until the torque limit clips it.
const MOTOR_GAIN: f32 = 1.0e4;

/// ZYX Euler angles `[roll, pitch, yaw]` of a unit quaternion.
pub fn rpy_of(q: Rotation) -> [f32; 3] {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// The resting pose for a start `(x, y, yaw)`: yaw about world z, then tilted so the body z
/// axis is the terrain normal at `(x, y)`, then raised until every wheel ball and chassis
/// corner clears the physics surface by 2 mm.
fn start_pose(hf: &Heightfield, x: f32, y: f32, yaw: f32) -> Pose {
    let n = hf.normal_at(x, y);
    let rotation = Rotation::from_rotation_arc(Vector::Z, n) * Rotation::from_rotation_z(yaw);
    let ground = |px: f32, py: f32| {
        collider::surface_height(hf, px, py).unwrap_or_else(|| hf.height_at(px, py))
    };
    let mut pose = Pose::from_parts(Vector::new(x, y, ground(x, y)), rotation);
    pose.translation += n * robot::BASE_HEIGHT;
    // Required lift: balls need a vertical clearance of r / n_z on a plane of normal n; use
    // the local normal under each wheel, and check the chassis box's bottom corners too.
    let mut lift: f32 = 0.0;
    for o in robot::wheel_offsets() {
        let c = pose.transform_point(Vector::from_array(o));
        let nz = hf.normal_at(c.x, c.y).z.max(0.2);
        lift = lift.max(ground(c.x, c.y) + robot::WHEEL_RADIUS / nz - c.z);
    }
    let [sx, sy, _] = robot::CHASSIS_SIZE;
    for (cx, cy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let c = pose.transform_point(Vector::new(cx * sx / 2.0, cy * sy / 2.0, 0.0));
        lift = lift.max(ground(c.x, c.y) - c.z);
    }
    pose.translation.z += lift + START_GAP;
    pose
}

/// Vertical clearance (m) left under the robot's lowest point when it is placed.
const START_GAP: f32 = 0.002;
