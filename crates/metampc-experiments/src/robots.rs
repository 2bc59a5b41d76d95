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
//!
//! The learned controllers' networks compute in `f64` or in `f32`
//! ([`RobotExperimentConfig::network_dtype`]): the meta-learned initialization is rounded to
//! the dtype, a fresh network is initialized in it from the trial's seed, and the online
//! fine-tuning runs in it; the MPC, the plant and the scores are `f64` either way.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use metampc_adapt::{AdapterConfig, AdapterStats, UpdateSchedule, Variant};
use metampc_core::{Dtype, Real};
use metampc_mpc::{InitialPlan, RtiSettings};
use metampc_nn::Mlp;
use metampc_record::Recorder;
use metampc_sim::tasks::Trial;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use metampc_adapt::AdaptiveController;

use crate::closed_loop::{ControllerSpec, EpisodeLog, build_controller_as, run_episode_interruptible};
pub use crate::closed_loop::{InitialStates, TrialProtocol};
use crate::error::{Result, invalid};
use crate::plants::{PlantFactory, PlantRequest};
use crate::progress::Progress;
use crate::stats::MeanStd;
use crate::systems::{Robot, SuccessRule};
use metampc_core::interrupt::{Interrupt, Never};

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

/// Which weights the trials of a learned controller start from.
///
/// The authors' loop runs its 100 trials in one process, each with a new network, but the
/// solver keeps the L4CasADi model's name, so their MPC most likely ran the previous trial's
/// adapted weights until the trial's first update loaded its own network (docs/protocol.md,
/// "What the paper's figures measured"). Deserializes from `false` / `true` (off / full) or
/// from the names.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CarryWeights {
    /// Every trial starts afresh (a new network for the MLP, the meta-init for the MetaMLP):
    /// the paper's description.
    #[default]
    Off,
    /// Each trial starts from the weights and the Adam state the previous trial ended with
    /// (its samples and update schedule start afresh).
    Full,
    /// The MPC runs the previous trial's final weights until the trial's first accepted
    /// update, which brings the trial's own network (fresh, fine-tuned): what the authors'
    /// code most likely did.
    UntilFirstUpdate,
}

impl<'de> Deserialize<'de> for CarryWeights {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(rename_all = "snake_case")]
        enum Mode {
            Off,
            Full,
            UntilFirstUpdate,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Flag(bool),
            Mode(Mode),
        }
        match Form::deserialize(d).map_err(|_| {
            serde::de::Error::custom("carry_weights: expected false, true, \"off\", \"full\" or \"until_first_update\"")
        })? {
            Form::Flag(false) | Form::Mode(Mode::Off) => Ok(Self::Off),
            Form::Flag(true) | Form::Mode(Mode::Full) => Ok(Self::Full),
            Form::Mode(Mode::UntilFirstUpdate) => Ok(Self::UntilFirstUpdate),
        }
    }
}

/// How the cart-pole's time to stabilize is read off a trial.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StabilizeTime {
    /// The first state `x_k` (`k >= 0`) whose error is below `success_norm`, at its time `k dt`.
    #[default]
    FirstState,
    /// The authors' (their result files to 0.00 s): the first step `i` after which the state
    /// `x_{i+1}` is below `success_norm`, reported as `i dt`, one period earlier.
    Authors,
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
    /// standard value; the authors' PyBullet scene uses 9.8. The data for meta-training have
    /// their own ([`crate::dataset::CollectionMpc`]).
    #[serde(default = "standard_gravity")]
    pub gravity: f64,
    /// The plant backend: `"rapier"` (built in) or a name registered with
    /// [`crate::plants::register_backend`] (the Python module's `"pybullet"`).
    #[serde(default = "built_in_plant")]
    pub plant: String,
    /// With `mpc.initial_plan = "guess"`: the state at every node of each trial's first plan,
    /// with zero inputs (the authors' acados `x_start`: zeros for the cart-pole,
    /// `[0, 0, 0.75, 0, 0, 0]` for the quadrotor); none: zeros. Refused with another plan.
    #[serde(default)]
    pub initial_iterate: Option<Vec<f64>>,
    /// Whether the trials of a learned controller carry its weights from one to the next
    /// ([`CarryWeights`]; off by default, as the paper describes).
    #[serde(default)]
    pub carry_weights: CarryWeights,
    /// How the cart-pole's time to stabilize is read ([`StabilizeTime`]).
    #[serde(default)]
    pub stabilize_time: StabilizeTime,
    /// Keep every trial's states and inputs in its result (for per-seed comparisons; off, the
    /// results hold the first trial's only).
    #[serde(default)]
    pub keep_trajectories: bool,
    /// The dtype the learned controllers' networks compute and fine-tune in: `"float64"` (the
    /// default; then left out of the JSON, which stays as before the setting existed) or
    /// `"float32"`. The MPC stays `f64`.
    #[serde(default, skip_serializing_if = "Dtype::is_float64")]
    pub network_dtype: Dtype,
}

impl RobotExperimentConfig {
    /// Checks every setting ([`RobotExperimentConfig::validate`]) and those that depend on a
    /// robot with `n` states and `m` inputs (the protocol's states, the initial iterate).
    pub fn validate_for(&self, n: usize, m: usize) -> Result<()> {
        self.validate()?;
        if self.trials > MAX_TRIALS {
            return Err(invalid("trials", format!("{} is more than {MAX_TRIALS}", self.trials)));
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration <= 3600.0) {
            return Err(invalid("duration", format!("{} s is not in (0, 3600]", self.duration)));
        }
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(invalid("gravity", format!("{} must be positive", self.gravity)));
        }
        if !(1..=100).contains(&self.physics_substeps) {
            return Err(invalid("physics_substeps", format!("{} is not in 1..=100", self.physics_substeps)));
        }
        self.protocol.validate(self.trials, n, m)?;
        check_initial_iterate(&self.initial_iterate, self.mpc.initial_plan, n)
    }
}

/// The most trials an experiment runs (a bound on what a config can allocate).
pub const MAX_TRIALS: usize = 100_000;

/// An initial iterate is a finite state, given only with [`InitialPlan::Guess`].
pub(crate) fn check_initial_iterate(iterate: &Option<Vec<f64>>, plan: InitialPlan, n: usize) -> Result<()> {
    match iterate {
        Some(_) if plan != InitialPlan::Guess => {
            Err(invalid("initial_iterate", "is used only with mpc.initial_plan = \"guess\""))
        }
        Some(x) if x.len() != n || !x.iter().all(|v| v.is_finite()) => {
            Err(invalid("initial_iterate", format!("{} components, expected {n} finite ones", x.len())))
        }
        _ => Ok(()),
    }
}

/// Sets the plan of `controller`'s next episode to `iterate` (zeros if none) at every node and
/// zero inputs, when `plan` is [`InitialPlan::Guess`]; nothing otherwise.
pub(crate) fn set_initial_iterate<N: metampc_dynamics::MechanicalSystem + Clone + 'static, T: Real>(
    controller: &mut metampc_adapt::AdaptiveController<N, T>,
    plan: InitialPlan,
    iterate: &Option<Vec<f64>>,
) -> Result<()> {
    if plan != InitialPlan::Guess {
        return Ok(());
    }
    let (n, m, horizon) = {
        let ocp = controller.solver().ocp();
        (ocp.state_dim(), ocp.input_dim(), ocp.horizon())
    };
    let x: Vec<f64> = match iterate {
        Some(x) => (0..=horizon).flat_map(|_| x.iter().copied()).collect(),
        None => vec![0.0; (horizon + 1) * n],
    };
    controller.solver_mut().set_initial_guess(&x, &vec![0.0; horizon * m])?;
    Ok(())
}

fn built_in_plant() -> String {
    crate::plants::BUILT_IN.to_string()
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
    /// The true states `x_0 .. x_K` and the inputs `u_0 .. u_{K-1}`, with `keep_trajectories`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<[Vec<Vec<f64>>; 2]>,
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
    run_with_plants(robot, config, meta_init, None, progress)
}

/// The episodes of one trial job, each with the path of its recording.
type TrialLogs = Vec<Result<(EpisodeLog, Option<PathBuf>)>>;

/// [`run`] with the trials' plants from `plants` (one per trial, [`crate::plants`]) instead of
/// the backend `config.plant` names; `plants` and a `config.plant` other than the built-in one
/// are refused together.
pub fn run_with_plants<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    meta_init: &Mlp,
    plants: Option<&dyn PlantFactory>,
    progress: &dyn Progress,
) -> Result<RobotExperimentResult> {
    let named = crate::plants::backend(&config.plant)?;
    let plants = match (plants, named.as_deref()) {
        (Some(_), Some(_)) => {
            return Err(metampc_core::InvalidSetting::new(
                "plant",
                format!("a plant factory was given and the configuration names plant {:?}", config.plant),
            )
            .into());
        }
        (given, named) => given.or(named),
    };
    let system = robot.experiment();
    config.validate_for(robot.initial_states().lower.len(), robot.input_reference().len())?;
    let (stage, done) = (format!("trials {system}"), AtomicU64::new(0));
    let total = (config.controllers.len() * config.trials) as u64;
    let report = || progress.update(&stage, done.fetch_add(1, Ordering::Relaxed) + 1, total, &[]);
    // Carried trials of a learned controller run in sequence, one job per controller; every
    // other trial is a job of its own. Jobs are listed by controller, then trial, so the logs
    // come back in that order whatever the number of threads.
    let carried =
        |c: usize| config.carry_weights != CarryWeights::Off && config.controllers[c].variant != Variant::Nominal;
    let jobs: Vec<(usize, Option<u64>)> = (0..config.controllers.len())
        .flat_map(|c| {
            let seeds: Vec<Option<u64>> = if carried(c) {
                vec![None]
            } else {
                (0..config.trials as u64).map(|t| Some(config.first_seed + t)).collect()
            };
            seeds.into_iter().map(move |s| (c, s))
        })
        .collect();
    let jobs =
        TrialJobs { robot, config, meta_init, plants, jobs: &jobs, report: &report, interrupt: progress.interrupt() };
    let logs: Vec<TrialLogs> = match config.network_dtype {
        Dtype::Float64 => jobs.run::<f64>(),
        Dtype::Float32 => jobs.run::<f32>(),
    };
    let logs: Vec<Result<(EpisodeLog, Option<PathBuf>)>> = logs.into_iter().flatten().collect();
    let mut logs = logs.into_iter();
    let full_length = |dt: f64| (config.duration / dt).round() as usize + 1;
    let mut controllers = Vec::new();
    // Each trial's log says its plant's period; this is the value when there is none.
    let mut control_period = metampc_sim::PlantSettings::default().control_period();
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

/// The trial jobs of [`run_with_plants`]: `(controller, seed)`, a seed of none for a carried
/// sequence of every trial.
struct TrialJobs<'a, R: Robot> {
    robot: &'a R,
    config: &'a RobotExperimentConfig,
    meta_init: &'a Mlp,
    plants: Option<&'a dyn PlantFactory>,
    jobs: &'a [(usize, Option<u64>)],
    /// Counts a finished trial in the progress.
    report: &'a (dyn Fn() + Sync),
    interrupt: &'a dyn Interrupt,
}

impl<R: Robot> TrialJobs<'_, R> {
    /// Every job in parallel, the networks computing in `T`; the logs in the jobs' order.
    fn run<T: Real>(&self) -> Vec<TrialLogs> {
        let config = self.config;
        // One trial of controller `c`, counted in the progress once it ends.
        let trial = |c: usize, seed: u64, carry: &mut Carry<R::Model, T>| {
            let log = run_trial_carrying(
                self.robot,
                config,
                config.controllers[c],
                seed,
                self.meta_init,
                self.plants,
                carry,
                self.interrupt,
            );
            (self.report)();
            log
        };
        self.jobs
            .par_iter()
            .map(|&(c, seed)| match seed {
                Some(seed) => vec![trial(c, seed, &mut Carry::Fresh)],
                None => {
                    let mut carry = Carry::default();
                    (0..config.trials).map(|t| trial(c, config.first_seed + t as u64, &mut carry)).collect()
                }
            })
            .collect()
    }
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
            // The logged errors are those of x_0 .. x_K, held after a crash (not past the log).
            let logged = &errors[..log.states.len().min(errors.len())];
            stabilized_at = match config.stabilize_time {
                StabilizeTime::FirstState => logged.iter().position(|&e| e < config.success_norm),
                StabilizeTime::Authors => logged.iter().skip(1).position(|&e| e < config.success_norm),
            }
            .map(|k| k as f64 * dt);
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
        trajectory: config.keep_trajectories.then(|| [log.states.clone(), log.inputs.clone()]),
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

/// One trial of one controller (recorded if it is the first trial and recording is on), fresh
/// whatever `config.carry_weights` says (see [`run`]), on the plant backend `config.plant` names.
pub fn run_trial<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    choice: ControllerChoice,
    seed: u64,
    meta_init: &Mlp,
) -> Result<(EpisodeLog, Option<PathBuf>)> {
    let named = crate::plants::backend(&config.plant)?;
    let backend = named.as_deref();
    match config.network_dtype {
        Dtype::Float64 => {
            run_trial_carrying::<R, f64>(robot, config, choice, seed, meta_init, backend, &mut Carry::Fresh, &Never)
        }
        Dtype::Float32 => {
            run_trial_carrying::<R, f32>(robot, config, choice, seed, meta_init, backend, &mut Carry::Fresh, &Never)
        }
    }
}

/// What a trial hands to the next one of the same controller ([`CarryWeights`]), its network
/// in `T`.
#[derive(Default)]
pub enum Carry<N: metampc_dynamics::MechanicalSystem + Clone + 'static, T: Real = f64> {
    /// Nothing: the trial starts afresh and hands nothing on.
    Fresh,
    /// Nothing yet: the first trial of a carried sequence.
    #[default]
    Start,
    /// The whole controller ([`CarryWeights::Full`]).
    Controller(Box<AdaptiveController<N, T>>),
    /// The weights the MPC ended with ([`CarryWeights::UntilFirstUpdate`]).
    Weights(Vec<T>),
}

/// [`run_trial`] on a plant from `plants` (none: the built-in plant), taking over from the
/// previous trial what `carry` holds (as `config.carry_weights` says) and leaving there what the
/// next trial takes. `interrupt` is asked before every control step. The networks compute in
/// `T` (the carried state's type), whatever `config.network_dtype` says.
#[expect(clippy::too_many_arguments, reason = "the parts of one trial, each owned by a different caller")]
pub fn run_trial_carrying<R: Robot, T: Real>(
    robot: &R,
    config: &RobotExperimentConfig,
    choice: ControllerChoice,
    seed: u64,
    meta_init: &Mlp,
    plants: Option<&dyn PlantFactory>,
    carry: &mut Carry<R::Model, T>,
    interrupt: &dyn Interrupt,
) -> Result<(EpisodeLog, Option<PathBuf>)> {
    // Before the setup too: a stopped run skips its remaining trials at once.
    interrupt.check()?;
    let trial = Trial::new(seed);
    let index = seed.checked_sub(config.first_seed).map_or(usize::MAX, |i| i as usize);
    let x0 = config.protocol.initial_state(robot, index, &trial)?;
    let true_params = robot.with_gravity(robot.true_params(), config.gravity);
    let mut plant = match plants {
        None => robot.trial_plant(&true_params, &trial, &config.noise_std, config.physics_substeps)?,
        Some(factory) => {
            let ocp = robot.ocp()?;
            factory.plant(&PlantRequest {
                system: robot.name(),
                experiment: robot.experiment(),
                seed,
                state_dim: ocp.state_dim(),
                settings: robot.trial_settings(&trial, &config.noise_std, config.physics_substeps),
                input_lower: ocp.input_lower().to_vec(),
                input_upper: ocp.input_upper().to_vec(),
                gravity: config.gravity,
            })?
        }
    };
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
    let mut controller = match std::mem::replace(carry, Carry::Start) {
        Carry::Controller(mut c) => {
            // The weights and the optimizer go on; the samples and the schedule start afresh.
            if let Some(a) = c.adapter_mut() {
                a.start_trial();
            }
            // Leaves a degraded state of the last trial: the trial starts on its learned model.
            c.set_nominal_fallback(false);
            c
        }
        Carry::Weights(w) => {
            let mut c = Box::new(build_controller_as::<R, T>(robot, &spec, dt)?);
            c.solver_mut().dynamics_mut().set_weights(&w)?;
            c
        }
        Carry::Fresh => {
            *carry = Carry::Fresh;
            Box::new(build_controller_as::<R, T>(robot, &spec, dt)?)
        }
        Carry::Start => Box::new(build_controller_as::<R, T>(robot, &spec, dt)?),
    };
    controller.set_nominal_fallback(config.nominal_fallback);
    set_initial_iterate(&mut controller, config.mpc.initial_plan, &config.initial_iterate)?;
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
    let log = run_episode_interruptible(
        robot,
        &protocol,
        &mut controller,
        plant.as_mut(),
        &x0,
        config.duration,
        recorder.as_mut(),
        interrupt,
    )?;
    if let Some(r) = recorder {
        r.finish()?;
    }
    match (&*carry, config.carry_weights) {
        (Carry::Fresh, _) | (_, CarryWeights::Off) => {}
        (_, CarryWeights::Full) => *carry = Carry::Controller(controller),
        (_, CarryWeights::UntilFirstUpdate) => {
            *carry = Carry::Weights(controller.solver().dynamics().mlp().params().to_vec());
        }
    }
    Ok((log, path))
}

/// A recorded trial of another implementation, to replay: the measured states `x_0 .. x_K`
/// and the inputs `u_0 .. u_{K-1}` applied between them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedTrial {
    /// States, `K + 1` of them.
    pub states: Vec<Vec<f64>>,
    /// Inputs, `K` of them.
    pub inputs: Vec<Vec<f64>>,
}

/// What our controller does at a recorded trial's states ([`replay`]).
#[derive(Clone, Debug, Serialize)]
pub struct ReplayLog {
    /// Control period (s).
    pub control_period: f64,
    /// Our input at each recorded state `x_k`.
    pub inputs: Vec<Vec<f64>>,
    /// Our model's acceleration (velocity rows of `xdot`) at `(x_k, u_k)` with the recorded
    /// input, with the weights the step's MPC used.
    pub model_acceleration: Vec<Vec<f64>>,
    /// The recorded acceleration `(v_{k+1} - v_k) / dt`.
    pub measured_acceleration: Vec<Vec<f64>>,
    /// Our plant's state one control period after `x_k` under the recorded `u_k` (the plant
    /// reset to `x_k`): where the plant models part.
    pub plant_next: Vec<Vec<f64>>,
    /// Steps at which an update finished, with its outcome.
    pub updates: Vec<(usize, String)>,
    /// Steps whose QP fell back.
    pub fallback_steps: Vec<usize>,
}

/// Replays recorded trials through the controller of `choice` as `config` builds it: at each
/// recorded state our MPC computes its input, but the recorded input is what the adapter
/// learns from (so its labels are those of the record) and what moves to the next recorded
/// state. Trials run in order, and carry weights as `config.carry_weights` says (replays of
/// the authors' 100-trial loop carry weights trained on their own records). Trial `i` has seed
/// `config.first_seed + i` (its fresh network, its noise-free plant). The network computes in
/// `config.network_dtype`.
pub fn replay<R: Robot>(
    robot: &R,
    config: &RobotExperimentConfig,
    choice: ControllerChoice,
    meta_init: &Mlp,
    records: &[RecordedTrial],
) -> Result<Vec<ReplayLog>> {
    match config.network_dtype {
        Dtype::Float64 => replay_as::<R, f64>(robot, config, choice, meta_init, records),
        Dtype::Float32 => replay_as::<R, f32>(robot, config, choice, meta_init, records),
    }
}

/// [`replay`] with the network in `T`.
fn replay_as<R: Robot, T: Real>(
    robot: &R,
    config: &RobotExperimentConfig,
    choice: ControllerChoice,
    meta_init: &Mlp,
    records: &[RecordedTrial],
) -> Result<Vec<ReplayLog>> {
    let (n, m) = (robot.initial_states().lower.len(), robot.input_reference().len());
    config.validate_for(n, m)?;
    if records.len() > MAX_TRIALS {
        return Err(invalid("records", format!("{} trials, at most {MAX_TRIALS}", records.len())));
    }
    let mut carried: Option<Vec<T>> = None;
    let mut carried_controller: Option<AdaptiveController<R::Model, T>> = None;
    let mut out = Vec::with_capacity(records.len());
    for (i, record) in records.iter().enumerate() {
        let k_steps = record.inputs.len();
        if record.states.len() != k_steps + 1
            || record.states.iter().any(|x| x.len() != n || !x.iter().all(|v| v.is_finite()))
            || record.inputs.iter().any(|u| u.len() != m || !u.iter().all(|v| v.is_finite()))
        {
            return Err(invalid(
                "records",
                format!("trial {i}: expected K + 1 finite states of {n} and K finite inputs of {m} components"),
            ));
        }
        let trial = Trial::new(config.first_seed + i as u64);
        let true_params = robot.with_gravity(robot.true_params(), config.gravity);
        // No episode box: a recorded state far out (their nominal cart-pole runs to 10 m) is
        // still a state to step from.
        let settings = metampc_sim::PlantSettings { substeps: config.physics_substeps, ..Default::default() };
        let mut plant = robot.plant(&true_params, settings)?;
        let dt = plant.settings().control_period();
        let spec = ControllerSpec {
            variant: choice.variant,
            meta_init: Some(meta_init),
            network_seed: trial.network_seed(),
            adapter: config.adaptation,
            rti: config.mpc,
            scale_stage_costs: config.scale_stage_costs,
            gravity: config.gravity,
        };
        let mut c = match (carried_controller.take(), config.carry_weights) {
            (Some(mut c), CarryWeights::Full) => {
                if let Some(a) = c.adapter_mut() {
                    a.start_trial();
                }
                c
            }
            _ => build_controller_as::<R, T>(robot, &spec, dt)?,
        };
        if let (Some(w), CarryWeights::UntilFirstUpdate) = (&carried, config.carry_weights) {
            c.solver_mut().dynamics_mut().set_weights(w)?;
        }
        set_initial_iterate(&mut c, config.mpc.initial_plan, &config.initial_iterate)?;
        let u_ref = config
            .protocol
            .input_reference
            .clone()
            .unwrap_or_else(|| robot.input_reference_with_gravity(config.gravity));
        c.start_episode(&record.states[0], &u_ref)?;
        let (horizon, shooting_dt) = (c.solver().ocp().horizon(), c.solver().ocp().dt());
        let velocities = c.solver().dynamics().rows().to_vec();
        let mut horizon_ref = vec![0.0; (horizon + 1) * n];
        let u_refs: Vec<f64> = (0..horizon).flat_map(|_| u_ref.iter().copied()).collect();
        c.solver_mut().set_input_reference(&u_refs)?;
        let mut log = ReplayLog {
            control_period: dt,
            inputs: Vec::with_capacity(k_steps),
            model_acceleration: Vec::with_capacity(k_steps),
            measured_acceleration: Vec::with_capacity(k_steps),
            plant_next: Vec::with_capacity(k_steps),
            updates: Vec::new(),
            fallback_steps: Vec::new(),
        };
        let (mut u, mut xdot) = (vec![0.0; m], vec![0.0; n]);
        for k in 0..k_steps {
            let (x, u_rec, x_next) = (&record.states[k], &record.inputs[k], &record.states[k + 1]);
            let t = k as f64 * dt;
            if k == 0 || robot.is_tracking() {
                for (j, stage) in horizon_ref.chunks_mut(n).enumerate() {
                    robot.reference(t + j as f64 * shooting_dt, stage);
                    if !config.protocol.velocity_references {
                        velocities.iter().for_each(|&r| stage[r] = 0.0);
                    }
                }
                c.solver_mut().set_state_reference(&horizon_ref)?;
            }
            if let Some(a) = c.adapter_mut() {
                if let (_, Some(w)) = a.poll()? {
                    let w = w.to_vec();
                    c.solver_mut().dynamics_mut().set_weights(&w)?;
                }
            }
            metampc_dynamics::Dynamics::eval(c.solver_mut().dynamics_mut(), x, u_rec, &mut xdot)?;
            log.model_acceleration.push(velocities.iter().map(|&r| xdot[r]).collect());
            log.measured_acceleration.push(velocities.iter().map(|&r| (x_next[r] - x[r]) / dt).collect());
            let report = c.solver_mut().step(x, &mut u)?;
            if !report.status.is_solved() {
                log.fallback_steps.push(k);
            }
            log.inputs.push(u.clone());
            if let Some(a) = c.adapter_mut() {
                if let Some(r) = a.observe(x, u_rec)?.update {
                    log.updates.push((k, crate::closed_loop::outcome_name(r.outcome).to_string()));
                }
            }
            plant.reset(x)?;
            plant.step(u_rec)?;
            log.plant_next.push(plant.state().to_vec());
        }
        carried = Some(c.solver().dynamics().mlp().params().to_vec());
        if config.carry_weights == CarryWeights::Full {
            carried_controller = Some(c);
        }
        out.push(log);
    }
    Ok(out)
}

/// `<dir>/<system>-<controller>-seed<seed>.mcap` with spaces and brackets removed.
pub fn recording_path(dir: &Path, system: &str, controller: &str, seed: u64) -> PathBuf {
    let clean: String =
        controller.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' }).collect();
    dir.join(format!("{system}-{}-seed{seed}.mcap", clean.trim_matches('-').replace("--", "-")))
}

#[cfg(test)]
mod tests {
    use super::{StabilizeTime, held_to_the_end, median, summarize};
    use crate::closed_loop::EpisodeLog;
    use crate::systems::CartPoleRobot;

    #[test]
    fn the_authors_time_to_stabilize_is_one_period_before_ours() {
        // State norms 0.3, 0.1, 0.04 (x_2 is the first below 0.05), 0.02.
        let states: Vec<Vec<f64>> = [0.3, 0.1, 0.04, 0.02].iter().map(|&v| vec![v, 0.0, 0.0, 0.0]).collect();
        let log = EpisodeLog {
            control_period: 0.02,
            references: vec![vec![0.0; 4]; 4],
            inputs: vec![vec![0.0]; 3],
            states,
            solved_steps: 3,
            fallback_steps: 0,
            fallback_reasons: Default::default(),
            structured_failures: Default::default(),
            nominal_steps: 0,
            degradations: 0,
            adaptation: None,
            mean_update_us: 0.0,
            ended_early: None,
            mean_step_us: 0.0,
            max_step_us: 0.0,
        };
        let errors: Vec<f64> = log.states.iter().map(|x| x[0]).collect();
        let mut config = crate::paper::PaperConfig::default().cartpole;
        let at = |config: &super::RobotExperimentConfig| {
            summarize(&CartPoleRobot, config, 1, &log, &errors).stabilized_at.unwrap()
        };
        assert!((at(&config) - 0.04).abs() < 1e-15, "x_2 at 2 dt");
        config.stabilize_time = StabilizeTime::Authors;
        // The authors': the first i with |x_{i+1}| < 0.05 is i = 1, reported as 1 dt.
        assert!((at(&config) - 0.02).abs() < 1e-15);
        // A run that starts below the threshold: ours at 0, theirs from x_1 on.
        let low = vec![0.01; 4];
        assert_eq!(summarize(&CartPoleRobot, &config, 1, &log, &low).stabilized_at, Some(0.0));
    }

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
