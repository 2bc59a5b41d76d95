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
    add_functions!(
        m,
        paper_config: "(preset: str) -> dict[str, Any]",
        run_paper: "(config: _Config | None, cache_dir: str | os.PathLike[str] | None, progress: _Progress, output: str | os.PathLike[str] | None, every_step: bool, record_dir: str | os.PathLike[str] | None, preset: str) -> dict[str, Any]",
        meta_init: "(system: str, config: _Config | None, cache_dir: str | os.PathLike[str] | None, progress: _Progress) -> tuple[Mlp, dict[str, Any]]",
        meta_inits: "(config: _Config | None, cache_dir: str | os.PathLike[str] | None, progress: _Progress) -> dict[str, Any]",
        run_vanderpol: "(meta_init: Mlp, config: _Config | None) -> dict[str, Any]",
        run_cartpole: "(meta_init: Mlp, config: _Config | None, progress: _Progress, plant: Callable[..., Any] | None, nominal: Mapping[str, float] | None, ocp: Ocp | None) -> dict[str, Any]",
        run_quadrotor: "(task: QuadrotorTask, meta_init: Mlp, config: _Config | None, progress: _Progress, plant: Callable[..., Any] | None, nominal: Mapping[str, float] | None, ocp: Ocp | None) -> dict[str, Any]",
        replay_trials: "(experiment: str, meta_init: Mlp, records: Sequence[Mapping[str, Any]], config: _Config | None, controller: str, preset: str) -> list[dict[str, Any]]",
        circle_reference: "(t: float) -> _F64Array",
        collect_cartpole_dataset: "(config: _Config | None, tasks: Sequence[Mapping[str, float]] | None) -> Dataset",
        collect_quadrotor_dataset: "(config: _Config | None, tasks: Sequence[Mapping[str, float]] | None) -> Dataset",
        collect_van_der_pol_dataset: "(config: _Config | None) -> Dataset",
        meta_train: "(name: str, dataset: Dataset, config: _Config | None, cache_dir: str | os.PathLike[str] | None, progress: _Progress) -> tuple[Mlp, dict[str, Any]]",
        run_ablations: "(config: _Config | None, cache_dir: str | os.PathLike[str] | None, factors: Sequence[str] | None, progress: _Progress) -> dict[str, Any]",
        study_experiments: "() -> list[str]",
        experiment_init: "(experiment: str, config: _Config | None) -> str",
        training_key: "(system: str, config: _Config | None) -> str",
        run_experiment: "(experiment: str, meta_init: Mlp, config: _Config | None, progress: _Progress) -> dict[str, Any]",
        read_recording: "(path: str | os.PathLike[str]) -> dict[str, list[dict[str, Any]]]",
    );
    Ok(())
}
