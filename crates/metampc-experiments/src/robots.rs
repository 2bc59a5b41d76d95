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

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use metampc_adapt::{AdapterConfig, AdapterStats, UpdateSchedule, Variant};
use metampc_mpc::RtiSettings;
use metampc_nn::Mlp;
use metampc_record::Recorder;
use metampc_sim::tasks::Trial;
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
    /// Mean x-z error over the run (quadrotor).
    pub mean_position_error: f64,
    /// Time from which the error stays below the threshold (quadrotor).
    pub settled_at: Option<f64>,
    /// The robot's steady-state error ([`Robot::steady_error`]) over the last 2 s: `|z - z_ref|`
    /// for the quadrotor.
    pub steady_z_error: f64,
    /// Steps that fell back.
    pub fallback_steps: usize,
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
    /// Trials the error curve averages at each step: those still running (an episode that
    /// ends early drops out from then on).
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
    let mut controllers = Vec::new();
    let mut control_period = 0.02;
    for choice in &config.controllers {
        let mut trials = Vec::new();
        let mut curves: Vec<Vec<f64>> = Vec::new();
        let (mut example_states, mut example_positions, mut recording) = (Vec::new(), Vec::new(), None);
        for t in 0..config.trials {
            let (log, path) = logs.next().expect("one log per job")?;
            control_period = log.control_period;
            let seed = config.first_seed + t as u64;
            let errors: Vec<f64> = log.states.iter().zip(&log.references).map(|(x, r)| robot.error(x, r)).collect();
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
        let running = |k: usize| curves.iter().filter_map(move |c| c.get(k).copied());
        let column = |k: usize| MeanStd::of(&running(k).collect::<Vec<_>>());
        let stabilized: Vec<f64> = trials.iter().filter_map(|t| t.stabilized_at).collect();
        let settled: Vec<f64> = trials.iter().filter_map(|t| t.settled_at).collect();
        controllers.push(ControllerResult {
            controller: choice.label(),
            success_rate: stabilized.len() as f64 / config.trials.max(1) as f64,
            time_to_stabilize: MeanStd::of(&stabilized),
            mean_position_error: MeanStd::of(&trials.iter().map(|t| t.mean_position_error).collect::<Vec<_>>()),
            settling_time: MeanStd::of(&settled),
            settled_trials: settled.len(),
            steady_z_error: MeanStd::of(&trials.iter().map(|t| t.steady_z_error).collect::<Vec<_>>()),
            error_curve_mean: (0..steps).map(|k| column(k).mean).collect(),
            error_curve_std: (0..steps).map(|k| column(k).std).collect(),
            error_curve_trials: (0..steps).map(|k| running(k).count()).collect(),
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
    TrialResult {
        seed,
        stabilized_at,
        mean_position_error: errors.iter().sum::<f64>() / errors.len().max(1) as f64,
        settled_at,
        steady_z_error,
        fallback_steps: log.fallback_steps,
        nominal_steps: log.nominal_steps,
        degradations: log.degradations,
        ended_early: log.ended_early.clone(),
        adaptation: log.adaptation,
        mean_update_us: log.mean_update_us,
        mean_step_us: log.mean_step_us,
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
    let x0 = trial.initial_state(&robot.initial_states());
    let mut plant = robot.trial_plant(&robot.true_params(), &trial, &config.noise_std)?;
    let system = robot.experiment();
    let mut adapter = config.adaptation;
    if choice.every_step {
        adapter.schedule = UpdateSchedule::EveryStep;
    }
    let spec = ControllerSpec {
        variant: choice.variant,
        meta_init: Some(meta_init),
        network_seed: trial.network_seed(),
        adapter,
        rti: config.mpc,
    };
    let dt = plant.settings().control_period();
    let mut controller = build_controller(robot, &spec, dt)?;
    controller.set_nominal_fallback(config.nominal_fallback);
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
    let log = run_episode(robot, &mut controller, plant.as_mut(), &x0, config.duration, recorder.as_mut())?;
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
