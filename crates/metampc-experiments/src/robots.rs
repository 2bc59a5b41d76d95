//! Experiments 2-4: the robots in closed loop, every controller on the same trials.
//!
//! Each trial `s` (seeds `first_seed..`) draws its initial state (and noise, and the fresh
//! MLP's initialization) from the streams of [`Trial`]; every controller runs on the same
//! trials with the true parameters. Trials run in parallel and are deterministic (the adapter
//! runs inline), so the same seeds give the same table on any thread count.
//!
//! Each robot says how a trial is scored ([`Robot::error`], [`Robot::success_rule`],
//! [`Robot::steady_error`]):
//! - Cart-pole (experiment 2): the error is the full state norm; success when it falls below
//!   `success_norm` within the run, and the time to stabilize is the first such time.
//! - Quadrotor stabilization (experiment 3): the x-z position error over time (mean +- std over
//!   trials), its mean over the run, the settling time (from when the error stays below
//!   `settle_threshold`), and the steady-state z error (mean |z - 1| over the last 2 s).
//! - Quadrotor tracking (experiment 4): the mean x-z error to the moving reference.
//!
//! A trial that leaves the plant's episode box (or whose state becomes non-finite) has
//! crashed: it is counted as a crash, and its error is held at its last value for the rest of
//! the run, so that every error is a mean over every control instant of the run (the authors'
//! metric) and a crash weighs in its mean as long as it lasts, neither dropped nor unbounded.
//! Each controller reports the mean, the median and the crashes over its trials, and the error
//! in the first second and after it (where the adaptation shows).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use metampc_adapt::{AdapterConfig, AdapterStats, UpdateSchedule, Variant};
use metampc_mpc::RtiSettings;
use metampc_nn::Mlp;
use metampc_record::Recorder;
use metampc_sim::tasks::{InitialStateDistribution, Trial};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::closed_loop::{ControllerSpec, EpisodeLog, build_controller, run_episode};
use crate::error::Result;
use crate::progress::Progress;
use crate::report::MeanStd;
use crate::systems::{Robot, SuccessRule};

/// One controller to evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerChoice {
    /// Which variant.
    pub variant: Variant,
    /// Update every control step (the paper's pipeline could not).
    pub every_step: bool,
}

impl ControllerChoice {
    /// The paper's three controllers.
    pub fn paper() -> Vec<ControllerChoice> {
        Variant::ALL.map(|variant| ControllerChoice { variant, every_step: false }).to_vec()
    }
    /// The label in tables (`"meta_mlp"`, `"meta_mlp (every step)"`).
    pub fn label(&self) -> String {
        let base = self.variant.name();
        if self.every_step && self.variant != Variant::Nominal {
            format!("{base} (every step)")
        } else {
            base.to_string()
        }
    }
}

/// Where the trials of a robot experiment start and what they track, when not the robot's own
/// (the authors' tracking protocol differs from the first reproduction's: docs/protocol.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialProtocol {
    /// The box of initial states `[lower, upper]` instead of the experiment's (none: its own).
    pub initial_states: Option<[Vec<f64>; 2]>,
    /// Track the reference's velocities; false sets their references to zero (the authors'
    /// tracking: the circle's positions at zero velocity).
    pub velocity_references: bool,
    /// The input reference instead of the robot's (the authors' tracking: zero thrust).
    pub input_reference: Option<Vec<f64>>,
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
            initial_states: Some([d.lower, d.upper]),
            velocity_references: false,
            input_reference: Some(vec![0.0; 2]),
        }
    }
    /// The initial states of the trials of `robot`.
    pub fn initial_states<R: Robot>(&self, robot: &R) -> InitialStateDistribution {
        match &self.initial_states {
            Some([lower, upper]) => InitialStateDistribution { lower: lower.clone(), upper: upper.clone() },
            None => robot.initial_states(),
        }
    }
}

/// Settings of a robot experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotExperimentConfig {
    /// Trials.
    pub trials: usize,
    /// Seed of the first trial.
    pub first_seed: u64,
    /// Length of a run (s).
    pub duration: f64,
    /// The controllers.
    pub controllers: Vec<ControllerChoice>,
    /// Online adaptation (a controller choice with `every_step` overrides the schedule).
    pub adaptation: AdapterConfig,
    /// Measurement noise per state component (empty: none).
    pub noise_std: Vec<f64>,
    /// Cart-pole: success threshold on the state norm.
    pub success_norm: f64,
    /// Quadrotor: position error under which the run counts as settled (m).
    pub settle_threshold: f64,
    /// Write an MCAP recording of the first trial of every controller into this folder.
    pub record_dir: Option<PathBuf>,
    /// The MPC's settings (warm start, QP tolerances, ...), the same for every controller.
    #[serde(default)]
    pub mpc: RtiSettings,
    /// Whether a learned controller degrades to the nominal model when its own step fails
    /// ([`metampc_adapt::AdaptiveController::set_nominal_fallback`]).
    #[serde(default = "yes")]
    pub nominal_fallback: bool,
    /// Where the trials start and what they track.
    #[serde(default)]
    pub protocol: TrialProtocol,
    /// Weigh each stage cost by its interval `dt` and the terminal cost by 1, as the authors'
    /// acados problem does (`cost_scaling`); false: every term by 1.
    #[serde(default)]
    pub scale_stage_costs: bool,
    /// Physics steps of the plant per control period (the authors' PyBullet: 1 at 50 Hz).
    #[serde(default = "five")]
    pub physics_substeps: usize,
    /// Gravitational acceleration of the plant and of the nominal model (m/s^2): 9.81, the
    /// standard value; the authors' PyBullet scene uses 9.8. The data and meta-training keep
    /// 9.81 either way.
    #[serde(default = "standard_gravity")]
    pub gravity: f64,
}

fn standard_gravity() -> f64 {
    metampc_dynamics::GRAVITY
}

fn five() -> usize {
    5
}

fn yes() -> bool {
    true
}

/// Per-trial results of one controller.
#[derive(Clone, Debug, Serialize)]
pub struct TrialResult {
    /// Trial seed.
    pub seed: u64,
    /// Cart-pole: time the state norm first fell below the threshold.
    pub stabilized_at: Option<f64>,
    /// Mean error over every control instant of the run (x-z error for the quadrotor), a
    /// crashed trial's held at its last value.
    pub mean_position_error: f64,
    /// The same mean over the first second.
    pub early_error: f64,
    /// The same mean after the first second.
    pub late_error: f64,
    /// Whether the trial left the episode box or blew up.
    pub crashed: bool,
    /// Time from which the error stays below the threshold (quadrotor).
    pub settled_at: Option<f64>,
    /// The robot's steady-state error ([`Robot::steady_error`]) over the last 2 s: `|z - z_ref|`
    /// for the quadrotor.
    pub steady_z_error: f64,
    /// Steps that fell back.
    pub fallback_steps: usize,
    /// The fallback steps by reason.
    pub fallback_reasons: std::collections::BTreeMap<String, usize>,
    /// Steps whose QP the structured path handed to Clarabel, by reason.
    pub structured_failures: std::collections::BTreeMap<String, usize>,
    /// Steps a learned controller ran on the nominal model after its own failed.
    pub nominal_steps: usize,
    /// Times it degraded to the nominal model.
    pub degradations: usize,
    /// Why the run ended early, if it did.
    pub ended_early: Option<String>,
    /// Adaptation counts (none for the nominal controller).
    pub adaptation: Option<AdapterStats>,
    /// Mean wall time of an inline update (us; 0 without updates).
    pub mean_update_us: f64,
    /// Mean control-step wall time (us).
    pub mean_step_us: f64,
}

/// The results of one controller.
#[derive(Clone, Debug, Serialize)]
pub struct ControllerResult {
    /// Label (variant and schedule).
    pub controller: String,
    /// Cart-pole: successful trials over trials.
    pub success_rate: f64,
    /// Cart-pole: time to stabilize over the successful trials.
    pub time_to_stabilize: MeanStd,
    /// Quadrotor: mean x-z error over trials.
    pub mean_position_error: MeanStd,
    /// Its median over trials.
    pub median_position_error: f64,
    /// Trials that crashed.
    pub crashes: usize,
    /// The error in the first second, over trials.
    pub early_error: MeanStd,
    /// The error after the first second, over trials.
    pub late_error: MeanStd,
    /// Updates accepted over updates finished, over all trials (none without updates).
    pub acceptance: Option<f64>,
    /// Quadrotor: settling time over the settled trials.
    pub settling_time: MeanStd,
    /// Quadrotor: trials that settled.
    pub settled_trials: usize,
    /// Quadrotor: steady-state z error over trials.
    pub steady_z_error: MeanStd,
    /// Position error over time, mean over trials (sampled every control step).
    pub error_curve_mean: Vec<f64>,
    /// Position error over time, std over trials.
    pub error_curve_std: Vec<f64>,
    /// Trials still running at each step (a crashed trial's error is held, and still counts in
    /// the curve).
    pub error_curve_trials: Vec<usize>,
    /// Mean control-step wall time over trials (us).
    pub mean_step_us: f64,
    /// Every trial.
    pub trials: Vec<TrialResult>,
    /// The first trial's state trajectory (for figures).
    pub example_states: Vec<Vec<f64>>,
    /// x-z positions of the first ten trials (for tracking figures).
    pub example_positions: Vec<Vec<[f64; 2]>>,
    /// Recording of the first trial, if recorded.
    pub recording: Option<PathBuf>,
}

/// The results of a robot experiment.
#[derive(Clone, Debug, Serialize)]
pub struct RobotExperimentResult {
    /// Which robot and task.
    pub system: String,
    /// Settings used.
    pub config: RobotExperimentConfig,
    /// Control period (s).
    pub control_period: f64,
    /// One entry per controller, in the order given.
    pub controllers: Vec<ControllerResult>,
}

/// Runs every controller of `config` on every trial, with `meta_init` for the MetaMLP; each
/// finished trial is reported to `progress`.
pub fn run<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    meta_init: &Mlp,
    progress: &dyn Progress,
) -> Result<RobotExperimentResult> {
    let system = robot.experiment();
    let (stage, done) = (format!("trials {system}"), AtomicU64::new(0));
    let jobs: Vec<(usize, u64)> = (0..config.controllers.len())
        .flat_map(|c| (0..config.trials as u64).map(move |t| (c, config.first_seed + t)))
        .collect();
    let logs: Vec<Result<(EpisodeLog, Option<PathBuf>)>> = jobs
        .par_iter()
        .map(|&(c, seed)| {
            let log = run_trial(robot, config, config.controllers[c], seed, meta_init);
            progress.update(&stage, done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len() as u64, &[]);
            log
        })
        .collect();
    let mut logs = logs.into_iter();
    let full_length = |dt: f64| (config.duration / dt).round() as usize + 1;
    let mut controllers = Vec::new();
    let mut control_period = 0.02;
    for choice in &config.controllers {
        let mut trials = Vec::new();
        let mut curves: Vec<Vec<f64>> = Vec::new();
        let mut running: Vec<usize> = Vec::new();
        let (mut example_states, mut example_positions, mut recording) = (Vec::new(), Vec::new(), None);
        for t in 0..config.trials {
            let (log, path) = logs.next().expect("one log per job")?;
            control_period = log.control_period;
            let seed = config.first_seed + t as u64;
            let errors: Vec<f64> = log.states.iter().zip(&log.references).map(|(x, r)| robot.error(x, r)).collect();
            running.push(errors.len());
            let errors = held_to_the_end(errors, full_length(log.control_period));
            trials.push(summarize(robot, config, seed, &log, &errors));
            if t == 0 {
                example_states = log.states.clone();
                recording = path;
            }
            if t < 10 {
                if let Some(positions) = log.states.iter().map(|x| robot.plane_position(x)).collect() {
                    example_positions.push(positions);
                }
            }
            curves.push(errors);
        }
        let steps = curves.iter().map(Vec::len).max().unwrap_or(0);
        let column = |k: usize| MeanStd::of(&curves.iter().filter_map(|c| c.get(k).copied()).collect::<Vec<_>>());
        let over_trials = |f: fn(&TrialResult) -> f64| MeanStd::of(&trials.iter().map(f).collect::<Vec<_>>());
        let means: Vec<f64> = trials.iter().map(|t| t.mean_position_error).collect();
        let stabilized: Vec<f64> = trials.iter().filter_map(|t| t.stabilized_at).collect();
        let settled: Vec<f64> = trials.iter().filter_map(|t| t.settled_at).collect();
        controllers.push(ControllerResult {
            controller: choice.label(),
            success_rate: stabilized.len() as f64 / config.trials.max(1) as f64,
            time_to_stabilize: MeanStd::of(&stabilized),
            mean_position_error: MeanStd::of(&means),
            median_position_error: median(&means),
            crashes: trials.iter().filter(|t| t.crashed).count(),
            early_error: over_trials(|t| t.early_error),
            late_error: over_trials(|t| t.late_error),
            acceptance: acceptance(&trials),
            settling_time: MeanStd::of(&settled),
            settled_trials: settled.len(),
            steady_z_error: MeanStd::of(&trials.iter().map(|t| t.steady_z_error).collect::<Vec<_>>()),
            error_curve_mean: (0..steps).map(|k| column(k).mean).collect(),
            error_curve_std: (0..steps).map(|k| column(k).std).collect(),
            error_curve_trials: (0..steps).map(|k| running.iter().filter(|&&len| len > k).count()).collect(),
            mean_step_us: trials.iter().map(|t| t.mean_step_us).sum::<f64>() / trials.len().max(1) as f64,
            trials,
            example_states,
            example_positions,
            recording,
        });
    }
    Ok(RobotExperimentResult { system: system.into(), config: config.clone(), control_period, controllers })
}

fn summarize<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    seed: u64,
    log: &EpisodeLog,
    errors: &[f64],
) -> TrialResult {
    let dt = log.control_period;
    let (mut stabilized_at, mut settled_at) = (None, None);
    match robot.success_rule() {
        SuccessRule::FirstBelow => {
            stabilized_at = errors.iter().position(|&e| e < config.success_norm).map(|k| k as f64 * dt);
        }
        SuccessRule::StaysBelow if log.ended_early.is_none() => {
            settled_at = match errors.iter().rposition(|&e| e >= config.settle_threshold) {
                None => Some(0.0),
                Some(k) if k + 1 < errors.len() => Some((k + 1) as f64 * dt),
                Some(_) => None,
            };
        }
        SuccessRule::StaysBelow => {}
    }
    let tail = ((2.0 / dt) as usize).min(log.states.len());
    let steady_z_error = log.states[log.states.len() - tail..]
        .iter()
        .zip(&log.references[log.references.len() - tail..])
        .map(|(x, r)| robot.steady_error(x, r))
        .sum::<f64>()
        / tail.max(1) as f64;
    let first_second = ((1.0 / dt).round() as usize).min(errors.len());
    let mean = |e: &[f64]| if e.is_empty() { f64::NAN } else { e.iter().sum::<f64>() / e.len() as f64 };
    TrialResult {
        seed,
        stabilized_at,
        mean_position_error: mean(errors),
        early_error: mean(&errors[..first_second]),
        late_error: mean(&errors[first_second..]),
        crashed: log.ended_early.is_some(),
        settled_at,
        steady_z_error,
        fallback_steps: log.fallback_steps,
        fallback_reasons: log.fallback_reasons.clone(),
        structured_failures: log.structured_failures.clone(),
        nominal_steps: log.nominal_steps,
        degradations: log.degradations,
        ended_early: log.ended_early.clone(),
        adaptation: log.adaptation,
        mean_update_us: log.mean_update_us,
        mean_step_us: log.mean_step_us,
    }
}

/// `errors` of a run that may have ended early, over the full `length`: a crash holds its last
/// finite error for the rest of the run, and a non-finite error is that one too.
fn held_to_the_end(mut errors: Vec<f64>, length: usize) -> Vec<f64> {
    let held = errors.iter().rev().copied().find(|e| e.is_finite()).unwrap_or(f64::NAN);
    for e in errors.iter_mut().filter(|e| !e.is_finite()) {
        *e = held;
    }
    let length = length.max(errors.len());
    errors.resize(length, held);
    errors
}

/// Accepted over finished updates of `trials` (none if no update finished).
fn acceptance(trials: &[TrialResult]) -> Option<f64> {
    let (accepted, updates) =
        trials.iter().filter_map(|t| t.adaptation).fold((0, 0), |(a, u), s| (a + s.accepted, u + s.updates));
    (updates > 0).then(|| accepted as f64 / updates as f64)
}

/// The median of `values` (NaN for none; the mean of the middle two for an even count).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// One trial of one controller (recorded if it is the first trial and recording is on).
pub fn run_trial<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    choice: ControllerChoice,
    seed: u64,
    meta_init: &Mlp,
) -> Result<(EpisodeLog, Option<PathBuf>)> {
    let trial = Trial::new(seed);
    let x0 = trial.initial_state(&config.protocol.initial_states(robot));
    let true_params = robot.with_gravity(robot.true_params(), config.gravity);
    let mut plant = robot.trial_plant(&true_params, &trial, &config.noise_std, config.physics_substeps)?;
    let system = robot.experiment();
    let mut adapter = config.adaptation;
    if choice.every_step {
        // Every-step batches overlap and are soon fit to the noise floor, where plain Adam
        // steps end worse and the guard rejects half of them; keeping the best iterate
        // accepts every update at the same error (docs/decisions.md, "Ablations").
        adapter.schedule = UpdateSchedule::EveryStep;
        adapter.keep_best_iterate = true;
    }
    let spec = ControllerSpec {
        variant: choice.variant,
        meta_init: Some(meta_init),
        network_seed: trial.network_seed(),
        adapter,
        rti: config.mpc,
        scale_stage_costs: config.scale_stage_costs,
        gravity: config.gravity,
    };
    let dt = plant.settings().control_period();
    let mut controller = build_controller(robot, &spec, dt)?;
    controller.set_nominal_fallback(config.nominal_fallback);
    // The input reference is the nominal model's hover input, under the trial's gravity.
    let mut protocol = config.protocol.clone();
    if protocol.input_reference.is_none() {
        protocol.input_reference = Some(robot.input_reference_with_gravity(config.gravity));
    }
    let path = match &config.record_dir {
        Some(dir) if seed == config.first_seed => Some(recording_path(dir, system, &choice.label(), seed)),
        _ => None,
    };
    let mut recorder = match &path {
        Some(p) => {
            let meta = [("system", system.to_string()), ("controller", choice.label()), ("seed", seed.to_string())]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect();
            Some(Recorder::create(p, &meta)?)
        }
        None => None,
    };
    let log = run_episode(robot, &protocol, &mut controller, plant.as_mut(), &x0, config.duration, recorder.as_mut())?;
    if let Some(r) = recorder {
        r.finish()?;
    }
    Ok((log, path))
}

/// `<dir>/<system>-<controller>-seed<seed>.mcap` with spaces and brackets removed.
pub fn recording_path(dir: &Path, system: &str, controller: &str, seed: u64) -> PathBuf {
    let clean: String =
        controller.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' }).collect();
    dir.join(format!("{system}-{}-seed{seed}.mcap", clean.trim_matches('-').replace("--", "-")))
}

#[cfg(test)]
mod tests {
    use super::{held_to_the_end, median};

    #[test]
    fn a_crash_holds_its_last_finite_error_to_the_end() {
        assert_eq!(held_to_the_end(vec![0.5, 0.4, 2.0], 6), vec![0.5, 0.4, 2.0, 2.0, 2.0, 2.0]);
        assert_eq!(held_to_the_end(vec![0.5, 3.0, f64::NAN], 4), vec![0.5, 3.0, 3.0, 3.0]);
        assert_eq!(held_to_the_end(vec![0.1, 0.2], 2), vec![0.1, 0.2]);
        // The mean over every instant of a 10-step run that crashed after 2: 8 of 10 held.
        let e = held_to_the_end(vec![0.0, 1.0], 10);
        assert_eq!(e.iter().sum::<f64>() / 10.0, 0.9);
    }

    #[test]
    fn median_of_odd_even_and_empty_samples() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
        // One crash does not move it.
        assert_eq!(median(&[0.03, 0.04, 6.2]), 0.04);
    }
}
