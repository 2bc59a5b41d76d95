//! The crate's error type.

use metampc_core::{ErrorKind, InvalidSetting, LengthMismatch, NonFinite};
use metampc_dynamics::DynamicsError;

/// Errors of plant setup and of bad input to a plant. A state that blows up is not an error: it
/// ends the episode with a status ([`crate::EpisodeStatus`]).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A buffer of the wrong length.
    #[error(transparent)]
    ShapeMismatch(#[from] LengthMismatch),
    /// A NaN or infinity in an input or initial state.
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// A physical parameter or setting outside its range.
    #[error(transparent)]
    InvalidSetting(#[from] InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// A step after the episode ended (reset first).
    #[error("the episode has ended ({0}); call reset")]
    EpisodeOver(String),
    /// An external simulator ([`crate::Simulator`]) failed: an exception, a state it could not
    /// report.
    #[error("the simulator failed in {during}: {message}")]
    Simulator {
        /// The call that failed (`"reset"`, `"step"`, `"measure"`).
        during: &'static str,
        /// What it said.
        message: String,
    },
    /// The model of an analytic plant failed.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, SimError>;

impl SimError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            SimError::Dynamics(e) => e.kind(),
            SimError::InvalidSetting(_) | SimError::Limit(_) => ErrorKind::Configuration,
            SimError::EpisodeOver(_) | SimError::Simulator { .. } => ErrorKind::Solver,
            SimError::ShapeMismatch(_) | SimError::NonFinite(_) => ErrorKind::BadInput,
        }
    }
}

pub(crate) fn check_vector(what: &'static str, v: &[f64], expected: usize) -> Result<()> {
    metampc_core::check_len(what, v, expected)?;
    Ok(metampc_core::check_finite(what, v)?)
}
