//! The crate's error type.

use metampc_core::{ErrorKind, InvalidSetting, LengthMismatch, NonFinite};
use metampc_nn::NnError;

/// Everything that can go wrong evaluating or building dynamics.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsError {
    /// A buffer of the wrong length.
    #[error(transparent)]
    ShapeMismatch(#[from] LengthMismatch),
    /// A setting or physical parameter outside its valid range.
    #[error(transparent)]
    InvalidSetting(#[from] InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// A NaN or infinity in an input or a result.
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// A user-supplied model reported a failure.
    #[error("model evaluation failed: {0}")]
    Model(String),
    /// A compiled model could not be built or evaluated.
    #[error(transparent)]
    Compiled(#[from] crate::compiled_types::CompiledModelError),
    /// The caller asked the computation to stop (see `metampc_core::interrupt`).
    #[error(transparent)]
    Interrupted(#[from] metampc_core::Interrupted),
    /// The residual network refused an operation.
    #[error(transparent)]
    Nn(#[from] NnError),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, DynamicsError>;

impl DynamicsError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            DynamicsError::Nn(e) => e.kind(),
            DynamicsError::Compiled(e) => e.kind(),
            DynamicsError::Interrupted(e) => e.kind(),
            DynamicsError::InvalidSetting(_) | DynamicsError::Limit(_) => ErrorKind::Configuration,
            DynamicsError::Model(_) => ErrorKind::Solver,
            DynamicsError::ShapeMismatch(_) | DynamicsError::NonFinite(_) => ErrorKind::BadInput,
        }
    }
}

pub(crate) fn check_len(what: &'static str, buf: &[f64], expected: usize) -> Result<()> {
    Ok(metampc_core::check_len(what, buf, expected)?)
}

pub(crate) fn check_finite(what: &'static str, buf: &[f64]) -> Result<()> {
    Ok(metampc_core::check_finite(what, buf)?)
}

pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        return Err(InvalidSetting::value(name, value, "must be positive and finite").into());
    }
    Ok(())
}

pub(crate) fn check_finite_param(name: &'static str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(InvalidSetting::value(name, value, "must be finite").into());
    }
    Ok(())
}
