//! What kind of failure an error is, whichever crate raised it: one vocabulary that every
//! crate's error enum maps its variants onto with `kind()` (by an exhaustive match, so that a
//! new variant cannot be added without saying its kind), and that the Python bindings turn into
//! one exception class each, with no table of their own.

/// The kind of a metampc error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// An input of the wrong shape or value: a buffer of the wrong length, a NaN or infinity,
    /// an empty or ragged batch, weights of another architecture.
    BadInput,
    /// A setting out of its valid range, a size above its limit, a model or problem that cannot
    /// be posed as given.
    Configuration,
    /// A computation that could not produce a result from valid inputs: a failing model
    /// evaluation, a QP that could not be set up, a simulator that refused a step.
    Solver,
    /// Weights or data that cannot be read or used: corrupted, of another format, or
    /// inconsistent with what they claim to be.
    WeightsFile,
    /// The file system or an external tool (the C compiler) said no.
    Io,
    /// The caller asked the computation to stop (see [`crate::interrupt`]).
    Interrupted,
}

impl ErrorKind {
    /// Every kind, in declaration order.
    pub const ALL: [ErrorKind; 6] = [
        ErrorKind::BadInput,
        ErrorKind::Configuration,
        ErrorKind::Solver,
        ErrorKind::WeightsFile,
        ErrorKind::Io,
        ErrorKind::Interrupted,
    ];
}

impl crate::InvalidSetting {
    /// [`ErrorKind::Configuration`].
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Configuration
    }
}

impl crate::LimitExceeded {
    /// [`ErrorKind::Configuration`]: a size above its documented limit is a setting out of range.
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Configuration
    }
}

impl crate::LengthMismatch {
    /// [`ErrorKind::BadInput`].
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::BadInput
    }
}

impl crate::NonFinite {
    /// [`ErrorKind::BadInput`].
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::BadInput
    }
}

impl crate::Interrupted {
    /// [`ErrorKind::Interrupted`].
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Interrupted
    }
}

impl crate::FileError {
    /// [`ErrorKind::Io`]: a file that is not a regular one, too large or unreadable.
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Io
    }
}

impl crate::simd::UnsupportedSimd {
    /// [`ErrorKind::Configuration`]: an instruction set this CPU does not have was asked for.
    pub fn kind(&self) -> ErrorKind {
        ErrorKind::Configuration
    }
}
