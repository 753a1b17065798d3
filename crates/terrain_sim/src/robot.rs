//! The Clearpath Jackal: geometry and mass from its public URDF, the `(v, ω)` → wheel
//! speed map (docs/architecture.md), the speed limits (checked in `action.rs`) and the
//! controller's acceleration limiter.
//!
//! Body frame = the URDF's `base_link`: x forward, y left, z up, origin at the centre of
//! the bottom face of the chassis box, [`BASE_HEIGHT`] (0.0635 m) above flat ground when
//! the robot rests on its wheels.

/// Distance between front and rear axles (m).
pub const WHEELBASE: f32 = 0.262;
/// Distance between left and right wheel centres, `d` in eq. 2 (m).
pub const TRACK: f32 = 0.37559;
/// Wheel radius `r_w` (m).
pub const WHEEL_RADIUS: f32 = 0.098;
/// Wheel width (m); the collision wheels are balls, this is for rendering only.
pub const WHEEL_WIDTH: f32 = 0.040;
/// Height of the wheel axles above `base_link` (m, URDF `wheel_vertical_offset`).
pub const WHEEL_VERTICAL_OFFSET: f32 = 0.0345;
/// Height of `base_link` above flat ground with the robot resting on its wheels (m).
pub const BASE_HEIGHT: f32 = WHEEL_RADIUS - WHEEL_VERTICAL_OFFSET;
/// Chassis collision box size `[x, y, z]` (m); the box spans `z ∈ [0, 0.184]` in `base_link`.
pub const CHASSIS_SIZE: [f32; 3] = [0.420, 0.310, 0.184];
/// Default chassis mass (kg).
pub const CHASSIS_MASS: f32 = 16.523;
/// Chassis centre of mass in `base_link` (m).
pub const CHASSIS_COM: [f32; 3] = [0.012, 0.002, 0.067];
/// Chassis principal moments of inertia about its CoM (kg·m², URDF diagonal, for [`CHASSIS_MASS`]).
pub const CHASSIS_INERTIA: [f32; 3] = [0.3136, 0.3922, 0.4485];
/// Mass of one wheel (kg).
pub const WHEEL_MASS: f32 = 0.477;
/// Principal moments of inertia of one wheel (kg·m², spin axis = y).
pub const WHEEL_INERTIA: [f32; 3] = [0.0013, 0.0024, 0.0013];
/// Largest commanded linear speed magnitude (m/s); larger finite commands are clamped.
pub const MAX_LINEAR_SPEED: f32 = 2.0;
/// Largest commanded yaw rate magnitude (rad/s); larger finite commands are clamped.
pub const MAX_ANGULAR_SPEED: f32 = 2.0;
/// The controller's linear acceleration limit on the command (m/s²).
pub const MAX_LINEAR_ACCEL: f32 = 20.0;
/// The controller's angular acceleration limit on the command (rad/s²).
pub const MAX_ANGULAR_ACCEL: f32 = 25.0;

/// Wheel order used everywhere: front-left, front-right, rear-left, rear-right.
pub const WHEEL_NAMES: [&str; 4] = ["front_left", "front_right", "rear_left", "rear_right"];

/// Wheel centres in `base_link` (m), in [`WHEEL_NAMES`] order.
pub const fn wheel_offsets() -> [[f32; 3]; 4] {
    let x = WHEELBASE / 2.0;
    let y = TRACK / 2.0;
    let z = WHEEL_VERTICAL_OFFSET;
    [[x, y, z], [x, -y, z], [-x, y, z], [-x, -y, z]]
}

/// Combined centre of mass height of chassis and wheels above flat ground (m) for a given
/// chassis mass: the `h_cg` of the static stability angle `atan((TRACK/2) / h_cg)`.
pub fn cg_height(chassis_mass: f32) -> f32 {
    let wheels = 4.0 * WHEEL_MASS;
    (chassis_mass * (BASE_HEIGHT + CHASSIS_COM[2]) + wheels * WHEEL_RADIUS)
        / (chassis_mass + wheels)
}

/// Eq. 2: wheel spin rates (rad/s) for a body command `(v, ω)`, in [`WHEEL_NAMES`] order:
/// `ω_l = (v − ω·d/2)/r_w`, `ω_r = (v + ω·d/2)/r_w` with `d` = [`TRACK`].
pub fn wheel_speeds(v: f32, omega: f32) -> [f32; 4] {
    let l = (v - omega * TRACK / 2.0) / WHEEL_RADIUS;
    let r = (v + omega * TRACK / 2.0) / WHEEL_RADIUS;
    [l, r, l, r]
}

/// Wheel odometry, eq. 2 inverted: the body `(v, ω)` (m/s, rad/s) that wheel spin rates
/// `speeds` (rad/s, [`WHEEL_NAMES`] order, positive rolls forward) imply on flat ground
/// without slip: `v = r_w·mean(all four)`, `ω = r_w·(mean(right) − mean(left))/d` with
/// `d` = [`TRACK`] (right wheels forward and left ones back turn the robot left, +ω).
pub fn wheel_odometry(speeds: [f32; 4]) -> [f32; 2] {
    let [fl, fr, rl, rr] = speeds;
    let left = 0.5 * (fl + rl);
    let right = 0.5 * (fr + rr);
    let v = WHEEL_RADIUS * 0.5 * (left + right);
    let omega = WHEEL_RADIUS * (right - left) / TRACK;
    [v, omega]
}

/// The Jackal controller's command rate limiter: the command that actually drives the
/// wheels moves toward the requested `(v, ω)` by at most 20 m/s² and 25 rad/s².
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandLimiter {
    /// The limited command `(v, ω)` currently applied.
    pub current: [f32; 2],
}

impl CommandLimiter {
    /// Moves the applied command toward `target` over `dt` seconds and returns it.
    pub fn advance(&mut self, target: [f32; 2], dt: f32) -> [f32; 2] {
        let limits = [MAX_LINEAR_ACCEL * dt, MAX_ANGULAR_ACCEL * dt];
        for i in 0..2 {
            let delta = (target[i] - self.current[i]).clamp(-limits[i], limits[i]);
            self.current[i] += delta;
        }
        self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq2_by_hand() {
        // v = 1, ω = 1: ω_l = (1 − 0.187795)/0.098 = 8.2878, ω_r = 1.187795/0.098 = 12.1204.
        let w = wheel_speeds(1.0, 1.0);
        assert!((w[0] - 8.287_806).abs() < 1e-4, "{w:?}");
        assert!((w[1] - 12.120_357).abs() < 1e-4, "{w:?}");
        assert_eq!(w[0], w[2]);
        assert_eq!(w[1], w[3]);
    }

    #[test]
    fn odometry_inverts_eq2() {
        // ω_l = 8.2878, ω_r = 12.1204 (eq2_by_hand): v = 0.098·(8.2878 + 12.1204)/2 = 1.0,
        // ω = 0.098·(12.1204 − 8.2878)/0.37559 = 1.0.
        let [v, omega] = wheel_odometry(wheel_speeds(1.0, 1.0));
        assert!(
            (v - 1.0).abs() < 1e-5 && (omega - 1.0).abs() < 1e-5,
            "{v} {omega}"
        );
        let [v, omega] = wheel_odometry(wheel_speeds(-0.5, 0.0));
        assert!((v + 0.5).abs() < 1e-6 && omega.abs() < 1e-6, "{v} {omega}");
        // Right wheels 1 rad/s forward, left ones still: v = 0.049, ω = 0.098/0.37559 = 0.26092.
        let [v, omega] = wheel_odometry([0.0, 1.0, 0.0, 1.0]);
        assert!(
            (v - 0.049).abs() < 1e-6 && (omega - 0.260_92).abs() < 1e-5,
            "{v} {omega}"
        );
    }

    #[test]
    fn limiter_ramps_at_the_documented_rates() {
        let mut l = CommandLimiter::default();
        // 0.01 s at 20 m/s² → 0.2 m/s; at 25 rad/s² → 0.25 rad/s.
        let first = l.advance([2.0, 2.0], 0.01);
        assert!(
            (first[0] - 0.2).abs() < 1e-6 && (first[1] - 0.25).abs() < 1e-6,
            "{first:?}"
        );
        let mut last = [0.0; 2];
        for _ in 0..20 {
            last = l.advance([2.0, 2.0], 0.01);
        }
        assert_eq!(last, [2.0, 2.0]);
    }

    #[test]
    fn cg_height_by_hand() {
        // (16.523·(0.0635 + 0.067) + 1.908·0.098) / 18.431 = 0.12713
        assert!((cg_height(CHASSIS_MASS) - 0.127_13).abs() < 1e-4);
    }
}
