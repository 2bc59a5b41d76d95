//! The crate's error type.

use metampc_nn::NnError;

/// Everything that can go wrong evaluating or building dynamics.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsError {
    /// A buffer of the wrong length.
    #[error("{what}: expected length {expected}, got {actual}")]
    ShapeMismatch {
        /// Which argument.
        what: &'static str,
        /// Length needed.
        expected: usize,
        /// Length given.
        actual: usize,
    },
    /// A physical parameter outside its valid range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// A setting outside its valid range.
    #[error("invalid setting `{name}`: {reason}")]
    InvalidSetting {
        /// Name of the setting.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// A NaN or infinity in an input or a result.
    #[error("{what} is not finite")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// A user-supplied model reported a failure.
    #[error("model evaluation failed: {0}")]
    Model(String),
    /// The residual network refused an operation.
    #[error(transparent)]
    Nn(#[from] NnError),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, DynamicsError>;

pub(crate) fn check_len(what: &'static str, buf: &[f64], expected: usize) -> Result<()> {
    if buf.len() != expected {
        return Err(DynamicsError::ShapeMismatch { what, expected, actual: buf.len() });
    }
    Ok(())
}

pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        return Err(DynamicsError::InvalidParameter { name, value, reason: "must be positive and finite" });
    }
    Ok(())
}

pub(crate) fn check_finite_param(name: &'static str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(DynamicsError::InvalidParameter { name, value, reason: "must be finite" });
    }
    Ok(())
}
