//! The crate's error type.

use metampc_core::{ErrorKind, InvalidSetting, LengthMismatch, NonFinite};
use metampc_dynamics::DynamicsError;
use metampc_mpc::MpcError;
use metampc_nn::NnError;

/// Errors of adapter and controller setup, and of bad input to them. A fine-tuning update that
/// goes wrong is not an error: it is discarded and counted (see [`crate::UpdateOutcome`]).
#[derive(Debug, thiserror::Error)]
pub enum AdaptError {
    /// A setting outside its range.
    #[error(transparent)]
    InvalidSetting(#[from] InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// A buffer of the wrong length.
    #[error(transparent)]
    ShapeMismatch(#[from] LengthMismatch),
    /// A NaN or infinity in a measurement or input.
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// The neural core refused an operation.
    #[error(transparent)]
    Nn(#[from] NnError),
    /// The nominal model failed.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// The MPC refused an operation.
    #[error(transparent)]
    Mpc(#[from] MpcError),
    /// The background worker is gone (it panicked or was shut down).
    #[error("the background fine-tuning worker has stopped")]
    WorkerStopped,
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, AdaptError>;

impl AdaptError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            AdaptError::Nn(e) => e.kind(),
            AdaptError::Dynamics(e) => e.kind(),
            AdaptError::Mpc(e) => e.kind(),
            AdaptError::InvalidSetting(_) | AdaptError::Limit(_) => ErrorKind::Configuration,
            AdaptError::WorkerStopped => ErrorKind::Solver,
            AdaptError::ShapeMismatch(_) | AdaptError::NonFinite(_) => ErrorKind::BadInput,
        }
    }
}

pub(crate) fn check(what: &'static str, v: &[f64], expected: usize) -> Result<()> {
    metampc_core::check_len(what, v, expected)?;
    Ok(metampc_core::check_finite(what, v)?)
}
