//! The crate's error type.

use metampc_dynamics::DynamicsError;

/// Errors of plant setup and of bad input to a plant. A state that blows up is not an error: it
/// ends the episode with a status ([`crate::EpisodeStatus`]).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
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
    /// A NaN or infinity in an input or initial state.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Position of the first offending entry.
        index: usize,
    },
    /// A physical parameter or setting outside its range.
    #[error("invalid setting `{name}`: {reason}")]
    InvalidSetting {
        /// Name.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// A step after the episode ended (reset first).
    #[error("the episode has ended ({0}); call reset")]
    EpisodeOver(String),
    /// The model of an analytic plant failed.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, SimError>;

pub(crate) fn check_vector(what: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(SimError::ShapeMismatch { what, expected, actual: v.len() });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(SimError::NonFinite { what, index });
    }
    Ok(())
}
