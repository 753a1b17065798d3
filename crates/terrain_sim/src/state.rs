//! The robot's privileged state and the per-step events, as plain data.

/// Everything an expert or an evaluator needs to know about the robot (world frame
/// ENU, body frame x forward / y left / z up; SI units).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RobotState {
    /// Chassis origin in the world (m).
    pub position: [f32; 3],
    /// Chassis orientation as a unit quaternion `[x, y, z, w]`.
    pub quaternion: [f32; 4],
    /// ZYX Euler angles `[roll, pitch, yaw]` (rad).
    pub rpy: [f32; 3],
    /// Linear velocity in the body frame (m/s).
    pub lin_vel_body: [f32; 3],
    /// Angular velocity in the body frame (rad/s).
    pub ang_vel_body: [f32; 3],
    /// Wheel spin rates `[front-left, front-right, rear-left, rear-right]` (rad/s).
    pub wheel_speeds: [f32; 4],
    /// Whether each wheel (same order) touches the ground.
    pub wheels_in_contact: [bool; 4],
    /// Control steps taken since reset.
    pub step: u64,
    /// Simulated time since reset (s).
    pub time: f64,
}

/// What a control step ended in, as far as the physics can tell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PhysicsEvent {
    /// Nothing notable.
    Running,
    /// |roll| or |pitch| past the rollover limit, or upside down.
    Rollover,
    /// No progress over the stuck window while motion was commanded.
    Stuck,
}
