//! The crate's error type.

use std::fmt;

use metampc_core::{ErrorKind, InvalidSetting, NonFinite};

/// A tensor shape, displayed like numpy's `(20, 8)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Shape(pub Vec<usize>);

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "(")?;
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{d}")?;
        }
        if self.0.len() == 1 {
            write!(f, ",")?;
        }
        write!(f, ")")
    }
}

impl<const N: usize> From<[usize; N]> for Shape {
    fn from(dims: [usize; N]) -> Self {
        Shape(dims.to_vec())
    }
}

/// Everything that can go wrong in the neural core.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// An array does not have the shape the operation needs.
    #[error("{what}: expected shape {expected}, got {actual}")]
    ShapeMismatch {
        /// Which argument.
        what: &'static str,
        /// The shape that was needed.
        expected: Shape,
        /// The shape that was given.
        actual: Shape,
    },
    /// A flat batch whose length is not a whole number of rows.
    #[error("{what}: flat length {len} is not a multiple of the row width {width} (expected shape (batch, {width}))")]
    RaggedBatch {
        /// Which argument.
        what: &'static str,
        /// Length of the flat array.
        len: usize,
        /// Width of one row.
        width: usize,
    },
    /// A batch with no samples.
    #[error("{what}: the batch is empty (expected at least one sample)")]
    EmptyBatch {
        /// Which argument.
        what: &'static str,
    },
    /// A batch larger than the workspace was built for.
    #[error("{what}: batch of {actual} samples exceeds the workspace capacity of {capacity}")]
    BatchTooLarge {
        /// Which argument.
        what: &'static str,
        /// Samples in the batch.
        actual: usize,
        /// Samples the workspace holds.
        capacity: usize,
    },
    /// A NaN or infinity where only finite numbers make sense (the index is flat).
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// Weights or a workspace built for another architecture.
    #[error("architecture mismatch: expected {expected}, got {actual}")]
    ArchitectureMismatch {
        /// The architecture in use.
        expected: String,
        /// The one that was given.
        actual: String,
    },
    /// A task has fewer samples than the support and query sets need.
    #[error("task {task}: needs {needed} samples (support + query), has {available}")]
    NotEnoughSamples {
        /// Index of the task.
        task: usize,
        /// Support plus query size.
        needed: usize,
        /// Samples the task has.
        available: usize,
    },
    /// A setting outside its valid range.
    #[error(transparent)]
    InvalidSetting(#[from] InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// An optimizer step whose gradient was not finite; parameters and state are unchanged.
    #[error("refused optimizer step: gradient entry {index} is not finite; parameters unchanged")]
    NonFiniteGradient {
        /// Position of the first non-finite gradient entry.
        index: usize,
    },
    /// An optimizer step with finite inputs whose result would not be finite (an overflow);
    /// parameters and state are unchanged.
    #[error(
        "refused optimizer step: entry {index} of the parameters or moments would overflow to a non-finite value; parameters unchanged (lower the learning rate)"
    )]
    NonFiniteStep {
        /// Position of the first entry that would not be finite.
        index: usize,
    },
    /// A weights file that cannot be read as metampc MLP weights.
    #[error("invalid weights file: {0}")]
    InvalidWeights(String),
    /// An I/O failure while saving or loading.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file involved.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A save refused (the target is not a regular file) or failed.
    #[error(transparent)]
    File(#[from] metampc_core::FileError),
    /// The caller asked the computation to stop (see `metampc_core::interrupt`).
    #[error(transparent)]
    Interrupted(#[from] metampc_core::Interrupted),
    /// A kernel path this CPU cannot run was requested.
    #[error(transparent)]
    UnsupportedSimd(#[from] metampc_core::simd::UnsupportedSimd),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, NnError>;

impl NnError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            NnError::Interrupted(e) => e.kind(),
            NnError::InvalidSetting(_) | NnError::Limit(_) => ErrorKind::Configuration,
            NnError::UnsupportedSimd(e) => e.kind(),
            NnError::InvalidWeights(_) => ErrorKind::WeightsFile,
            NnError::Io { .. } => ErrorKind::Io,
            NnError::File(e) => e.kind(),
            NnError::ShapeMismatch { .. }
            | NnError::RaggedBatch { .. }
            | NnError::EmptyBatch { .. }
            | NnError::BatchTooLarge { .. }
            | NnError::NonFinite(_)
            | NnError::ArchitectureMismatch { .. }
            | NnError::NotEnoughSamples { .. }
            | NnError::NonFiniteGradient { .. }
            | NnError::NonFiniteStep { .. } => ErrorKind::BadInput,
        }
    }
}

pub use metampc_core::all_finite;

/// Returns the first non-finite entry of `values` as an error.
pub(crate) fn check_finite<T: metampc_core::Real>(what: &'static str, values: &[T]) -> Result<()> {
    Ok(metampc_core::check_finite(what, values)?)
}
