//! What each experiment of the study needs, asked of the Rust side
//! ([`metampc::experiments::plan`]): sweeps and other drivers use these instead of restating
//! which initialization an experiment starts from or which settings train it.

use metampc::experiments::paper::PaperConfig;
use metampc::experiments::plan::{StudyExperiment, StudyInit};
use metampc::experiments::progress::Interruptible;
use pyo3::prelude::*;

use super::{configure, to_python};
use crate::errors::{detach_interruptible, experiment_error};
use crate::nn::PyMlp;
use crate::progress::ProgressArg;

/// The names of the study's four experiments, in the paper's order.
///
/// Returns:
///     `["vanderpol", "cartpole", "quadrotor_stabilization", "quadrotor_tracking"]`.
#[pyfunction]
pub(super) fn study_experiments() -> Vec<&'static str> {
    StudyExperiment::ALL.iter().map(|e| e.name()).collect()
}

/// The meta-learned initialization an experiment's MetaMLP starts from.
///
/// Arguments:
///     experiment: One of `study_experiments()`.
///     config: Overrides of `paper_config()` (its `"tracking_init"` decides the tracking
///         experiment's). Default none.
///
/// Returns:
///     The system name `meta_init` takes: `"vanderpol"`, `"cartpole"`, `"quadrotor"` or
///     `"quadrotor_tracking"`.
///
/// Raises:
///     ConfigurationError: If `experiment` is unknown, or `config` has an unknown key or a
///         value out of its range.
#[pyfunction]
#[pyo3(signature = (experiment, config = None))]
pub(super) fn experiment_init(experiment: &str, config: Option<&Bound<'_, PyAny>>) -> PyResult<&'static str> {
    let experiment = StudyExperiment::from_name(experiment).map_err(experiment_error)?;
    let config = configure(PaperConfig::default(), config)?;
    Ok(experiment.init(&config).name())
}

/// A name of the training of one meta-learned initialization: equal for two configurations
/// exactly when their data collection and MAML settings for it are equal.
///
/// Arguments:
///     system: `"vanderpol"`, `"cartpole"`, `"quadrotor"` or `"quadrotor_tracking"`.
///     config: Overrides of `paper_config()`. Default none.
///
/// Returns:
///     16 hex digits.
///
/// Raises:
///     ConfigurationError: If `system` is unknown, or `config` has an unknown key or a value
///         out of its range.
#[pyfunction]
#[pyo3(signature = (system, config = None))]
pub(super) fn training_key(system: &str, config: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    let init = StudyInit::from_name(system).map_err(experiment_error)?;
    let config = configure(PaperConfig::default(), config)?;
    init.training_key(&config).map_err(experiment_error)
}

/// Runs one experiment of the study by name, with its settings taken from `config`: the same
/// as `run_vanderpol`, `run_cartpole` or `run_quadrotor` with `config`'s entry for it.
///
/// Arguments:
///     experiment: One of `study_experiments()`.
///     meta_init: The meta-learned float64 network for the MetaMLP
///         (`meta_init(experiment_init(...))`).
///     config: Overrides of `paper_config()` (the whole study's). Default none.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     The experiment's results as a dict, as its own `run_*` function returns them.
///
/// Raises:
///     BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
///     ConfigurationError: If `experiment` is unknown, `config` has an unknown key or a value
///         out of its range, or `meta_init` has the wrong architecture.
///     MetampcIOError: If a recording cannot be written.
#[pyfunction]
#[pyo3(signature = (experiment, meta_init, config = None, progress = None))]
pub(super) fn run_experiment<'py>(
    py: Python<'py>,
    experiment: &str,
    meta_init: &Bound<'_, PyMlp>,
    config: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let experiment = StudyExperiment::from_name(experiment).map_err(experiment_error)?;
    let config = configure(PaperConfig::default(), config)?;
    let mlp = crate::errors::shared(meta_init)?.float64()?.clone();
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let r = detach_interruptible(py, |stop| {
        experiment.run(&config, &mlp, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    to_python(py, &r.map_err(experiment_error)?)
}
