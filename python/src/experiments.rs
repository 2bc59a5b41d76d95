//! Bindings of the experiment pipeline: configurations and results as plain dicts (the JSON
//! the Rust examples write), datasets, data collection, cached meta-training, and the four
//! experiments.
//!
//! A configuration argument is a dict that may give only some keys: it is merged onto the
//! defaults (docs/protocol.md (experiments)), and an unknown key is a `ConfigurationError`.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use std::path::PathBuf;

use metampc::dynamics::{CartPoleParams, QuadrotorParams};
use metampc::experiments::ablation;
use metampc::experiments::dataset::{self, CollectionConfig, Dataset, TaskSamples, VanDerPolCollection};
use metampc::experiments::metatrain::{self, MetaTrainingConfig};
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::{Interruptible, Quiet};
use metampc::experiments::robots::{self, RobotExperimentConfig};
use metampc::experiments::systems::{self, CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use metampc::experiments::vanderpol::{self, VanDerPolConfig};
use metampc::sim::tasks::{self, TaskSampling};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::convert::{expect_rows, matrix, to_matrix, to_vector};
use crate::errors::{bad_input, config_error, experiment_error};
use crate::errors::{detach, detach_interruptible};
use crate::external::PyPlantFactory;
use crate::mpc::PyOcp;
use crate::nn::PyMlp;
use crate::progress::ProgressArg;
use metampc::experiments::plants::{PlantFactory, Retargeted};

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

mirror_enum! {
    /// The quadrotor's two experiments, for `run_quadrotor`.
    ///
    /// Members:
    ///     STABILIZE: Hold `[0, 0, 1, 0, 0, 0]` (experiment 3).
    ///     TRACK: Follow the circle of centre (0, 1) and radius 0.5 m with a period of 15 s
    ///         (experiment 4, `circle_reference`).
    "QuadrotorTask": PyQuadrotorTask <=> QuadrotorTask {
        /// Hold `[0, 0, 1, 0, 0, 0]` (experiment 3).
        STABILIZE = Stabilize,
        /// Follow the circle of centre (0, 1), radius 0.5 m, period 15 s (experiment 4).
        TRACK = Track,
    }
}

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
fn paper_config<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyAny>> {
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
fn run_paper<'py>(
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
fn meta_init<'py>(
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
fn meta_inits<'py>(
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
///     meta_init: The meta-learned network for the MetaMLP (e.g. `meta_init("vanderpol")[0]`).
///     config: Overrides of `paper_config()["vdp"]`. Default none.
///
/// Returns:
///     The experiment's results as a dict (per-model segment errors and trajectories).
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture.
#[pyfunction]
#[pyo3(signature = (meta_init, config = None))]
fn run_vanderpol<'py>(
    py: Python<'py>,
    meta_init: &Bound<'_, PyMlp>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let meta_init = crate::errors::shared(meta_init)?;
    let meta_init = &*meta_init;
    let config = configure(VanDerPolConfig::default(), config)?;
    let mlp = meta_init.inner.clone();
    let r = detach_interruptible(py, |stop| vanderpol::run_interruptible(&config, &mlp, stop))?
        .map_err(experiment_error)?;
    to_python(py, &r)
}

/// The robot of a run with a user's plant: its own nominal model and MPC problem if given.
fn retargeted<R: systems::Robot>(
    robot: R,
    defaults: R::Params,
    nominal: Option<&Bound<'_, PyAny>>,
    ocp: Option<&PyOcp>,
) -> PyResult<Retargeted<R>>
where
    R::Params: Serialize + DeserializeOwned,
{
    let nominal = match nominal.filter(|n| !n.is_none()) {
        Some(n) => Some(configure(defaults, Some(n))?),
        None => None,
    };
    Ok(Retargeted { robot, nominal, ocp: ocp.map(|o| o.inner.clone()) })
}

/// A `plant=` argument: a callable factory, or none.
fn plant_factory(plant: Option<&Bound<'_, PyAny>>) -> PyResult<Option<PyPlantFactory>> {
    match plant.filter(|p| !p.is_none()) {
        None => Ok(None),
        Some(p) if p.is_callable() => Ok(Some(PyPlantFactory::callable(p.clone().unbind()))),
        Some(p) => Err(bad_input(format!(
            "plant: expected a callable (seed, system, experiment, control_period, substeps, gravity) -> \
             simulator, got {}",
            p.get_type().name()?
        ))),
    }
}

/// Experiment 2, cart-pole stabilization: the nominal MPC, the MLP and the MetaMLP adaptive
/// MPCs on the rapier cart-pole (or the plant `config["plant"]` names, or the plants of
/// `plant`), one trial per seed.
///
/// Arguments:
///     meta_init: The meta-learned network for the MetaMLP.
///     config: Overrides of `paper_config()["cartpole"]` (e.g. `{"trials": 10}`,
///         `{"plant": "pybullet"}`). Default none.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///     plant: A factory of the trials' plants, called as `plant(seed=, system=, experiment=,
///         control_period=, substeps=, gravity=)` once per trial and returning a simulator of
///         the `metampc.plants.SimulatorPlant` protocol (`metampc.plants`). Default none: the
///         plant `config["plant"]` names.
///     nominal: Overrides of the nominal parameters (`{"cart_mass", "pole_mass",
///         "half_length"}`) for a plant whose parameters are not ours. Default none.
///     ocp: The MPC problem instead of the paper's (its input bounds are the plant's actuator
///         limits). Default none.
///
/// Returns:
///     The experiment's results as a dict (per-controller trials and summaries).
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture, or `plant` is given with a
///         `config["plant"]` other than `"rapier"`.
///     BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
///     SolverError: If a simulator raised (the message holds its traceback).
///     MetampcIOError: If a recording cannot be written.
#[pyfunction]
#[pyo3(signature = (meta_init, config = None, progress = None, *, plant = None, nominal = None, ocp = None))]
fn run_cartpole<'py>(
    py: Python<'py>,
    meta_init: &Bound<'_, PyMlp>,
    config: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
    plant: Option<&Bound<'py, PyAny>>,
    nominal: Option<&Bound<'py, PyAny>>,
    ocp: Option<PyRef<'py, PyOcp>>,
) -> PyResult<Bound<'py, PyAny>> {
    let meta_init = crate::errors::shared(meta_init)?;
    let meta_init = &*meta_init;
    let config = configure(PaperConfig::default().cartpole, config)?;
    let robot = retargeted(CartPoleRobot, CartPoleParams::nominal(), nominal, ocp.as_deref())?;
    let factory = plant_factory(plant)?;
    let mlp = meta_init.inner.clone();
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let plants = factory.as_ref().map(|f| f as &dyn PlantFactory);
    let r = detach_interruptible(py, |stop| {
        robots::run_with_plants(&robot, &config, &mlp, plants, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let r = r.map_err(experiment_error)?;
    to_python(py, &r)
}

/// Experiments 3 and 4, quadrotor stabilization or circle tracking: the three controllers on
/// the rapier quadrotor (or the plant `config["plant"]` names, or the plants of `plant`), one
/// trial per seed.
///
/// Arguments:
///     task: `QuadrotorTask.STABILIZE` or `QuadrotorTask.TRACK`.
///     meta_init: The meta-learned network for the MetaMLP.
///     config: Overrides of `paper_config()["quadrotor_stabilization"]` (or
///         `["quadrotor_tracking"]`). Default none.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///     plant: A factory of the trials' plants, as for `run_cartpole`. Default none.
///     nominal: Overrides of the nominal parameters (`{"mass", "inertia", "arm_length",
///         "thrust_min", "thrust_max"}`). Default none.
///     ocp: The MPC problem instead of the paper's. Default none.
///
/// Returns:
///     The experiment's results as a dict (per-controller trials and summaries).
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture, or `plant` is given with a
///         `config["plant"]` other than `"rapier"`.
///     BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
///     SolverError: If a simulator raised (the message holds its traceback).
///     MetampcIOError: If a recording cannot be written.
#[pyfunction]
#[pyo3(signature = (task, meta_init, config = None, progress = None, *, plant = None, nominal = None, ocp = None))]
#[allow(clippy::too_many_arguments)]
fn run_quadrotor<'py>(
    py: Python<'py>,
    task: PyQuadrotorTask,
    meta_init: &Bound<'_, PyMlp>,
    config: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
    plant: Option<&Bound<'py, PyAny>>,
    nominal: Option<&Bound<'py, PyAny>>,
    ocp: Option<PyRef<'py, PyOcp>>,
) -> PyResult<Bound<'py, PyAny>> {
    let meta_init = crate::errors::shared(meta_init)?;
    let meta_init = &*meta_init;
    let defaults = PaperConfig::default();
    let (task, base): (QuadrotorTask, RobotExperimentConfig) = match task {
        PyQuadrotorTask::STABILIZE => (QuadrotorTask::Stabilize, defaults.quadrotor_stabilization),
        PyQuadrotorTask::TRACK => (QuadrotorTask::Track, defaults.quadrotor_tracking),
    };
    let config = configure(base, config)?;
    let robot = retargeted(QuadrotorRobot { task }, QuadrotorParams::nominal(), nominal, ocp.as_deref())?;
    let factory = plant_factory(plant)?;
    let mlp = meta_init.inner.clone();
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let plants = factory.as_ref().map(|f| f as &dyn PlantFactory);
    let r = detach_interruptible(py, |stop| {
        robots::run_with_plants(&robot, &config, &mlp, plants, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let r = r.map_err(experiment_error)?;
    to_python(py, &r)
}

/// Replays recorded trials (another implementation's states and inputs) through one of our
/// controllers: at each recorded state our MPC computes its input, while the recorded input
/// is what our adapter learns from and what leads to the next recorded state. Trials run in
/// order and carry weights as `config["carry_weights"]` says.
///
/// Arguments:
///     experiment: `"cartpole"`, `"quadrotor_stabilization"` or `"quadrotor_tracking"`.
///     meta_init: The meta-learned network for the MetaMLP (its shape matters for the others).
///     records: One dict per trial, `{"states": (K + 1, n), "inputs": (K, m)}` (lists or
///         arrays); trial `i` has seed `config["first_seed"] + i`.
///     config: The experiment's settings, overrides of `paper_config(preset)[experiment]`.
///         Default none.
///     controller: `"nominal"`, `"mlp"` or `"meta_mlp"`. Default `"mlp"`.
///     preset: The settings `config` overrides (see `paper_config`). Default `"default"`.
///
/// Returns:
///     One dict per trial: `inputs` (ours at each recorded state), `model_acceleration` (our
///     model's velocity derivatives at the recorded state and input), `measured_acceleration`
///     (the record's backward differences), `plant_next` (our plant one period after each
///     recorded state under the recorded input), `updates` (`[step, outcome]`),
///     `fallback_steps`, `control_period`.
///
/// Raises:
///     ConfigurationError: If a name is unknown, `config` has an unknown key or a value out of
///         its range, or a record has the wrong shape or a non-finite value.
#[pyfunction]
#[pyo3(signature = (experiment, meta_init, records, config = None, controller = "mlp", preset = "default"))]
fn replay_trials<'py>(
    py: Python<'py>,
    experiment: &str,
    meta_init: &Bound<'_, PyMlp>,
    records: &Bound<'py, PyAny>,
    config: Option<&Bound<'py, PyAny>>,
    controller: &str,
    preset: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let meta_init = crate::errors::shared(meta_init)?;
    let meta_init = &*meta_init;
    use metampc::adapt::Variant;
    let defaults = PaperConfig::preset(preset).map_err(experiment_error)?;
    let base = match experiment {
        "cartpole" => defaults.cartpole,
        "quadrotor_stabilization" => defaults.quadrotor_stabilization,
        "quadrotor_tracking" => defaults.quadrotor_tracking,
        other => {
            return Err(config_error(format!(
                "experiment: unknown {other:?}; known: cartpole, quadrotor_stabilization, quadrotor_tracking"
            )));
        }
    };
    let config = configure(base, config)?;
    let variant = match Variant::ALL.iter().find(|v| v.name() == controller) {
        Some(v) => *v,
        None => return Err(config_error(format!("controller: unknown {controller:?}; known: nominal, mlp, meta_mlp"))),
    };
    let records: Vec<robots::RecordedTrial> = serde_json::from_value(from_python_arrays(records)?)
        .map_err(|e| config_error(format!("records: {e} (expected dicts of \"states\" and \"inputs\")")))?;
    let choice = robots::ControllerChoice { variant, every_step: false };
    let mlp = meta_init.inner.clone();
    let out = py
        .detach(|| match experiment {
            "cartpole" => robots::replay(&CartPoleRobot, &config, choice, &mlp, &records),
            "quadrotor_stabilization" => {
                robots::replay(&QuadrotorRobot { task: QuadrotorTask::Stabilize }, &config, choice, &mlp, &records)
            }
            _ => robots::replay(&QuadrotorRobot { task: QuadrotorTask::Track }, &config, choice, &mlp, &records),
        })
        .map_err(experiment_error)?;
    to_python(py, &out)
}

/// Python objects as JSON, numpy arrays first turned into lists.
fn from_python_arrays(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    let py = obj.py();
    let default = pyo3::types::PyCFunction::new_closure(py, None, None, |args, _| -> PyResult<Py<PyAny>> {
        let item = args.get_item(0)?;
        match item.call_method0("tolist") {
            Ok(list) => Ok(list.unbind()),
            Err(_) => Err(pyo3::exceptions::PyTypeError::new_err("not JSON-serializable")),
        }
    })?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("default", default)?;
    let text: String = py
        .import("json")?
        .call_method("dumps", (obj,), Some(&kwargs))
        .map_err(|e| config_error(format!("records: not serializable ({e})")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| config_error(e.to_string()))
}

/// The circle reference of experiment 4: centre (0, 1), radius 0.5 m, period 15 s.
///
/// Arguments:
///     t: Time (s).
///
/// Returns:
///     The reference state `[x, x', z, z', th, th']` at `t` (m, m/s, rad, rad/s).
///
/// Raises:
///     TypeError: If `t` is not a number.
#[pyfunction]
fn circle_reference(py: Python<'_>, #[pyo3(from_py_with = crate::convert::real)] t: f64) -> Bound<'_, PyArray1<f64>> {
    let mut x = vec![0.0; 6];
    systems::circle_reference(t, &mut x);
    to_vector(py, x)
}

/// A meta-training dataset: per task, network inputs `[x; u]` and residual targets. Stored as
/// one safetensors file (format `metampc-dataset/1`, readable with
/// `safetensors.numpy.load_file`). `len(dataset)` is the number of tasks.
///
/// Threads: one Dataset serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Dataset, or put a lock around a shared one.
///
/// Arguments:
///     system: Which system the data are of (`"cartpole"`, `"quadrotor"`, `"vanderpol"` pick
///         the study's MAML settings in `meta_train`; any other name is allowed).
///     tasks: `[(inputs (k, input_dim), targets (k, target_dim)), ...]`, at least one task,
///         each with at least one sample and the same widths.
///     descriptions: One text per task (e.g. its parameters as JSON). Default empty.
///
/// Raises:
///     BadInputError: If there is no task, a task has no sample, or a shape or dtype is wrong.
#[pyclass(module = "metampc._metampc", name = "Dataset")]
pub struct PyDataset {
    inner: Dataset,
}

#[pymethods]
impl PyDataset {
    #[new]
    #[pyo3(signature = (system, tasks, descriptions = None))]
    fn new(system: String, tasks: &Bound<'_, PyAny>, descriptions: Option<Vec<String>>) -> PyResult<Self> {
        let mut out = Vec::new();
        let (mut input_dim, mut target_dim) = (None, None);
        for (i, item) in tasks.try_iter()?.enumerate() {
            let (x, y): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                item?.extract().map_err(|_| bad_input(format!("tasks[{i}]: expected (inputs, targets)")))?;
            let xm = matrix(&x, &format!("tasks[{i}] inputs"), input_dim)?;
            let ym = matrix(&y, &format!("tasks[{i}] targets"), target_dim)?;
            expect_rows(&ym, &format!("tasks[{i}] targets"), xm.rows)?;
            if xm.rows == 0 {
                return Err(bad_input(format!("tasks[{i}]: no samples")));
            }
            input_dim = Some(xm.cols);
            target_dim = Some(ym.cols);
            let description = descriptions.as_ref().and_then(|d| d.get(i).cloned()).unwrap_or_default();
            out.push(TaskSamples { description, inputs: xm.data, targets: ym.data });
        }
        if out.is_empty() {
            return Err(bad_input("tasks: expected at least one task"));
        }
        let inner = Dataset {
            system,
            input_dim: input_dim.unwrap_or(0),
            target_dim: target_dim.unwrap_or(0),
            tasks: out,
            config: String::new(),
        };
        inner.validate().map_err(|e| bad_input(e.to_string()))?;
        Ok(Self { inner })
    }
    /// Reads a dataset file written by `save`.
    ///
    /// Arguments:
    ///     path: The file.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be read.
    ///     WeightsFileError: If it is not a metampc dataset or is corrupted.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Ok(Self { inner: detach(py, || Dataset::load(&path))?.map_err(experiment_error)? })
    }
    /// Writes the dataset as one safetensors file.
    ///
    /// Arguments:
    ///     path: The file to write.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be written.
    fn save(slf: &Bound<'_, Self>, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            detach(py, || this.inner.save(&path))?.map_err(experiment_error)
        })
    }
    /// Which system the data are of.
    #[getter]
    fn system(&self) -> &str {
        &self.inner.system
    }
    /// Width of an input row.
    #[getter]
    fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.input_dim })
    }
    /// Width of a target row.
    #[getter]
    fn target_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.target_dim })
    }
    /// Number of tasks.
    fn __len__(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.tasks.len() })
    }
    /// Samples over all tasks.
    #[getter]
    fn total_samples(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.total_samples() })
    }
    /// One task's samples.
    ///
    /// Arguments:
    ///     i: The task's index, below `len(dataset)`.
    ///
    /// Returns:
    ///     `(inputs (k, input_dim), targets (k, target_dim))`, copies.
    ///
    /// Raises:
    ///     BadInputError: If there is no task `i`.
    fn task<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::count)] i: usize,
    ) -> PyResult<Bound<'py, PyTuple>> {
        crate::errors::with_ref(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
            let t = this
                .inner
                .tasks
                .get(i)
                .ok_or_else(|| bad_input(format!("task {i}: the dataset has {}", this.inner.tasks.len())))?;
            let k = this.inner.samples(i);
            PyTuple::new(
                py,
                [
                    to_matrix(py, t.inputs.clone(), k, this.inner.input_dim)?,
                    to_matrix(py, t.targets.clone(), k, this.inner.target_dim)?,
                ],
            )
        })
    }
    /// The description of one task (e.g. its physical parameters as JSON).
    ///
    /// Arguments:
    ///     i: The task's index, below `len(dataset)`.
    ///
    /// Returns:
    ///     The text (empty if none was given).
    ///
    /// Raises:
    ///     BadInputError: If there is no task `i`.
    fn description(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::count)] i: usize) -> PyResult<String> {
        crate::errors::with_ref(slf, |this| -> PyResult<String> {
            this.inner
                .tasks
                .get(i)
                .map(|t| t.description.clone())
                .ok_or_else(|| bad_input(format!("task {i} does not exist")))
        })
    }
    /// The collection settings (JSON text).
    #[getter]
    fn config(&self) -> &str {
        &self.inner.config
    }
    /// A hash of the dataset's contents, what the meta-training cache keys on.
    #[getter]
    fn fingerprint(slf: &Bound<'_, Self>) -> PyResult<u64> {
        crate::errors::map_ref(slf, |this| -> u64 { this.inner.fingerprint() })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            format!(
                "Dataset(system={:?}, tasks={}, samples={}, input_dim={}, target_dim={})",
                this.inner.system,
                this.inner.tasks.len(),
                this.inner.total_samples(),
                this.inner.input_dim,
                this.inner.target_dim
            )
        })
    }
}

fn params_from<T: Serialize + DeserializeOwned>(list: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<T>>> {
    match list {
        None => Ok(None),
        Some(l) => metampc::experiments::validate::from_value_strict(from_python(l)?)
            .map(Some)
            .map_err(|e| config_error(format!("tasks: {e}"))),
    }
}

/// Collects cart-pole meta-training data: for each task, episodes of the rapier plant under
/// the nominal MPC from random initial states, labelled as the online adapter labels.
///
/// Arguments:
///     config: Overrides of `paper_config()["cartpole_data"]`. Default none.
///     tasks: A list of dicts as `cartpole_tasks()` returns. Default the paper's grid.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
#[pyfunction]
#[pyo3(signature = (config = None, tasks = None))]
fn collect_cartpole_dataset(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    tasks: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyDataset> {
    let config: CollectionConfig = configure(PaperConfig::default().cartpole_data, config)?;
    let tasks: Vec<CartPoleParams> = params_from(tasks)?.unwrap_or_else(|| tasks::cartpole_tasks(TaskSampling::Grid));
    let d = detach_interruptible(py, |stop| {
        dataset::collect_robot(&CartPoleRobot, &tasks, &config, &Interruptible { progress: &Quiet, interrupt: stop })
    })?
    .map_err(experiment_error)?;
    Ok(PyDataset { inner: d })
}

/// Collects quadrotor meta-training data: for each task, stabilization episodes of the rapier
/// plant under the nominal MPC from random initial states, labelled as online.
///
/// Arguments:
///     config: Overrides of `paper_config()["quadrotor_data"]`. Default none.
///     tasks: A list of dicts as `quadrotor_tasks()` returns. Default the paper's 10 x 10 grid.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` or `tasks` has an unknown key or a value out of range.
#[pyfunction]
#[pyo3(signature = (config = None, tasks = None))]
fn collect_quadrotor_dataset(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    tasks: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyDataset> {
    let config: CollectionConfig = configure(PaperConfig::default().quadrotor_data, config)?;
    let tasks: Vec<QuadrotorParams> = params_from(tasks)?.unwrap_or_else(|| tasks::quadrotor_tasks(TaskSampling::Grid));
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    let d = detach_interruptible(py, |stop| {
        dataset::collect_robot(&robot, &tasks, &config, &Interruptible { progress: &Quiet, interrupt: stop })
    })?
    .map_err(experiment_error)?;
    Ok(PyDataset { inner: d })
}

/// Collects the Van der Pol meta-training data: trajectories of each `mu` of the task family.
///
/// Arguments:
///     config: Overrides of `paper_config()["vdp_data"]`. Default none.
///
/// Returns:
///     The `Dataset`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range.
#[pyfunction]
#[pyo3(signature = (config = None))]
fn collect_van_der_pol_dataset(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<PyDataset> {
    let config: VanDerPolCollection = configure(VanDerPolCollection::default(), config)?;
    let d = detach_interruptible(py, |stop| dataset::collect_van_der_pol_interruptible(&config, stop))?
        .map_err(experiment_error)?;
    Ok(PyDataset { inner: d })
}

/// MAML over `dataset`, cached: the weights are stored in `cache_dir` under `name` and a key
/// of the dataset and settings, and re-running with unchanged inputs loads them instead of
/// training. An interrupted training resumes from its last checkpoint (every tenth of the run)
/// to the same weights; a corrupt or foreign checkpoint is reported and ignored.
///
/// Arguments:
///     name: The cache entry's name (a file-name stem).
///     dataset: The tasks to meta-train on.
///     config: Overrides of the study's MAML settings for the dataset's system
///         (`paper_config()["cartpole_meta"]`, `["quadrotor_meta"]` or `["vdp_meta"]`; the
///         cart-pole's for other systems). Default none.
///     cache_dir: The cache. Default `results/cache`.
///     progress: `False` (the default here), `True` (tqdm bars) or a callable.
///
/// Returns:
///     `(mlp, info)` with `info = {"cached", "path", "final_meta_loss", "seconds",
///     "resumed_from"}`.
///
/// Raises:
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or does
///         not fit the dataset's widths.
///     MetampcIOError: If the cache cannot be read or written.
///     WeightsFileError: If a cached weights file is corrupted.
#[pyfunction]
#[pyo3(signature = (name, dataset, config = None, cache_dir = None, progress = None))]
fn meta_train<'py>(
    py: Python<'py>,
    name: &str,
    dataset: &Bound<'_, PyDataset>,
    config: Option<&Bound<'py, PyAny>>,
    cache_dir: Option<PathBuf>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<(PyMlp, Bound<'py, PyDict>)> {
    let dataset = crate::errors::shared(dataset)?;
    let dataset = &*dataset;
    let defaults = PaperConfig::default();
    let base: MetaTrainingConfig = match dataset.inner.system.as_str() {
        "quadrotor" => defaults.quadrotor_meta,
        "vanderpol" => defaults.vdp_meta,
        _ => defaults.cartpole_meta,
    };
    let config = configure(base, config)?;
    let cache = path_or(cache_dir);
    let data = &dataset.inner;
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let out = detach_interruptible(py, |stop| {
        metatrain::meta_train(name, data, &config, &cache, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    let out = out.map_err(experiment_error)?;
    let d = PyDict::new(py);
    d.set_item("cached", out.cached)?;
    d.set_item("path", out.path.display().to_string())?;
    d.set_item("final_meta_loss", out.final_meta_loss)?;
    d.set_item("seconds", out.seconds)?;
    d.set_item("resumed_from", out.resumed_from)?;
    Ok((PyMlp::wrap(out.mlp), d))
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
fn run_ablations<'py>(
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
fn read_recording(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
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
    Ok(())
}
