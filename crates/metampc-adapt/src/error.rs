//! The crate's error type.

use metampc_dynamics::DynamicsError;
use metampc_mpc::MpcError;
use metampc_nn::NnError;

/// Errors of adapter and controller setup, and of bad input to them. A fine-tuning update that
/// goes wrong is not an error: it is discarded and counted (see [`crate::UpdateOutcome`]).
#[derive(Debug, thiserror::Error)]
pub enum AdaptError {
    /// A setting outside its range.
    #[error("invalid adapter setting `{name}`: {reason}")]
    InvalidSetting {
        /// Name.
        name: &'static str,
        /// Why.
        reason: String,
    },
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
    /// A NaN or infinity in a measurement or input.
    #[error("{what} contains a non-finite value")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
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

pub(crate) fn check(what: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(AdaptError::ShapeMismatch { what, expected, actual: v.len() });
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(AdaptError::NonFinite { what });
    }
    Ok(())
}
