//! The crate's error type.

use metampc_core::{ErrorKind, InvalidSetting, LengthMismatch, NonFinite};
use metampc_dynamics::DynamicsError;

/// Errors of problem setup and of bad input to the solver. A QP that fails is *not* an error:
/// it yields a fallback plan and a status (see [`crate::SolverStatus`]).
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    /// A setting of the problem or the solver outside its range.
    #[error(transparent)]
    InvalidSetting(#[from] InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// A buffer of the wrong length.
    #[error(transparent)]
    ShapeMismatch(#[from] LengthMismatch),
    /// A NaN or infinity in a measured state, reference or guess (or in the QP data built from
    /// them).
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// The dynamics could not be evaluated.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A user path constraint could not be evaluated.
    #[error("path constraint evaluation failed: {0}")]
    Constraint(String),
    /// A QP snapshot's text form could not be read.
    #[error("QP snapshot: {0}")]
    Snapshot(String),
    /// Clarabel refused the problem data at setup.
    #[error("QP setup failed: {0}")]
    QpSetup(String),
    /// [`RtiSolver::solve_interruptible`](crate::RtiSolver::solve_interruptible) was asked to
    /// stop.
    #[error(transparent)]
    Interrupted(#[from] metampc_core::Interrupted),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, MpcError>;

impl MpcError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            MpcError::Dynamics(e) => e.kind(),
            MpcError::Interrupted(e) => e.kind(),
            MpcError::InvalidSetting(_) | MpcError::Limit(_) => ErrorKind::Configuration,
            MpcError::QpSetup(_) | MpcError::Constraint(_) => ErrorKind::Solver,
            MpcError::ShapeMismatch(_) | MpcError::NonFinite(_) | MpcError::Snapshot(_) => ErrorKind::BadInput,
        }
    }
}

pub(crate) fn check_len(what: &'static str, buf: &[f64], expected: usize) -> Result<()> {
    Ok(metampc_core::check_len(what, buf, expected)?)
}

pub(crate) fn check_finite(what: &'static str, buf: &[f64]) -> Result<()> {
    Ok(metampc_core::check_finite(what, buf)?)
}
