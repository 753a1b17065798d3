//! The one error type of the simulator; the Python binding maps it in one place.

use sensors::{HeightfieldError, SensorError};

/// Everything that can go wrong in `terrain_sim`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A heightfield was malformed (size, cell size, non-finite values).
    #[error("invalid heightfield: {0}")]
    Heightfield(#[from] HeightfieldError),
    /// A configuration value is outside its allowed range.
    #[error("invalid config `{field}`: {message}")]
    Config {
        /// Name of the offending field.
        field: &'static str,
        /// What was wrong and the allowed range.
        message: String,
    },
    /// An action contained NaN or infinity (finite values are clamped, never these).
    #[error(
        "action (v, omega) is not finite: got ({v}, {omega}); both must be finite numbers \
         (values outside [-2, 2] m/s and rad/s are clamped)"
    )]
    NonFiniteAction {
        /// Commanded linear speed.
        v: f32,
        /// Commanded yaw rate.
        omega: f32,
    },
    /// A pose (start pose, goalpoint) lies off the terrain.
    #[error("{what} ({x}, {y}) lies off the terrain")]
    OffTerrain {
        /// Which point.
        what: &'static str,
        /// World x in metres.
        x: f32,
        /// World y in metres.
        y: f32,
    },
    /// The physics produced a non-finite state (should never happen; reported, not hidden).
    #[error("physics diverged: {0}")]
    Diverged(String),
}

/// A sensor refusing its settings or a buffer is a configuration error of the simulator.
impl From<SensorError> for SimError {
    fn from(e: SensorError) -> Self {
        SimError::Config {
            field: "sensors",
            message: e.to_string(),
        }
    }
}

/// Shorthand for results in this crate.
pub type Result<T> = std::result::Result<T, SimError>;

/// Checks that a config value lies in `[lo, hi]`, naming the field otherwise.
pub fn check_range(field: &'static str, value: f32, lo: f32, hi: f32) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SimError::Config {
            field,
            message: format!("must be in [{lo}, {hi}], got {value}"),
        })
    }
}
