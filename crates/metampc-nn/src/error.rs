//! The crate's error type.

use std::fmt;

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
    /// A NaN or infinity where only finite numbers make sense.
    #[error("{what} contains a non-finite value (NaN or inf) at flat index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Position of the first non-finite entry.
        index: usize,
    },
    /// An architecture that cannot be built.
    #[error("invalid architecture {sizes:?}: {reason}")]
    InvalidArchitecture {
        /// The requested layer sizes.
        sizes: Vec<usize>,
        /// Why it is invalid.
        reason: &'static str,
    },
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
    #[error("invalid setting `{name}` = {value}: {reason}")]
    InvalidSetting {
        /// Name of the setting.
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The valid range.
        reason: &'static str,
    },
    /// An optimizer step whose gradient was not finite; parameters and state are unchanged.
    #[error("refused optimizer step: gradient entry {index} is not finite; parameters unchanged")]
    NonFiniteGradient {
        /// Position of the first non-finite gradient entry.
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
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, NnError>;

/// True when every entry is finite. Branch-free so it vectorizes: `x * 0` is 0 for finite `x`
/// and NaN for NaN or infinity, and NaN survives the sums.
pub fn all_finite(values: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = values.chunks_exact(8);
    let tail = chunks.remainder();
    for chunk in chunks {
        for j in 0..8 {
            acc[j] += chunk[j] * 0.0;
        }
    }
    acc.iter().chain(tail).all(|v| v.is_finite())
}

/// Returns the first non-finite entry of `values` as an error.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    if all_finite(values) {
        return Ok(());
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(NnError::NonFinite { what, index }),
        None => Ok(()),
    }
}
