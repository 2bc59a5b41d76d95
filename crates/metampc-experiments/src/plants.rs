//! Plants from outside the crate in the robot experiments: a user's simulator instead of the
//! built-in rapier plant.
//!
//! A [`PlantFactory`] builds the plant of one trial from a [`PlantRequest`]: the trial's seed,
//! the plant settings the experiment would give its own plant (control rate, physics substeps,
//! the trial's noise stream, the episode box), the actuator limits of the MPC problem and the
//! gravity of the configuration. Two ways in:
//! - [`crate::robots::run_with_plants`] takes a factory for one run;
//! - [`RobotExperimentConfig::plant`](crate::robots::RobotExperimentConfig::plant) names a
//!   backend registered with [`register_backend`] (the Python module registers `"pybullet"`),
//!   so that a configuration alone (`paper::run`, the ablations) can choose it. `"rapier"` is
//!   the built-in plant; an unknown name is an [`InvalidSetting`].
//!
//! [`Retargeted`] is a robot with another nominal model and MPC problem, for a simulator of the
//! same kind of system whose parameters none of ours share.

use std::sync::{Arc, RwLock};

use metampc_core::InvalidSetting;
use metampc_mpc::Ocp;
use metampc_sim::tasks::InitialStateDistribution;
use metampc_sim::{Plant, PlantSettings};

use crate::error::Result;
use crate::systems::{Robot, SuccessRule};

/// The name of the built-in plant backend.
pub const BUILT_IN: &str = "rapier";

/// What the plant of one trial has to be.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantRequest {
    /// The robot (`"cartpole"`, `"quadrotor"`).
    pub system: &'static str,
    /// The experiment (`"cartpole"`, `"quadrotor_stabilization"`, `"quadrotor_tracking"`).
    pub experiment: &'static str,
    /// The trial's seed.
    pub seed: u64,
    /// State dimension.
    pub state_dim: usize,
    /// Control rate, physics substeps, noise and episode box, as the built-in plant gets them.
    pub settings: PlantSettings,
    /// Lower actuator limits (those of the MPC problem).
    pub input_lower: Vec<f64>,
    /// Upper actuator limits.
    pub input_upper: Vec<f64>,
    /// Gravitational acceleration (m/s^2).
    pub gravity: f64,
}

/// Builds one plant per trial. Called from the experiment's worker threads.
pub trait PlantFactory: Send + Sync {
    /// The plant of the trial `request` describes.
    fn plant(&self, request: &PlantRequest) -> Result<Box<dyn Plant>>;
}

type Backends = Vec<(String, Arc<dyn PlantFactory>)>;
static BACKENDS: RwLock<Backends> = RwLock::new(Vec::new());

/// Makes `factory` the plant backend `name` for every later experiment of the process
/// (replacing one of the same name). Refuses the built-in name and an empty one.
pub fn register_backend(name: &str, factory: Arc<dyn PlantFactory>) -> Result<()> {
    if name.is_empty() || name == BUILT_IN {
        return Err(
            InvalidSetting::new("plant", format!("{name:?} cannot be registered (it is built in or empty)")).into()
        );
    }
    let mut backends = BACKENDS.write().unwrap_or_else(|poisoned| poisoned.into_inner());
    backends.retain(|(n, _)| n != name);
    backends.push((name.to_string(), factory));
    Ok(())
}

/// The names of the plant backends: the built-in one, then the registered ones.
pub fn backends() -> Vec<String> {
    let backends = BACKENDS.read().unwrap_or_else(|poisoned| poisoned.into_inner());
    std::iter::once(BUILT_IN.to_string()).chain(backends.iter().map(|(n, _)| n.clone())).collect()
}

/// The factory of backend `name` (none for the built-in plant).
pub fn backend(name: &str) -> Result<Option<Arc<dyn PlantFactory>>> {
    if name == BUILT_IN {
        return Ok(None);
    }
    let backends = BACKENDS.read().unwrap_or_else(|poisoned| poisoned.into_inner());
    match backends.iter().find(|(n, _)| n == name) {
        Some((_, f)) => Ok(Some(Arc::clone(f))),
        None => Err(InvalidSetting::new(
            "plant",
            format!(
                "unknown plant backend {name:?}; known: {:?} (the Python module registers \"pybullet\")",
                std::iter::once(BUILT_IN.to_string())
                    .chain(backends.iter().map(|(n, _)| n.clone()))
                    .collect::<Vec<_>>()
            ),
        )
        .into()),
    }
}

/// `robot` with another nominal model and MPC problem (none: the robot's own). Everything else
/// is the robot's, the input reference too (for the quadrotor: the hover thrust of the paper's
/// nominal model, whatever `nominal` says).
#[derive(Clone, Debug)]
pub struct Retargeted<R: Robot> {
    /// The robot whose references, scoring and network it keeps.
    pub robot: R,
    /// The nominal parameters the controllers assume.
    pub nominal: Option<R::Params>,
    /// The MPC problem (its input bounds are the actuator limits of an external plant).
    pub ocp: Option<Ocp>,
}

impl<R: Robot> Robot for Retargeted<R> {
    type Model = R::Model;
    type Params = R::Params;

    fn name(&self) -> &'static str {
        self.robot.name()
    }
    fn experiment(&self) -> &'static str {
        self.robot.experiment()
    }
    fn error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        self.robot.error(x, x_ref)
    }
    fn success_rule(&self) -> SuccessRule {
        self.robot.success_rule()
    }
    fn steady_error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        self.robot.steady_error(x, x_ref)
    }
    fn plane_position(&self, x: &[f64]) -> Option<[f64; 2]> {
        self.robot.plane_position(x)
    }
    fn nominal_params(&self) -> R::Params {
        self.nominal.unwrap_or_else(|| self.robot.nominal_params())
    }
    fn true_params(&self) -> R::Params {
        self.robot.true_params()
    }
    fn with_gravity(&self, params: R::Params, gravity: f64) -> R::Params {
        self.robot.with_gravity(params, gravity)
    }
    fn model(&self, params: &R::Params) -> Result<R::Model> {
        self.robot.model(params)
    }
    fn plant(&self, params: &R::Params, settings: PlantSettings) -> Result<Box<dyn Plant>> {
        self.robot.plant(params, settings)
    }
    fn ocp(&self) -> Result<Ocp> {
        match &self.ocp {
            Some(ocp) => Ok(ocp.clone()),
            None => self.robot.ocp(),
        }
    }
    fn input_reference_with_gravity(&self, gravity: f64) -> Vec<f64> {
        self.robot.input_reference_with_gravity(gravity)
    }
    fn reference(&self, t: f64, x_ref: &mut [f64]) {
        self.robot.reference(t, x_ref)
    }
    fn is_tracking(&self) -> bool {
        self.robot.is_tracking()
    }
    fn mlp_sizes(&self) -> Vec<usize> {
        self.robot.mlp_sizes()
    }
    fn initial_states(&self) -> InitialStateDistribution {
        self.robot.initial_states()
    }
    fn episode_box(&self) -> (Vec<f64>, Vec<f64>) {
        self.robot.episode_box()
    }
}
