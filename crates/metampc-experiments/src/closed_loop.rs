//! One closed-loop episode: a plant, an adaptive controller, the reference, optional recording.
//!
//! The controller's residual network computes in `f64` or `f32` ([`build_controller_as`]); the
//! MPC, the plant and every logged number stay `f64`.

use std::collections::BTreeMap;
use std::time::Instant;

use metampc_adapt::{
    AdapterConfig, AdapterStats, AdaptiveController, ControllerSettings, ModelInUse, UpdateOutcome, Variant,
};
use metampc_core::interrupt::{Interrupt, Never};
use metampc_core::{InvalidSetting, Real};
use metampc_mpc::{RtiSettings, SolverStatus};
use metampc_nn::{Activation, Mlp};
use metampc_record::{AdaptationMsg, Recorder, StatusMsg};
use metampc_sim::tasks::{InitialStateDistribution, Trial};
use metampc_sim::{EpisodeStatus, Plant};
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result, invalid};
use crate::systems::Robot;

/// How to build one controller.
#[derive(Clone, Debug)]
pub struct ControllerSpec<'a> {
    /// Which variant.
    pub variant: Variant,
    /// The meta-learned initialization (needed for [`Variant::MetaMlp`]).
    pub meta_init: Option<&'a Mlp>,
    /// Seed of a fresh initialization ([`Variant::Mlp`]).
    pub network_seed: u64,
    /// Online adaptation settings.
    pub adapter: AdapterConfig,
    /// MPC settings.
    pub rti: RtiSettings,
    /// Weigh each stage cost by its interval `dt`, as the authors' acados problem does
    /// ([`metampc_mpc::Ocp::scale_stage_weights`]).
    pub scale_stage_costs: bool,
    /// Gravitational acceleration of the nominal model (m/s^2).
    pub gravity: f64,
}

/// The adaptive controller of `spec` for `robot`, its network in `f64`.
pub fn build_controller<R: Robot>(
    robot: &R,
    spec: &ControllerSpec<'_>,
    control_period: f64,
) -> Result<AdaptiveController<R::Model>> {
    build_controller_as::<R, f64>(robot, spec, control_period)
}

/// The adaptive controller of `spec` for `robot`, its network computing in `T`: the meta-learned
/// weights rounded to `T` (exact for weights trained in `T`), a fresh network initialized in `T`
/// from the same seed.
pub fn build_controller_as<R: Robot, T: Real>(
    robot: &R,
    spec: &ControllerSpec<'_>,
    control_period: f64,
) -> Result<AdaptiveController<R::Model, T>> {
    let mlp = match (spec.variant, spec.meta_init) {
        (Variant::MetaMlp, Some(m)) => m.to_dtype::<T>()?,
        (Variant::MetaMlp, None) => {
            return Err(ExperimentError::from(InvalidSetting::new(
                "meta_init",
                "the MetaMLP variant needs meta-learned weights",
            )));
        }
        _ => Mlp::<T>::new(&robot.mlp_sizes(), Activation::Relu, spec.network_seed)?,
    };
    let nominal = robot.model(&robot.with_gravity(robot.nominal_params(), spec.gravity))?;
    let mut ocp = robot.ocp()?;
    if spec.scale_stage_costs {
        ocp.scale_stage_weights(ocp.dt())?;
    }
    let settings = ControllerSettings { adapter: spec.adapter, rti: spec.rti, control_period, nominal_fallback: true };
    Ok(AdaptiveController::new_as(spec.variant, ocp, nominal, mlp, settings)?)
}

/// What happened in one episode.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeLog {
    /// Control period (s).
    pub control_period: f64,
    /// True states at `t_0 .. t_K` (the last one after the last step).
    pub states: Vec<Vec<f64>>,
    /// The reference at each of those times.
    pub references: Vec<Vec<f64>>,
    /// Inputs applied at `t_0 .. t_{K-1}`.
    pub inputs: Vec<Vec<f64>>,
    /// Steps whose QP was solved.
    pub solved_steps: usize,
    /// Steps that fell back to the shifted plan.
    pub fallback_steps: usize,
    /// The fallback steps by reason ([`metampc_mpc::QpFailure`], e.g. `"Numerical"`).
    pub fallback_reasons: BTreeMap<String, usize>,
    /// Steps whose QP the structured (Riccati) path handed to Clarabel, by reason.
    pub structured_failures: BTreeMap<String, usize>,
    /// Steps whose input came from the nominal model although the controller is a learned one
    /// (it degraded after its own model failed, until new weights arrived).
    pub nominal_steps: usize,
    /// Times the learned model failed and the controller degraded to the nominal one.
    pub degradations: usize,
    /// Adaptation counts (none for the nominal controller).
    pub adaptation: Option<AdapterStats>,
    /// Mean wall time of an inline update (us; 0 without updates).
    pub mean_update_us: f64,
    /// Why the episode ended early, if it did.
    pub ended_early: Option<String>,
    /// Mean wall time of a control step, adaptation included (us).
    pub mean_step_us: f64,
    /// Longest control step (us).
    pub max_step_us: f64,
}

impl EpisodeLog {
    /// Times of the logged states.
    pub fn times(&self) -> Vec<f64> {
        (0..self.states.len()).map(|k| k as f64 * self.control_period).collect()
    }
}

/// Runs `controller` on `plant` from `x0` for `duration` seconds (the reference of `robot`
/// over the horizon at every step, as `protocol` adjusts it), recording to `recorder` if
/// given. The plant's measurement is what the controller sees; the log holds the true states
/// and the references as the robot gives them (the error is measured against the robot's).
pub fn run_episode<R: Robot, T: Real>(
    robot: &R,
    protocol: &TrialProtocol,
    controller: &mut AdaptiveController<R::Model, T>,
    plant: &mut dyn Plant,
    x0: &[f64],
    duration: f64,
    recorder: Option<&mut Recorder>,
) -> Result<EpisodeLog> {
    run_episode_interruptible(robot, protocol, controller, plant, x0, duration, recorder, &Never)
}

/// [`run_episode`], asking `interrupt` before every control step: once it is requested the
/// episode stops with [`ExperimentError::Interrupted`].
#[expect(clippy::too_many_arguments, reason = "the parts of one episode, each owned by a different caller")]
pub fn run_episode_interruptible<R: Robot, T: Real>(
    robot: &R,
    protocol: &TrialProtocol,
    controller: &mut AdaptiveController<R::Model, T>,
    plant: &mut dyn Plant,
    x0: &[f64],
    duration: f64,
    mut recorder: Option<&mut Recorder>,
    interrupt: &dyn Interrupt,
) -> Result<EpisodeLog> {
    let (n, m) = (plant.state_dim(), plant.input_dim());
    let dt = plant.settings().control_period();
    // The adapter labels over the controller's period: it must be the plant's.
    if (controller.control_period() - dt).abs() > 1e-12 * dt {
        return Err(invalid(
            "control_period",
            format!("the controller steps every {} s, the plant every {dt} s", controller.control_period()),
        ));
    }
    let steps = (duration / dt).round() as usize;
    plant.reset(x0)?;
    let mut y = vec![0.0; n];
    plant.measure(&mut y)?;
    let u_ref = protocol.input_reference.clone().unwrap_or_else(|| robot.input_reference());
    controller.start_episode(&y, &u_ref)?;
    let (horizon, shooting_dt) = (controller.solver().ocp().horizon(), controller.solver().ocp().dt());
    let velocities = controller.solver().dynamics().rows().to_vec();
    // The reference over the horizon from time `t`, without its velocities if asked.
    let horizon_reference = |t: f64, out: &mut [f64]| {
        for (k, stage) in out.chunks_mut(n).enumerate() {
            robot.reference(t + k as f64 * shooting_dt, stage);
            if !protocol.velocity_references {
                velocities.iter().for_each(|&i| stage[i] = 0.0);
            }
        }
    };
    let mut stage_ref = vec![0.0; n];
    let mut horizon_ref = vec![0.0; (horizon + 1) * n];
    horizon_reference(0.0, &mut horizon_ref);
    controller.solver_mut().set_state_reference(&horizon_ref)?;
    let u_refs: Vec<f64> = (0..horizon).flat_map(|_| u_ref.iter().copied()).collect();
    controller.solver_mut().set_input_reference(&u_refs)?;
    let mut log = EpisodeLog {
        control_period: dt,
        states: vec![plant.state().to_vec()],
        references: Vec::with_capacity(steps + 1),
        inputs: Vec::with_capacity(steps),
        solved_steps: 0,
        fallback_steps: 0,
        fallback_reasons: BTreeMap::new(),
        structured_failures: BTreeMap::new(),
        nominal_steps: 0,
        degradations: 0,
        adaptation: None,
        mean_update_us: 0.0,
        ended_early: None,
        mean_step_us: 0.0,
        max_step_us: 0.0,
    };
    robot.reference(0.0, &mut stage_ref);
    log.references.push(stage_ref.clone());
    let mut u = vec![0.0; m];
    let (mut total_us, mut update_us, mut updates) = (0.0, 0.0, 0u64);
    for k in 0..steps {
        interrupt.check()?;
        let t = k as f64 * dt;
        if robot.is_tracking() {
            horizon_reference(t, &mut horizon_ref);
            controller.solver_mut().set_state_reference(&horizon_ref)?;
        }
        let started = Instant::now();
        let report = controller.step(&y, &mut u)?;
        let step_us = started.elapsed().as_secs_f64() * 1e6;
        total_us += step_us;
        log.max_step_us = log.max_step_us.max(step_us);
        if report.adaptation.update.is_some() {
            update_us += (step_us - report.mpc.timings.total_us).max(0.0);
            updates += 1;
        }
        if controller.variant() != Variant::Nominal && report.model == ModelInUse::Nominal {
            log.nominal_steps += 1;
        }
        if report.learned_failure.is_some() {
            log.degradations += 1;
        }
        if report.mpc.status.is_solved() {
            log.solved_steps += 1;
        } else {
            log.fallback_steps += 1;
        }
        if let SolverStatus::Fallback(why) = report.mpc.status {
            *log.fallback_reasons.entry(format!("{why:?}")).or_default() += 1;
        }
        if let Some(why) = report.mpc.structured_failure {
            *log.structured_failures.entry(format!("{why:?}")).or_default() += 1;
        }
        let outcome = plant.step(&u)?;
        if let Some(rec) = recorder.as_deref_mut() {
            rec.state(t, &log.states[k])?;
            rec.measurement(t, &y)?;
            rec.control(t, &u, outcome.saturated)?;
            rec.reference(t, &horizon_ref, n)?;
            rec.prediction(t, controller.solver().predicted_states(), n, controller.solver().predicted_inputs(), m)?;
            let timings = report.mpc.timings;
            rec.status(&StatusMsg {
                t,
                status: status_name(&report.mpc.status),
                qp_iterations: report.mpc.qp_iterations,
                linearization_us: timings.linearization_us,
                qp_build_us: timings.qp_build_us,
                qp_us: timings.qp_us,
                total_us: timings.total_us,
                cost: report.mpc.cost,
            })?;
            let a = report.adaptation;
            if a.weights_arrived || a.update_started || a.update.is_some() {
                let finite = |v: f64| v.is_finite().then_some(v);
                rec.adaptation(&AdaptationMsg {
                    t,
                    weights_arrived: a.weights_arrived,
                    update_started: a.update_started,
                    loss_before: a.update.and_then(|r| finite(r.loss_before)),
                    loss_after: a.update.and_then(|r| finite(r.loss_after)),
                    samples: a.update.map(|r| r.samples),
                    outcome: a.update.map(|r| outcome_name(r.outcome).to_string()),
                })?;
            }
        }
        log.inputs.push(u.clone());
        log.states.push(plant.state().to_vec());
        robot.reference(t + dt, &mut stage_ref);
        log.references.push(stage_ref.clone());
        if !outcome.status.is_running() {
            log.ended_early = Some(episode_end(&outcome.status));
            break;
        }
        plant.measure(&mut y)?;
    }
    let done = log.inputs.len().max(1) as f64;
    log.mean_step_us = total_us / done;
    log.adaptation = controller.adapter().map(|a| *a.stats());
    log.mean_update_us = if updates > 0 { update_us / updates as f64 } else { 0.0 };
    Ok(log)
}

/// `"solved"`, `"solved_inaccurate"`, `"acceptable:<limit>"` or `"fallback:<reason>"`.
pub fn status_name(status: &SolverStatus) -> String {
    match status {
        SolverStatus::Solved => "solved".into(),
        SolverStatus::SolvedInaccurate => "solved_inaccurate".into(),
        SolverStatus::Acceptable(limit) => format!("acceptable:{limit:?}"),
        SolverStatus::Fallback(why) => format!("fallback:{why:?}"),
    }
}

/// `"accepted"`, `"rejected_non_finite"` or `"rejected_worse"`.
pub fn outcome_name(outcome: UpdateOutcome) -> &'static str {
    match outcome {
        UpdateOutcome::Accepted => "accepted",
        UpdateOutcome::RejectedNonFinite => "rejected_non_finite",
        UpdateOutcome::RejectedWorse => "rejected_worse",
    }
}

fn episode_end(status: &EpisodeStatus) -> String {
    match status {
        EpisodeStatus::Running => "running".into(),
        EpisodeStatus::NonFinite { component } => format!("state {component} became non-finite"),
        EpisodeStatus::OutOfBounds { component, value } => {
            format!("state {component} left the episode box ({value:.3})")
        }
    }
}

/// Where the trials of a robot experiment start and what they track, when not the robot's own
/// (the authors' tracking protocol differs from the first reproduction's: docs/protocol.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialProtocol {
    /// The initial states instead of the experiment's distribution (none: its own): a box
    /// `[lower, upper]` to draw from, or `{"states": [...]}`, one state per trial.
    pub initial_states: Option<InitialStates>,
    /// Track the reference's velocities; false sets their references to zero (the authors'
    /// tracking: the circle's positions at zero velocity).
    pub velocity_references: bool,
    /// The input reference instead of the robot's (the authors' tracking: zero thrust).
    pub input_reference: Option<Vec<f64>>,
}

/// The initial states of a robot experiment's trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitialStates {
    /// Drawn uniformly from the box `[lower, upper]` by each trial's seed.
    Box([Vec<f64>; 2]),
    /// Given: trial `i` (seed `first_seed + i`) starts from `states[i]` (for instance the
    /// authors' recorded starts, `python/benches/compare_authors.py`).
    List {
        /// One state per trial.
        states: Vec<Vec<f64>>,
    },
}

impl Default for TrialProtocol {
    fn default() -> Self {
        Self { initial_states: None, velocity_references: true, input_reference: None }
    }
}

impl TrialProtocol {
    /// The authors' tracking protocol: trials start from the quadrotor stabilization
    /// distribution, the references are the circle's positions at zero velocity, the input
    /// reference is zero.
    pub fn authors_tracking() -> Self {
        let d = metampc_sim::tasks::InitialStateDistribution::quadrotor_stabilization();
        Self {
            initial_states: Some(InitialStates::Box([d.lower, d.upper])),
            velocity_references: false,
            input_reference: Some(vec![0.0; 2]),
        }
    }
    /// The distribution the trials of `robot` draw their initial states from: the box, or the
    /// robot's own (also when the states are given as a list, which ignores it).
    pub fn distribution<R: Robot>(&self, robot: &R) -> InitialStateDistribution {
        match &self.initial_states {
            Some(InitialStates::Box([lower, upper])) => {
                InitialStateDistribution { lower: lower.clone(), upper: upper.clone() }
            }
            _ => robot.initial_states(),
        }
    }
    /// The initial state of trial `index` (seed `trial`) of `robot`.
    pub fn initial_state<R: Robot>(&self, robot: &R, index: usize, trial: &Trial) -> Result<Vec<f64>> {
        match &self.initial_states {
            Some(InitialStates::List { states }) => states.get(index).cloned().ok_or_else(|| {
                invalid("protocol.initial_states", format!("no state for trial {index} ({} given)", states.len()))
            }),
            _ => Ok(trial.initial_state(&self.distribution(robot))),
        }
    }
    /// Checks the initial states and the input reference against `trials` trials of a robot
    /// with `n` states and `m` inputs.
    pub fn validate(&self, trials: usize, n: usize, m: usize) -> Result<()> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match &self.initial_states {
            Some(InitialStates::Box([lower, upper])) => {
                if lower.len() != n || upper.len() != n {
                    return Err(invalid(
                        "protocol.initial_states",
                        format!("the box has {} and {} components, the robot {n} states", lower.len(), upper.len()),
                    ));
                }
                if !(finite(lower) && finite(upper) && lower.iter().zip(upper).all(|(l, u)| l <= u)) {
                    return Err(invalid("protocol.initial_states", "the box needs finite bounds, lower <= upper"));
                }
            }
            Some(InitialStates::List { states }) => {
                if states.len() != trials {
                    return Err(invalid(
                        "protocol.initial_states",
                        format!("{} states given for {trials} trials (one per trial)", states.len()),
                    ));
                }
                if let Some((i, x)) = states.iter().enumerate().find(|(_, x)| x.len() != n || !finite(x)) {
                    return Err(invalid(
                        "protocol.initial_states",
                        format!("state {i} has {} components (expected {n} finite ones)", x.len()),
                    ));
                }
            }
            None => {}
        }
        if let Some(u) = &self.input_reference {
            if u.len() != m || !finite(u) {
                return Err(invalid(
                    "protocol.input_reference",
                    format!("{} components, expected {m} finite ones", u.len()),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use metampc_sim::{CartPoleConfig, PlantSettings, RapierCartPole};

    use super::*;
    use crate::systems::CartPoleRobot;

    fn nominal_spec() -> ControllerSpec<'static> {
        ControllerSpec {
            variant: Variant::Nominal,
            meta_init: None,
            network_seed: 0,
            adapter: AdapterConfig::default(),
            rti: RtiSettings::default(),
            scale_stage_costs: false,
            gravity: 9.81,
        }
    }

    #[test]
    fn an_episode_refuses_a_controller_whose_period_is_not_the_plants() {
        let robot = CartPoleRobot;
        let mut plant = RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default()).unwrap();
        let x0 = [0.0, 0.0, 0.1, 0.0];
        let protocol = TrialProtocol::default();
        let mut slow = build_controller(&robot, &nominal_spec(), 0.05).unwrap();
        let err = run_episode(&robot, &protocol, &mut slow, &mut plant, &x0, 0.1, None).unwrap_err();
        assert!(matches!(&err, ExperimentError::InvalidSetting(s) if s.name == "control_period"), "{err}");
        let mut matching = build_controller(&robot, &nominal_spec(), plant.settings().control_period()).unwrap();
        let log = run_episode(&robot, &protocol, &mut matching, &mut plant, &x0, 0.1, None).unwrap();
        assert_eq!(log.states.len(), 6);
    }
}
