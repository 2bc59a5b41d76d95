//! The paper as a whole: its configuration, `run_paper`, the cached meta-training
//! (`meta_init`, `meta_inits`), the Van der Pol experiment, the ablations and recordings.

use std::path::PathBuf;

use metampc::experiments::ablation;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Interruptible;
use metampc::experiments::vanderpol::{self, VanDerPolConfig};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{configure, path_or, to_python};
use crate::errors::{config_error, experiment_error};
use crate::errors::{detach, detach_interruptible};
use crate::nn::PyMlp;
use crate::progress::ProgressArg;

/// Every setting of the study (docs/protocol.md), the defaults of `run_paper`.
///
/// Arguments:
///     preset: `"default"` (metampc's protocol), `"authors"` (every choice of the authors'
///         code together: docs/protocol.md, "The authors' preset") or `"authors_as_run"`
///         (theirs with the weights carried from trial to trial as their code most likely
///         did). Default `"default"`.
///
/// Returns:
///     A dict of plain values (JSON types) with one key per stage (`"vdp_data"`, `"vdp_meta"`,
///     `"vdp"`, `"cartpole_data"`, ...); edit it and pass it, or any part of it, to `run_paper`
///     or to the stage's function.
///
/// Raises:
///     ConfigurationError: If `preset` is unknown.
#[pyfunction]
#[pyo3(signature = (preset = "default"))]
pub(super) fn paper_config<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyAny>> {
    to_python(py, &PaperConfig::preset(preset).map_err(experiment_error)?)
}

/// Runs the whole study: data collection and meta-training (cached in `cache_dir`), the four
/// experiments, the claims. The GIL is released while it runs; trials run in parallel and the
/// results do not depend on the number of threads.
///
/// Arguments:
///     config: Overrides of `paper_config()`, nested like it (e.g.
///         `{"cartpole": {"trials": 10}}`); unknown keys are refused. Default none.
///     cache_dir: Where datasets and meta-learned weights are cached, keyed by everything that
///         determines them. Default `results/cache`.
///     progress: `True` (tqdm bars, the default here), `False`, or a callable
///         `progress(stage, done, total, metrics)` (see `metampc.progress`).
///     output: Also write the results as JSON to this file. Default none.
///     every_step: Add the adaptive controllers that update at every control step. Default
///         False.
///     record_dir: Record the first trial of every robot controller as MCAP files here. Default
///         none.
///     preset: The settings `config` overrides: `"default"`, `"authors"` or
///         `"authors_as_run"` (see `paper_config`). Default `"default"`.
///
/// Returns:
///     The results as a dict (the JSON the `paper` example writes: config, per-experiment
///     trials and summaries, claims), with the printed table under `"table"`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `preset` is unknown.
///     MetampcIOError: If the cache, `output` or `record_dir` cannot be written.
///     WeightsFileError: If a cached file is corrupted (delete it to retrain).
#[pyfunction]
#[pyo3(signature = (config = None, cache_dir = None, progress = None, output = None, every_step = false, record_dir = None, preset = "default"))]
#[allow(clippy::too_many_arguments)]
pub(super) fn run_paper<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    progress: Option<&Bound<'py, PyAny>>,
    output: Option<PathBuf>,
    every_step: bool,
    record_dir: Option<PathBuf>,
    preset: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let mut config = configure(PaperConfig::preset(preset).map_err(experiment_error)?, config)?;
    if every_step {
        config = config.with_every_step();
    }
    if let Some(dir) = &record_dir {
        config = config.with_recordings(dir);
    }
    let cache = path_or(cache_dir);
    let progress = ProgressArg::new(py, progress, true)?;
    let sink = progress.sink();
    let run = detach_interruptible(py, |stop| {
        paper::run(&config, &cache, &Interruptible { progress: sink, interrupt: stop }).map(|r| {
            let t = paper::table(&r);
            (r, t)
        })
    })?;
    progress.finish()?;
    let (results, table) = run.map_err(experiment_error)?;
    if let Some(path) = output {
        let text = serde_json::to_string(&results).map_err(|e| config_error(e.to_string()))?;
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|e| crate::errors::error(crate::errors::Kind::Io, e.to_string()))?;
        }
        std::fs::write(&path, text)
            .map_err(|e| crate::errors::error(crate::errors::Kind::Io, format!("{}: {e}", path.display())))?;
    }
    let out = to_python(py, &results)?;
    out.set_item("table", table)?;
    Ok(out)
}

/// The meta-learned initialization of one system: its data are collected and MAML trained only
/// when the cache has no entry for these settings, else both are loaded.
///
/// Arguments:
///     system: `"vanderpol"`, `"cartpole"`, `"quadrotor"` (the stabilization data) or
///         `"quadrotor_tracking"` (the tracking experiment's own, on data flown to four
///         targets).
///     config: Overrides of `paper_config()` (its `*_data` and `*_meta` parts matter here).
///         Default none.
///     cache_dir: The cache. Default `results/cache`.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     `(mlp, summary)`: the initialization and a dict of how it was obtained (cached or not,
///     path, final meta-loss, seconds).
///
/// Raises:
///     ConfigurationError: If `system` is unknown, or `config` has an unknown key or a value
///         out of its range.
///     MetampcIOError: If the cache cannot be read or written.
///     WeightsFileError: If a cached file is corrupted.
#[pyfunction]
#[pyo3(signature = (system, config = None, cache_dir = None, progress = None))]
pub(super) fn meta_init<'py>(
    py: Python<'py>,
    system: &str,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<(PyMlp, Bound<'py, PyAny>)> {
    let init = match system {
        "vanderpol" => paper::vanderpol_init,
        "cartpole" => paper::cartpole_init,
        "quadrotor" => paper::quadrotor_init,
        "quadrotor_tracking" => paper::quadrotor_tracking_init,
        other => {
            return Err(config_error(format!(
                "system: expected \"vanderpol\", \"cartpole\", \"quadrotor\" or \"quadrotor_tracking\", got {other:?}"
            )));
        }
    };
    let config = configure(PaperConfig::default(), config)?;
    let cache = path_or(cache_dir);
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let out =
        detach_interruptible(py, |stop| init(&config, &cache, &Interruptible { progress: sink, interrupt: stop }))?;
    progress.finish()?;
    let (mlp, summary) = out.map_err(experiment_error)?;
    Ok((PyMlp::wrap(mlp), to_python(py, &summary)?))
}

/// The three meta-learned initializations of the study, each as `meta_init` gives it.
///
/// Arguments:
///     config: Overrides of `paper_config()`. Default none.
///     cache_dir: The cache. Default `results/cache`.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     `{"vanderpol": Mlp, "cartpole": Mlp, "quadrotor": Mlp, "summaries": {name: dict}}`,
///     and `"quadrotor_tracking": Mlp` when `config["tracking_init"]` is `"own"`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range.
///     MetampcIOError: If the cache cannot be read or written.
///     WeightsFileError: If a cached file is corrupted.
#[pyfunction]
#[pyo3(signature = (config = None, cache_dir = None, progress = None))]
pub(super) fn meta_inits<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = configure(PaperConfig::default(), config)?;
    let cache = path_or(cache_dir);
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let inits = detach_interruptible(py, |stop| {
        paper::meta_inits(&config, &cache, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let inits = inits.map_err(experiment_error)?;
    let d = PyDict::new(py);
    d.set_item("vanderpol", PyMlp::wrap(inits.vanderpol))?;
    d.set_item("cartpole", PyMlp::wrap(inits.cartpole))?;
    d.set_item("quadrotor", PyMlp::wrap(inits.quadrotor))?;
    if let Some(tracking) = inits.quadrotor_tracking {
        d.set_item("quadrotor_tracking", PyMlp::wrap(tracking))?;
    }
    let summaries = PyDict::new(py);
    for (name, s) in &inits.summaries {
        summaries.set_item(name, to_python(py, s)?)?;
    }
    d.set_item("summaries", summaries)?;
    Ok(d)
}

/// Experiment 1, Van der Pol prediction: every second, the nominal model and the nominal model
/// plus a residual MLP (fresh, or the MetaMLP) fine-tuned on the previous second's samples
/// predict the next second of the true oscillator; the error is each segment's RMSE.
///
/// Arguments:
///     meta_init: The meta-learned float64 network for the MetaMLP (e.g.
///         `meta_init("vanderpol")[0]`).
///     config: Overrides of `paper_config()["vdp"]`. Default none.
///
/// Returns:
///     The experiment's results as a dict (per-model segment errors and trajectories).
///
/// Raises:
///     BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture.
#[pyfunction]
#[pyo3(signature = (meta_init, config = None))]
pub(super) fn run_vanderpol<'py>(
    py: Python<'py>,
    meta_init: &Bound<'_, PyMlp>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let meta_init = crate::errors::shared(meta_init)?;
    let meta_init = &*meta_init;
    let config = configure(VanDerPolConfig::default(), config)?;
    let mlp = meta_init.float64()?.clone();
    let r = detach_interruptible(py, |stop| vanderpol::run_interruptible(&config, &mlp, stop))?
        .map_err(experiment_error)?;
    to_python(py, &r)
}

/// The ablation study: each protocol choice changed alone from the default (warm start,
/// initial plan, nominal fallback, stage-cost scaling, update grid, physics rate, cart-pole
/// data, tracking protocol and initialization, trial seeds), on the robot experiments it can
/// affect. Initializations come from the cache (a factor that changes data or MAML settings
/// trains its own once). About 10 minutes on 2 cores with a warm cache.
///
/// Arguments:
///     config: Overrides of `paper_config()`, the base every factor changes. Default none.
///     cache_dir: The cache. Default `results/cache`.
///     factors: Names of the factors to run (`"default"`, `"warm start: keep"`, ...). Default
///         all but `"plant: PyBullet"` (the trials on PyBullet, `pip install metampc[sim]`),
///         which runs when named.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     `{"rows": [{"factor", "experiment", "cells": [{"controller", "mean", "median",
///     "crashes", "early", "late", "success_rate", "time_to_stabilize", "fallback_steps",
///     "acceptance"}, ...]}, ...], "factors": [[name, description], ...], "seconds",
///     "table"}`, cells in the order nominal, MLP, MetaMLP.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or a
///         factor is unknown.
///     MetampcIOError: If the cache cannot be read or written.
#[pyfunction]
#[pyo3(signature = (config = None, cache_dir = None, factors = None, progress = None))]
pub(super) fn run_ablations<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    factors: Option<Vec<String>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let config = configure(PaperConfig::default(), config)?;
    let mut all = ablation::factors();
    if let Some(names) = &factors {
        // The simulator rows run by name only (docs/decisions.md, "Plants from users' simulators").
        all.extend(ablation::simulator_factors());
        let known: Vec<&str> = all.iter().map(|f| f.name).collect();
        if let Some(bad) = names.iter().find(|n| !known.contains(&n.as_str())) {
            return Err(config_error(format!("factors: unknown factor {bad:?}; known: {known:?}")));
        }
        all.retain(|f| names.iter().any(|n| n == f.name));
    }
    let cache = path_or(cache_dir);
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let out = detach_interruptible(py, |stop| {
        ablation::run(&config, &all, &cache, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let results = out.map_err(experiment_error)?;
    let table = ablation::table(&results);
    let out = to_python(py, &results)?;
    out.set_item("table", table)?;
    Ok(out)
}

/// Reads an MCAP recording written with `run_paper(record_dir=...)`.
///
/// Arguments:
///     path: The `.mcap` file.
///
/// Returns:
///     `{topic: [message, ...]}`, each message the decoded JSON dict (its time under `"t"`),
///     in log order.
///
/// Raises:
///     MetampcIOError: If the file cannot be read or is not a metampc recording.
#[pyfunction]
pub(super) fn read_recording(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let messages = detach(py, || metampc::record::read_recording(&path))?
        .map_err(|e| crate::errors::error(crate::errors::Kind::Io, format!("{}: {e}", path.display())))?;
    let out = PyDict::new(py);
    for message in &messages {
        let list = match out.get_item(&message.topic)? {
            Some(l) => l,
            None => {
                let l = pyo3::types::PyList::empty(py).into_any();
                out.set_item(&message.topic, &l)?;
                l
            }
        };
        list.call_method1("append", (to_python(py, &message.value)?,))?;
    }
    Ok(out)
}
