//! The crate's error type.

use metampc_dynamics::DynamicsError;

/// Errors of problem setup and of bad input to the solver. A QP that fails is *not* an error:
/// it yields a fallback plan and a status (see [`crate::SolverStatus`]).
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    /// The optimal control problem is not well posed.
    #[error("invalid optimal control problem: {0}")]
    InvalidOcp(String),
    /// A setting of the solver outside its range.
    #[error("invalid solver setting `{name}`: {reason}")]
    InvalidSetting {
        /// Name of the setting.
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
    /// A NaN or infinity in a measured state, reference or guess.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Position of the first offending entry.
        index: usize,
    },
    /// The dynamics could not be evaluated.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A user path constraint could not be evaluated.
    #[error("path constraint evaluation failed: {0}")]
    Constraint(String),
    /// Clarabel refused the problem data at setup.
    #[error("QP setup failed: {0}")]
    QpSetup(String),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, MpcError>;

pub(crate) fn check_len(what: &'static str, buf: &[f64], expected: usize) -> Result<()> {
    if buf.len() != expected {
        return Err(MpcError::ShapeMismatch { what, expected, actual: buf.len() });
    }
    Ok(())
}

pub(crate) fn check_finite(what: &'static str, buf: &[f64]) -> Result<()> {
    match buf.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(MpcError::NonFinite { what, index }),
        None => Ok(()),
    }
}
