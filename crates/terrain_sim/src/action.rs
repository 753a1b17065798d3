//! [`Action`]: a command `(v, ω)` checked once, where it enters the simulator.
//!
//! Every caller (one `Sim`, a batch of them, the Python binding) hands the core plain
//! `[f32; 2]` values; [`Action::new`] is the one place that checks them. A batch converts
//! all its actions first, so a bad one fails the batch before any simulation steps, and
//! steps with the checked values without checking them again.

use crate::error::{Result, SimError};
use crate::robot::{MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED};

/// A finite command `(v m/s, ω rad/s)`, clamped to the robot's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action([f32; 2]);

impl Action {
    /// Checks `(v, ω)`: NaN or ±∞ in either component is an error
    /// ([`SimError::NonFiniteAction`]); finite values are clamped to `|v| ≤ 2 m/s`,
    /// `|ω| ≤ 2 rad/s` ([`MAX_LINEAR_SPEED`], [`MAX_ANGULAR_SPEED`]).
    pub fn new(action: [f32; 2]) -> Result<Self> {
        let [v, omega] = action;
        if !(v.is_finite() && omega.is_finite()) {
            return Err(SimError::NonFiniteAction { v, omega });
        }
        Ok(Self([
            v.clamp(-MAX_LINEAR_SPEED, MAX_LINEAR_SPEED),
            omega.clamp(-MAX_ANGULAR_SPEED, MAX_ANGULAR_SPEED),
        ]))
    }

    /// The clamped `(v, ω)`.
    pub fn get(self) -> [f32; 2] {
        self.0
    }
}

/// What the stepping functions take: a checked [`Action`] as it is, or raw `[f32; 2]`
/// values, checked by [`Action::new`] on the way in.
pub trait IntoAction {
    /// The checked action, or why these values are not one.
    fn into_action(self) -> Result<Action>;
}

impl IntoAction for Action {
    fn into_action(self) -> Result<Action> {
        Ok(self)
    }
}

impl IntoAction for [f32; 2] {
    fn into_action(self) -> Result<Action> {
        Action::new(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamping_and_rejection() {
        assert_eq!(Action::new([3.0, -7.0]).unwrap().get(), [2.0, -2.0]);
        assert_eq!(Action::new([0.5, 0.25]).unwrap().get(), [0.5, 0.25]);
        for bad in [
            [f32::NAN, 0.0],
            [0.0, f32::INFINITY],
            [f32::NEG_INFINITY, 0.0],
        ] {
            assert!(matches!(
                Action::new(bad),
                Err(SimError::NonFiniteAction { .. })
            ));
        }
    }

    #[test]
    fn the_error_names_the_argument_and_the_allowed_range() {
        let msg = Action::new([f32::NAN, 0.5]).unwrap_err().to_string();
        assert!(
            msg.contains("(v, omega)") && msg.contains("not finite"),
            "{msg}"
        );
        assert!(msg.contains("NaN") && msg.contains("[-2, 2]"), "{msg}");
    }

    #[test]
    fn a_checked_action_passes_through_unchanged() {
        let a = Action::new([1.5, -0.5]).unwrap();
        assert_eq!(a.into_action().unwrap(), a);
        assert_eq!([1.5f32, -0.5].into_action().unwrap(), a);
    }
}
