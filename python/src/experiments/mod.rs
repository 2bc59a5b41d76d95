//! Bindings of the experiment pipeline: configurations and results as plain dicts (the JSON
//! the Rust examples write), datasets, data collection, cached meta-training, and the four
//! experiments.
//!
//! A configuration argument is a dict that may give only some keys: it is merged onto the
//! defaults (docs/protocol.md (experiments)), and an unknown key is a `ConfigurationError`.
//!
//! One file per topic: paper_runs.rs, robot_runs.rs, datasets.rs, plan.rs (what each experiment
//! needs, and a run of any by name).

use std::path::PathBuf;

use pyo3::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::errors::config_error;

mod datasets;
mod paper_runs;
mod plan;
mod robot_runs;

use datasets::{
    PyDataset, collect_cartpole_dataset, collect_quadrotor_dataset, collect_van_der_pol_dataset, meta_train,
};
use paper_runs::{meta_init, meta_inits, paper_config, read_recording, run_ablations, run_paper, run_vanderpol};
use plan::{experiment_init, run_experiment, study_experiments, training_key};
use robot_runs::{PyQuadrotorTask, circle_reference, replay_trials, run_cartpole, run_quadrotor};

/// `value` as Python objects (through `json.loads`, so dicts, lists, floats, ints, None).
fn to_python<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| config_error(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Python objects as JSON (through `json.dumps`).
fn from_python(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    let text: String = obj
        .py()
        .import("json")?
        .call_method1("dumps", (obj,))
        .map_err(|e| config_error(format!("config: not JSON-serializable ({e})")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| config_error(e.to_string()))
}

/// `defaults` with the keys of `overrides` laid over them
/// ([`metampc::experiments::validate::with_overrides`]).
fn configure<T: Serialize + DeserializeOwned>(defaults: T, overrides: Option<&Bound<'_, PyAny>>) -> PyResult<T> {
    let Some(overrides) = overrides.filter(|o| !o.is_none()) else {
        return Ok(defaults);
    };
    metampc::experiments::validate::with_overrides(&defaults, from_python(overrides)?)
        .map_err(|e| config_error(format!("config: {e}")))
}

fn path_or(dir: Option<PathBuf>) -> PathBuf {
    dir.unwrap_or_else(|| PathBuf::from("results/cache"))
}

/// Registers the classes and functions of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyQuadrotorTask>()?;
    m.add_class::<PyDataset>()?;
    m.add_function(wrap_pyfunction!(paper_config, m)?)?;
    m.add_function(wrap_pyfunction!(run_paper, m)?)?;
    m.add_function(wrap_pyfunction!(meta_init, m)?)?;
    m.add_function(wrap_pyfunction!(meta_inits, m)?)?;
    m.add_function(wrap_pyfunction!(run_vanderpol, m)?)?;
    m.add_function(wrap_pyfunction!(run_cartpole, m)?)?;
    m.add_function(wrap_pyfunction!(run_quadrotor, m)?)?;
    m.add_function(wrap_pyfunction!(replay_trials, m)?)?;
    m.add_function(wrap_pyfunction!(circle_reference, m)?)?;
    m.add_function(wrap_pyfunction!(collect_cartpole_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(collect_quadrotor_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(collect_van_der_pol_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(meta_train, m)?)?;
    m.add_function(wrap_pyfunction!(read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(run_ablations, m)?)?;
    m.add_function(wrap_pyfunction!(study_experiments, m)?)?;
    m.add_function(wrap_pyfunction!(experiment_init, m)?)?;
    m.add_function(wrap_pyfunction!(training_key, m)?)?;
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    Ok(())
}
