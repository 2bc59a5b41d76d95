//! The robot experiments: `run_cartpole`, `run_quadrotor` (`QuadrotorTask`), `replay_trials`,
//! `circle_reference`, and the plant factories they take.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::dynamics::{CartPoleParams, QuadrotorParams};
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::progress::Interruptible;
use metampc::experiments::robots::{self, RobotExperimentConfig};
use metampc::experiments::systems::{self, CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::{configure, to_python};
use crate::convert::to_vector;
use crate::errors::detach_interruptible;
use crate::errors::{bad_input, config_error, experiment_error};
use crate::external::PyPlantFactory;
use crate::mpc::PyOcp;
use crate::nn::PyMlp;
use crate::progress::ProgressArg;
use metampc::experiments::plants::{PlantFactory, Retargeted};

mirror_enum! {
    /// The quadrotor's two experiments, for `run_quadrotor`.
    "QuadrotorTask": PyQuadrotorTask <=> QuadrotorTask {
        /// Hold `[0, 0, 1, 0, 0, 0]` (experiment 3).
        STABILIZE = Stabilize,
        /// Follow the circle of centre (0, 1) and radius 0.5 m with a period of 15 s (experiment
        /// 4, `circle_reference`).
        TRACK = Track,
    }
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

/// Runs a robot experiment: `robot` under `config` from `meta_init`, on the plants of the
/// factory `plant` if given, with the progress `progress` asks for.
fn run_robot<'py, R: systems::Robot>(
    py: Python<'py>,
    robot: &R,
    config: &RobotExperimentConfig,
    meta_init: &metampc::nn::Mlp,
    plant: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let factory = plant_factory(plant)?;
    let mlp = meta_init.clone();
    let progress = ProgressArg::new(py, progress, false)?;
    let sink = progress.sink();
    let plants = factory.as_ref().map(|f| f as &dyn PlantFactory);
    let r = detach_interruptible(py, |stop| {
        robots::run_with_plants(robot, config, &mlp, plants, &Interruptible { progress: sink, interrupt: stop })
    })?;
    progress.finish()?;
    to_python(py, &r.map_err(experiment_error)?)
}

/// Experiment 2, cart-pole stabilization: the nominal MPC, the MLP and the MetaMLP adaptive
/// MPCs on the rapier cart-pole (or the plant `config["plant"]` names, or the plants of
/// `plant`), one trial per seed.
///
/// Arguments:
///     meta_init: The meta-learned float64 network for the MetaMLP.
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
///     BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture, or `plant` is given with a
///         `config["plant"]` other than `"rapier"`.
///     BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
///     SolverError: If a simulator raised (the message holds its traceback).
///     MetampcIOError: If a recording cannot be written.
#[pyfunction]
#[pyo3(signature = (meta_init, config = None, progress = None, *, plant = None, nominal = None, ocp = None))]
pub(super) fn run_cartpole<'py>(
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
    run_robot(py, &robot, &config, meta_init.float64()?, plant, progress)
}

/// Experiments 3 and 4, quadrotor stabilization or circle tracking: the three controllers on
/// the rapier quadrotor (or the plant `config["plant"]` names, or the plants of `plant`), one
/// trial per seed.
///
/// Arguments:
///     task: `QuadrotorTask.STABILIZE` or `QuadrotorTask.TRACK`.
///     meta_init: The meta-learned float64 network for the MetaMLP.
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
///     BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
///     ConfigurationError: If `config` has an unknown key or a value out of its range, or
///         `meta_init` has the wrong architecture, or `plant` is given with a
///         `config["plant"]` other than `"rapier"`.
///     BadInputError: If `plant` is not callable or a simulator's state has the wrong length.
///     SolverError: If a simulator raised (the message holds its traceback).
///     MetampcIOError: If a recording cannot be written.
#[pyfunction]
#[pyo3(signature = (task, meta_init, config = None, progress = None, *, plant = None, nominal = None, ocp = None))]
#[allow(clippy::too_many_arguments)]
pub(super) fn run_quadrotor<'py>(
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
    run_robot(py, &robot, &config, meta_init.float64()?, plant, progress)
}

/// Replays recorded trials (another implementation's states and inputs) through one of our
/// controllers: at each recorded state our MPC computes its input, while the recorded input
/// is what our adapter learns from and what leads to the next recorded state. Trials run in
/// order and carry weights as `config["carry_weights"]` says.
///
/// Arguments:
///     experiment: `"cartpole"`, `"quadrotor_stabilization"` or `"quadrotor_tracking"`.
///     meta_init: The meta-learned float64 network for the MetaMLP (its shape matters for the
///         others).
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
///     BadInputError: If `meta_init` is a float32 network (pass `astype("float64")`).
///     ConfigurationError: If a name is unknown, `config` has an unknown key or a value out of
///         its range, or a record has the wrong shape or a non-finite value.
#[pyfunction]
#[pyo3(signature = (experiment, meta_init, records, config = None, controller = "mlp", preset = "default"))]
pub(super) fn replay_trials<'py>(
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
    let mlp = meta_init.float64()?.clone();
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
pub(super) fn circle_reference(
    py: Python<'_>,
    #[pyo3(from_py_with = crate::convert::real)] t: f64,
) -> Bound<'_, PyArray1<f64>> {
    let mut x = vec![0.0; 6];
    systems::circle_reference(t, &mut x);
    to_vector(py, x)
}
