//! The one error type of the sensors crate.

/// Why a sensor could not be built or could not write its output.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorError {
    /// A configuration field is outside its allowed range.
    #[error("{field} = {value} is out of range (allowed: {allowed})")]
    InvalidConfig {
        /// The field, as `config.field`.
        field: &'static str,
        /// The rejected value, formatted.
        value: String,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A caller-provided output buffer has the wrong length.
    #[error("{what} buffer has {got} elements, expected {expected}")]
    BufferLength {
        /// Which buffer.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A pose or reading holds NaN or infinity.
    #[error("{what} is not finite: {value}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The rejected value, formatted.
        value: String,
    },
}

/// Errors unless `buf_len == expected`.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    got: usize,
) -> Result<(), SensorError> {
    if got == expected {
        Ok(())
    } else {
        Err(SensorError::BufferLength {
            what,
            expected,
            got,
        })
    }
}

/// Errors unless the pose's translation and rotation are finite and the rotation is unit length.
pub(crate) fn check_pose(
    what: &'static str,
    pose: &parry3d::math::Pose,
) -> Result<(), SensorError> {
    let q = pose.rotation;
    if pose.is_finite() && (q.length() - 1.0).abs() < 1e-3 {
        Ok(())
    } else {
        Err(SensorError::NonFinite {
            what,
            value: format!("{pose:?}"),
        })
    }
}

/// Errors unless `lo <= value <= hi` (and `value` is finite).
pub(crate) fn check_range(
    field: &'static str,
    value: f32,
    lo: f32,
    hi: f32,
    allowed: &'static str,
) -> Result<(), SensorError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SensorError::InvalidConfig {
            field,
            value: value.to_string(),
            allowed,
        })
    }
}
