//! The paper's two robots as experiment systems: nominal and true models, plants, the MPC
//! problem of docs/protocol.md (experiments), references, and initial-state distributions.

use metampc_dynamics::{CartPole, CartPoleParams, MechanicalSystem, Quadrotor, QuadrotorParams};
use metampc_mpc::Ocp;
use metampc_sim::tasks::{InitialStateDistribution, Trial};
use metampc_sim::{CartPoleConfig, Plant, PlantSettings, RapierCartPole, RapierQuadrotor};
use serde::Serialize;

use crate::error::Result;
use crate::ocps;

/// How a trial counts as a success.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SuccessRule {
    /// The error falls below `success_norm` at some point; the first such time is the time to
    /// stabilize (cart-pole).
    FirstBelow,
    /// The error stays below `settle_threshold` from some time to the end of a complete run; that
    /// time is the settling time (quadrotor).
    StaysBelow,
}

/// What an experiment needs to know about a robot, including how its trials are scored.
pub trait Robot: Sync + Send {
    /// The model type (nominal and true share it, with different parameters).
    type Model: MechanicalSystem + Clone + Send + 'static;
    /// Physical parameters of one task.
    type Params: Copy + Send + Sync + std::fmt::Debug + Serialize;
    /// A short name (`"cartpole"`, `"quadrotor"`).
    fn name(&self) -> &'static str;
    /// The experiment's name in results and recordings (`"cartpole"`,
    /// `"quadrotor_stabilization"`, `"quadrotor_tracking"`).
    fn experiment(&self) -> &'static str;
    /// The error of state `x` to the reference `x_ref` that the experiment reports.
    fn error(&self, x: &[f64], x_ref: &[f64]) -> f64;
    /// How a trial counts as a success.
    fn success_rule(&self) -> SuccessRule;
    /// The error whose mean over the last 2 s is reported as the steady-state error.
    fn steady_error(&self, x: &[f64], x_ref: &[f64]) -> f64;
    /// The position in the plane of motion, for trajectory figures (none for the cart-pole).
    fn plane_position(&self, _x: &[f64]) -> Option<[f64; 2]> {
        None
    }
    /// The nominal parameters the controllers assume.
    fn nominal_params(&self) -> Self::Params;
    /// The true parameters of the test plant.
    fn true_params(&self) -> Self::Params;
    /// `params` with gravitational acceleration `gravity` (m/s^2).
    fn with_gravity(&self, params: Self::Params, gravity: f64) -> Self::Params;
    /// The model with `params`.
    fn model(&self, params: &Self::Params) -> Result<Self::Model>;
    /// The rapier plant with `params`.
    fn plant(&self, params: &Self::Params, settings: PlantSettings) -> Result<Box<dyn Plant>>;
    /// The MPC problem.
    fn ocp(&self) -> Result<Ocp>;
    /// The input reference (and the initial input guess).
    fn input_reference(&self) -> Vec<f64> {
        self.input_reference_with_gravity(metampc_dynamics::GRAVITY)
    }
    /// [`Self::input_reference`] for the nominal model under `gravity`.
    fn input_reference_with_gravity(&self, gravity: f64) -> Vec<f64>;
    /// The state reference at time `t`.
    fn reference(&self, t: f64, x_ref: &mut [f64]);
    /// Whether the reference moves (tracking) or not (stabilization).
    fn is_tracking(&self) -> bool;
    /// Layer sizes of the residual network.
    fn mlp_sizes(&self) -> Vec<usize>;
    /// Initial states of the experiment's trials.
    fn initial_states(&self) -> InitialStateDistribution;
    /// The episode box: a state outside it ends an episode.
    fn episode_box(&self) -> (Vec<f64>, Vec<f64>);
    /// The plant with `params` for one trial: the trial's noise stream with `noise_std` per
    /// state component (empty: none), `substeps` physics steps per control period, and the
    /// episode box.
    fn trial_plant(
        &self,
        params: &Self::Params,
        trial: &Trial,
        noise_std: &[f64],
        substeps: usize,
    ) -> Result<Box<dyn Plant>> {
        self.plant(params, self.trial_settings(trial, noise_std, substeps))
    }
    /// The settings of [`Robot::trial_plant`] (the same for a plant from outside the crate).
    fn trial_settings(&self, trial: &Trial, noise_std: &[f64], substeps: usize) -> PlantSettings {
        let (state_lower, state_upper) = self.episode_box();
        PlantSettings {
            noise_std: noise_std.to_vec(),
            noise_seed: trial.noise_seed(),
            state_lower,
            state_upper,
            substeps,
            ..PlantSettings::default()
        }
    }
}

/// The cart-pole of docs/protocol.md (systems) and experiment 2.
#[derive(Clone, Copy, Debug, Default)]
pub struct CartPoleRobot;

impl Robot for CartPoleRobot {
    type Model = CartPole;
    type Params = CartPoleParams;

    fn name(&self) -> &'static str {
        "cartpole"
    }
    fn experiment(&self) -> &'static str {
        "cartpole"
    }
    /// The full state norm `|x - x_ref|`.
    fn error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        x.iter().zip(x_ref).map(|(v, r)| (v - r) * (v - r)).sum::<f64>().sqrt()
    }
    fn success_rule(&self) -> SuccessRule {
        SuccessRule::FirstBelow
    }
    /// `|th - th_ref|`.
    fn steady_error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        (x[2] - x_ref[2]).abs()
    }
    fn nominal_params(&self) -> CartPoleParams {
        CartPoleParams::nominal()
    }
    fn true_params(&self) -> CartPoleParams {
        CartPoleParams::default()
    }
    fn with_gravity(&self, params: CartPoleParams, gravity: f64) -> CartPoleParams {
        CartPoleParams { gravity, ..params }
    }
    fn model(&self, params: &CartPoleParams) -> Result<CartPole> {
        Ok(CartPole::new(*params)?)
    }
    fn plant(&self, params: &CartPoleParams, settings: PlantSettings) -> Result<Box<dyn Plant>> {
        let config = CartPoleConfig { params: *params, ..CartPoleConfig::default() };
        Ok(Box::new(RapierCartPole::new(config, settings)?))
    }
    fn ocp(&self) -> Result<Ocp> {
        Ok(ocps::paper_cartpole()?)
    }
    /// Upright: no force, whatever the gravity.
    fn input_reference_with_gravity(&self, _gravity: f64) -> Vec<f64> {
        vec![0.0]
    }
    fn reference(&self, _t: f64, x_ref: &mut [f64]) {
        x_ref.fill(0.0);
    }
    fn is_tracking(&self) -> bool {
        false
    }
    fn mlp_sizes(&self) -> Vec<usize> {
        vec![5, 64, 64, 64, 2]
    }
    fn initial_states(&self) -> InitialStateDistribution {
        InitialStateDistribution::cartpole_stabilization()
    }
    fn episode_box(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-10.0, -50.0, -100.0, -100.0], vec![10.0, 50.0, 100.0, 100.0])
    }
}

/// The quadrotor's two tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum QuadrotorTask {
    /// Hold `[0, 0, 1, 0, 0, 0]` (experiment 3).
    Stabilize,
    /// Follow the circle of centre (0, 1), radius 0.5 m, period 15 s (experiment 4).
    Track,
}

/// The 2D quadrotor of docs/protocol.md (systems) and experiments 3 and 4.
#[derive(Clone, Copy, Debug)]
pub struct QuadrotorRobot {
    /// Which task.
    pub task: QuadrotorTask,
}

/// Radius of the circle (m).
pub const CIRCLE_RADIUS: f64 = 0.5;
/// Period of the circle (s).
pub const CIRCLE_PERIOD: f64 = 15.0;

/// The circle reference at time `t`: position and velocity on the circle, angles zero.
pub fn circle_reference(t: f64, x_ref: &mut [f64]) {
    let w = 2.0 * std::f64::consts::PI / CIRCLE_PERIOD;
    let (s, c) = (w * t).sin_cos();
    x_ref.copy_from_slice(&[
        CIRCLE_RADIUS * c,
        -CIRCLE_RADIUS * w * s,
        1.0 + CIRCLE_RADIUS * s,
        CIRCLE_RADIUS * w * c,
        0.0,
        0.0,
    ]);
}

impl Robot for QuadrotorRobot {
    type Model = Quadrotor;
    type Params = QuadrotorParams;

    fn name(&self) -> &'static str {
        "quadrotor"
    }
    fn experiment(&self) -> &'static str {
        match self.task {
            QuadrotorTask::Stabilize => "quadrotor_stabilization",
            QuadrotorTask::Track => "quadrotor_tracking",
        }
    }
    /// The x-z distance to the reference.
    fn error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        ((x[0] - x_ref[0]).powi(2) + (x[2] - x_ref[2]).powi(2)).sqrt()
    }
    fn success_rule(&self) -> SuccessRule {
        SuccessRule::StaysBelow
    }
    /// `|z - z_ref|`.
    fn steady_error(&self, x: &[f64], x_ref: &[f64]) -> f64 {
        (x[2] - x_ref[2]).abs()
    }
    fn plane_position(&self, x: &[f64]) -> Option<[f64; 2]> {
        Some([x[0], x[2]])
    }
    fn nominal_params(&self) -> QuadrotorParams {
        QuadrotorParams::nominal()
    }
    fn true_params(&self) -> QuadrotorParams {
        QuadrotorParams::default()
    }
    fn with_gravity(&self, params: QuadrotorParams, gravity: f64) -> QuadrotorParams {
        QuadrotorParams { gravity, ..params }
    }
    fn model(&self, params: &QuadrotorParams) -> Result<Quadrotor> {
        Ok(Quadrotor::new(*params)?)
    }
    fn plant(&self, params: &QuadrotorParams, settings: PlantSettings) -> Result<Box<dyn Plant>> {
        Ok(Box::new(RapierQuadrotor::new(*params, settings)?))
    }
    fn ocp(&self) -> Result<Ocp> {
        Ok(ocps::paper_quadrotor(&QuadrotorParams::default())?)
    }
    /// The nominal model's hover thrust (the authors' code uses 0; hover is the better choice).
    /// The nominal hover thrust under `gravity`.
    fn input_reference_with_gravity(&self, gravity: f64) -> Vec<f64> {
        vec![self.with_gravity(QuadrotorParams::nominal(), gravity).hover_thrust(); 2]
    }
    fn reference(&self, t: f64, x_ref: &mut [f64]) {
        match self.task {
            QuadrotorTask::Stabilize => x_ref.copy_from_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            QuadrotorTask::Track => circle_reference(t, x_ref),
        }
    }
    fn is_tracking(&self) -> bool {
        self.task == QuadrotorTask::Track
    }
    fn mlp_sizes(&self) -> Vec<usize> {
        vec![8, 64, 64, 64, 3]
    }
    fn initial_states(&self) -> InitialStateDistribution {
        match self.task {
            QuadrotorTask::Stabilize => InitialStateDistribution::quadrotor_stabilization(),
            QuadrotorTask::Track => InitialStateDistribution::quadrotor_tracking(),
        }
    }
    fn episode_box(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-20.0, -50.0, -20.0, -50.0, -50.0, -500.0], vec![20.0, 50.0, 20.0, 50.0, 50.0, 500.0])
    }
}
