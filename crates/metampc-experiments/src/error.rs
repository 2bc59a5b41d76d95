//! The crate's error type.

/// Everything that can stop an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A setting outside its range.
    #[error(transparent)]
    InvalidSetting(#[from] metampc_core::InvalidSetting),
    /// A size above its documented limit (see `metampc_core::limits`).
    #[error(transparent)]
    Limit(#[from] metampc_core::LimitExceeded),
    /// The caller asked the computation to stop (see `metampc_core::interrupt`); the caches
    /// hold only whole files.
    #[error(transparent)]
    Interrupted(#[from] metampc_core::Interrupted),
    /// A dataset or cache file that cannot be used.
    #[error("dataset/cache error: {0}")]
    Data(String),
    /// A save refused (the target is not a regular file), or a file too large to read.
    #[error(transparent)]
    File(#[from] metampc_core::FileError),
    /// File-system failure.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The neural core.
    #[error(transparent)]
    Nn(#[from] metampc_nn::NnError),
    /// The dynamics.
    #[error(transparent)]
    Dynamics(#[from] metampc_dynamics::DynamicsError),
    /// The MPC.
    #[error(transparent)]
    Mpc(#[from] metampc_mpc::MpcError),
    /// A plant.
    #[error(transparent)]
    Sim(#[from] metampc_sim::SimError),
    /// The adapter.
    #[error(transparent)]
    Adapt(#[from] metampc_adapt::AdaptError),
    /// A recording.
    #[error(transparent)]
    Record(#[from] metampc_record::RecordError),
    /// JSON encoding.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, ExperimentError>;

impl ExperimentError {
    /// What kind of failure this is.
    pub fn kind(&self) -> metampc_core::ErrorKind {
        use metampc_core::ErrorKind;
        match self {
            ExperimentError::Nn(e) => e.kind(),
            ExperimentError::Dynamics(e) => e.kind(),
            ExperimentError::Mpc(e) => e.kind(),
            ExperimentError::Sim(e) => e.kind(),
            ExperimentError::Adapt(e) => e.kind(),
            ExperimentError::Record(e) => e.kind(),
            ExperimentError::Interrupted(e) => e.kind(),
            ExperimentError::InvalidSetting(_) | ExperimentError::Limit(_) | ExperimentError::Json(_) => {
                ErrorKind::Configuration
            }
            ExperimentError::Io { .. } => ErrorKind::Io,
            ExperimentError::File(e) => e.kind(),
            ExperimentError::Data(_) => ErrorKind::WeightsFile,
        }
    }
}

pub(crate) fn io_error(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ExperimentError + '_ {
    move |source| ExperimentError::Io { path: path.display().to_string(), source }
}

/// An [`ExperimentError`] for the setting `name` and why it is refused.
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> ExperimentError {
    ExperimentError::from(metampc_core::InvalidSetting::new(name, reason.into()))
}
