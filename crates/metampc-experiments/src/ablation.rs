//! The ablation study: each protocol choice of the reproduction changed alone from the default,
//! on the robot experiments it can affect, with the metrics that cannot hide a crash (mean,
//! median, crashes, the error in the first second and after it; success and time for the
//! cart-pole).
//!
//! A [`Factor`] is a named edit of the [`PaperConfig`] and the experiments it touches; the
//! default row runs every robot experiment, and each other row only those its factor changes,
//! so that a row differs from the default in that one factor. The meta-learned initializations
//! come from the cache as in [`paper::run`] (a factor that changes the data or MAML settings
//! trains its own once). The result does not depend on the number of threads.

use std::path::Path;
use std::time::Instant;

use metampc_adapt::{LabelPairing, UpdateSchedule, Variant};
use metampc_mpc::{InitialPlan, WarmStart};
use metampc_nn::TaskSplit;
use serde::Serialize;

use crate::dataset::CollectionMpc;
use crate::error::Result;
use crate::paper::{self, PaperConfig, TrackingInit};
use crate::progress::Progress;
use crate::robots::{self, CarryWeights, ControllerResult, RobotExperimentResult, StabilizeTime, TrialProtocol};
use crate::stats::MeanStd;
use crate::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};

/// A robot experiment of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Experiment {
    /// Experiment 2.
    Cartpole,
    /// Experiment 3.
    QuadrotorStabilization,
    /// Experiment 4.
    QuadrotorTracking,
}

impl Experiment {
    /// All three, in the paper's order.
    pub const ALL: [Experiment; 3] =
        [Experiment::Cartpole, Experiment::QuadrotorStabilization, Experiment::QuadrotorTracking];
    /// The two quadrotor experiments.
    pub const QUADROTOR: [Experiment; 2] = [Experiment::QuadrotorStabilization, Experiment::QuadrotorTracking];
    /// Its name in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Cartpole => "cartpole",
            Experiment::QuadrotorStabilization => "quadrotor_stabilization",
            Experiment::QuadrotorTracking => "quadrotor_tracking",
        }
    }
}

/// One factor of the study: a change of the default configuration.
#[derive(Clone, Debug)]
pub struct Factor {
    /// Short name (a row of the table).
    pub name: &'static str,
    /// What it changes, in words.
    pub description: &'static str,
    /// The experiments it can affect.
    pub experiments: Vec<Experiment>,
    /// The change.
    pub apply: fn(&mut PaperConfig),
}

/// The default row and every factor, each one change from the default.
pub fn factors() -> Vec<Factor> {
    let all = Experiment::ALL.to_vec();
    let quad = Experiment::QUADROTOR.to_vec();
    vec![
        Factor { name: "default", description: "the defaults of PaperConfig", experiments: all.clone(), apply: |_| {} },
        Factor {
            name: "warm start: keep",
            description: "keep the previous plan between steps instead of shifting it (acados)",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.mpc.warm_start = WarmStart::Keep),
        },
        Factor {
            name: "initial plan: rollout",
            description: "start each episode from a rollout of the controller's model (the first reproduction)",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.mpc.initial_plan = InitialPlan::Rollout),
        },
        Factor {
            name: "no nominal fallback",
            description: "a learned controller whose step fails keeps falling back on its plan",
            // Only the cart-pole MLP's diverging runs fall back (docs/decisions.md).
            experiments: vec![Experiment::Cartpole],
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.nominal_fallback = false),
        },
        Factor {
            name: "stage costs x dt",
            description: "every stage cost times dt, the terminal cost times 1 (acados' cost_scaling)",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.scale_stage_costs = true),
        },
        Factor {
            name: "updates on the period grid",
            description: "updates at multiples of T_update only (the authors' first at 1.0 s)",
            experiments: quad.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.adaptation.aligned_to_period = true),
        },
        Factor {
            name: "update period 0.2 s",
            description: "quadrotor updates every 0.2 s (the paper's T_update) instead of 0.5 s (the authors' code)",
            experiments: quad.clone(),
            apply: |c| {
                for r in [&mut c.quadrotor_stabilization, &mut c.quadrotor_tracking] {
                    r.adaptation.schedule = UpdateSchedule::Period(0.2);
                }
            },
        },
        Factor {
            name: "updates every step",
            description: "an update at every control step instead of every T_update",
            // Every-step updates cost 2-3 ms a step: the stabilization alone keeps the study
            // within 10 minutes.
            experiments: vec![Experiment::QuadrotorStabilization],
            apply: |c| {
                c.robot_experiments_mut().into_iter().for_each(|r| r.adaptation.schedule = UpdateSchedule::EveryStep)
            },
        },
        Factor {
            name: "every step, best iterate",
            description: "updates at every step that keep their lowest-loss iterate",
            experiments: vec![Experiment::QuadrotorStabilization],
            apply: |c| {
                for r in c.robot_experiments_mut() {
                    r.adaptation.schedule = UpdateSchedule::EveryStep;
                    r.adaptation.keep_best_iterate = true;
                }
            },
        },
        Factor {
            name: "labels paired with x_{k+1}",
            description: "online samples pair a step's label with the measured successor state (the authors' code)",
            experiments: all.clone(),
            apply: |c| {
                c.robot_experiments_mut().into_iter().for_each(|r| r.adaptation.label_pairing = LabelPairing::PostStep)
            },
        },
        Factor {
            name: "physics 50 Hz",
            description: "one physics step per control step (the authors' PyBullet) instead of five",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.physics_substeps = 1),
        },
        Factor {
            name: "g = 9.8",
            description: "gravity of the plants and nominal models 9.8 m/s^2 (the authors' PyBullet) instead of 9.81",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.gravity = 9.8),
        },
        Factor {
            name: "cart-pole data: full 10 s",
            description: "cart-pole meta-data episodes run their full 10 s instead of ending at |th| > pi/2",
            experiments: vec![Experiment::Cartpole],
            apply: |c| c.cartpole_data.end_beyond = None,
        },
        Factor {
            name: "authors' tracking protocol",
            description: "tracking trials from the stabilization distribution, zero velocity and input references",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| c.quadrotor_tracking.protocol = TrialProtocol::authors_tracking(),
        },
        Factor {
            name: "own tracking init",
            description: "the tracking MetaMLP from its own meta-init (200 tasks flown to 4 targets)",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| c.tracking_init = TrackingInit::Own,
        },
        Factor {
            name: "own init: 15-s episodes",
            description: "the own tracking init (row above) with its data episodes 15 s long, as the authors' \
                          (DataCollection_Meta.py, T = 15.0), instead of 10 s",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| {
                c.tracking_init = TrackingInit::Own;
                c.quadrotor_tracking_data.duration = 15.0;
            },
        },
        Factor {
            name: "own init: authors' data MPC",
            description: "the own tracking init with its data collected by the authors' MPC and plant (stage \
                          costs x dt, keep, zero input reference, acados' first iterate, 50 Hz physics, g = 9.8)",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| {
                c.tracking_init = TrackingInit::Own;
                c.quadrotor_tracking_data.mpc = CollectionMpc::of(&PaperConfig::authors().quadrotor_tracking);
            },
        },
        Factor {
            name: "own init: MAML as stabilization",
            description: "the own tracking init meta-trained with the stabilization init's MAML settings \
                          (inner lr 5e-3, outer 5e-4) instead of the authors' tracking ones (1e-3, 1e-4)",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| {
                c.tracking_init = TrackingInit::Own;
                c.quadrotor_tracking_meta.inner_lr = c.quadrotor_meta.inner_lr;
                c.quadrotor_tracking_meta.outer_lr = c.quadrotor_meta.outer_lr;
            },
        },
        Factor {
            name: "own init: 3 episodes per task",
            description: "the own tracking init on 3 data episodes per task of the grid instead of 1 (three times \
                          the samples)",
            experiments: vec![Experiment::QuadrotorTracking],
            apply: |c| {
                c.tracking_init = TrackingInit::Own;
                c.quadrotor_tracking_data.episodes_per_task = 3;
            },
        },
        Factor {
            name: "carry weights",
            description: "each learned controller's trials in sequence, each from the weights and Adam state the \
                          previous one ended with",
            experiments: all.clone(),
            apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.carry_weights = CarryWeights::Full),
        },
        Factor {
            name: "carry until first update",
            description: "the MPC runs the previous trial's final weights until the trial's first update brings its \
                          own network (the authors' code as it most likely ran)",
            experiments: all.clone(),
            apply: |c| {
                c.robot_experiments_mut().into_iter().for_each(|r| r.carry_weights = CarryWeights::UntilFirstUpdate)
            },
        },
        Factor {
            name: "first iterate: x_start, u = 0",
            description: "each episode's first plan at acados' x_start (cart-pole 0, quadrotor z = 0.75) with zero \
                          inputs, instead of the measured state held",
            experiments: all.clone(),
            apply: |c| {
                for r in c.robot_experiments_mut() {
                    r.mpc.initial_plan = InitialPlan::Guess;
                }
                for r in [&mut c.quadrotor_stabilization, &mut c.quadrotor_tracking] {
                    r.initial_iterate = Some(vec![0.0, 0.0, 0.75, 0.0, 0.0, 0.0]);
                }
            },
        },
        Factor {
            name: "zero input reference",
            description: "the quadrotor's input reference 0 (the authors') instead of the hover thrust",
            experiments: quad.clone(),
            apply: |c| {
                for r in [&mut c.quadrotor_stabilization, &mut c.quadrotor_tracking] {
                    r.protocol.input_reference = Some(vec![0.0; 2]);
                }
            },
        },
        Factor {
            name: "data by the experiments' MPC",
            description: "the meta-training data collected with the experiments' MPC and plant settings (no change \
                          in the default preset, where both are metampc's; the authors' preset has it on)",
            experiments: all.clone(),
            apply: |c| {
                c.cartpole_data.mpc = CollectionMpc::of(&c.cartpole);
                c.quadrotor_data.mpc = CollectionMpc::of(&c.quadrotor_stabilization);
                c.quadrotor_tracking_data.mpc = CollectionMpc::of(&c.quadrotor_tracking);
            },
        },
        Factor {
            name: "authors' time to stabilize",
            description: "the cart-pole's time read as the authors do: the first i with |x_{i+1}| < 0.05, as i dt",
            experiments: vec![Experiment::Cartpole],
            apply: |c| c.cartpole.stabilize_time = StabilizeTime::Authors,
        },
        Factor {
            name: "meta-training on windows",
            description: "quadrotor MAML support: K consecutive samples of one episode, query: the K after them \
                          (how online updates are used), instead of a random split of the task's pool",
            experiments: quad.clone(),
            apply: |c| {
                let control_rate = metampc_sim::PlantSettings::default().control_rate;
                let episode_len = (c.quadrotor_data.duration * control_rate).round() as usize;
                c.quadrotor_meta.split = TaskSplit::Consecutive { episode_len };
            },
        },
        Factor {
            name: "f32 networks",
            description: "every network meta-trained, fine-tuned and evaluated in f32 (the MPC stays f64)",
            experiments: all.clone(),
            apply: |c| *c = c.clone().with_network_dtype(metampc_core::Dtype::Float32),
        },
        Factor {
            name: "seeds 1-20",
            description: "quadrotor trials on seeds 1-20 (the first reproduction's) instead of the authors' 31-50",
            experiments: quad,
            apply: |c| {
                c.quadrotor_stabilization.first_seed = 1;
                c.quadrotor_tracking.first_seed = 1;
            },
        },
    ]
}

/// The rows that run the robot experiments on another plant backend: `"plant: PyBullet"`, the
/// authors' simulator, which only the Python module registers (it is not in [`factors`], so
/// that the study runs without Python; `metampc.run_ablations` runs it by name).
pub fn simulator_factors() -> Vec<Factor> {
    vec![Factor {
        name: "plant: PyBullet",
        description: "the trials on PyBullet with our URDFs (same rate and gravity) instead of rapier",
        experiments: Experiment::ALL.to_vec(),
        apply: |c| c.robot_experiments_mut().into_iter().for_each(|r| r.plant = "pybullet".into()),
    }]
}

/// One controller in one row.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// The controller.
    pub controller: String,
    /// Mean error over trials (x-z error for the quadrotor, the state norm for the cart-pole).
    pub mean: f64,
    /// Median over trials.
    pub median: f64,
    /// Crashed trials.
    pub crashes: usize,
    /// The error in the first second.
    pub early: MeanStd,
    /// The error after it.
    pub late: MeanStd,
    /// Cart-pole: successful trials over trials.
    pub success_rate: f64,
    /// Cart-pole: time to stabilize over the successful trials.
    pub time_to_stabilize: MeanStd,
    /// Steps that fell back, over all trials.
    pub fallback_steps: usize,
    /// Updates accepted over updates finished, over all trials (none without updates).
    pub acceptance: Option<f64>,
}

impl Cell {
    fn of(c: &ControllerResult) -> Self {
        Self {
            controller: c.controller.clone(),
            mean: c.mean_position_error.mean,
            median: c.median_position_error,
            crashes: c.crashes,
            early: c.early_error,
            late: c.late_error,
            success_rate: c.success_rate,
            time_to_stabilize: c.time_to_stabilize,
            fallback_steps: c.trials.iter().map(|t| t.fallback_steps).sum(),
            acceptance: c.acceptance,
        }
    }
}

/// One factor on one experiment.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The factor.
    pub factor: String,
    /// The experiment.
    pub experiment: Experiment,
    /// Nominal, MLP and MetaMLP, in that order.
    pub cells: Vec<Cell>,
}

/// The study.
#[derive(Clone, Debug, Serialize)]
pub struct AblationResults {
    /// Every row, factor by factor.
    pub rows: Vec<Row>,
    /// What each factor changes.
    pub factors: Vec<(String, String)>,
    /// Wall time (s).
    pub seconds: f64,
}

/// Runs `factors` from `base` (each row: `base` with one factor applied), with initializations
/// from `cache_dir`; each finished row is reported to `progress`.
pub fn run(
    base: &PaperConfig,
    factors: &[Factor],
    cache_dir: &Path,
    progress: &dyn Progress,
) -> Result<AblationResults> {
    let started = Instant::now();
    let mut rows = Vec::new();
    for (i, factor) in factors.iter().enumerate() {
        let mut config = base.clone();
        for r in config.robot_experiments_mut() {
            r.controllers = robots::ControllerChoice::paper();
        }
        (factor.apply)(&mut config);
        for &experiment in &factor.experiments {
            let result = run_experiment(&config, experiment, cache_dir, progress)?;
            rows.push(Row {
                factor: factor.name.into(),
                experiment,
                cells: result.controllers.iter().map(Cell::of).collect(),
            });
        }
        progress.update("ablation factors", i as u64 + 1, factors.len() as u64, &[]);
        progress.message(&format!("ablation: {} done ({:.0} s)", factor.name, started.elapsed().as_secs_f64()));
    }
    let factors = factors.iter().map(|f| (f.name.to_string(), f.description.to_string())).collect();
    Ok(AblationResults { rows, factors, seconds: started.elapsed().as_secs_f64() })
}

fn run_experiment(
    config: &PaperConfig,
    experiment: Experiment,
    cache_dir: &Path,
    progress: &dyn Progress,
) -> Result<RobotExperimentResult> {
    match experiment {
        Experiment::Cartpole => {
            let (init, _) = paper::cartpole_init(config, cache_dir, progress)?;
            robots::run(&CartPoleRobot, &config.cartpole, &init, progress)
        }
        Experiment::QuadrotorStabilization => {
            let (init, _) = paper::quadrotor_init(config, cache_dir, progress)?;
            robots::run(
                &QuadrotorRobot { task: QuadrotorTask::Stabilize },
                &config.quadrotor_stabilization,
                &init,
                progress,
            )
        }
        Experiment::QuadrotorTracking => {
            let (init, _) = match config.tracking_init {
                TrackingInit::Stabilization => paper::quadrotor_init(config, cache_dir, progress)?,
                TrackingInit::Own => paper::quadrotor_tracking_init(config, cache_dir, progress)?,
            };
            robots::run(&QuadrotorRobot { task: QuadrotorTask::Track }, &config.quadrotor_tracking, &init, progress)
        }
    }
}

/// The study as text: per experiment, a row per factor with nominal / MLP / MetaMLP.
pub fn table(r: &AblationResults) -> String {
    let mut s = String::new();
    for experiment in Experiment::ALL {
        let rows: Vec<&Row> = r.rows.iter().filter(|row| row.experiment == experiment).collect();
        if rows.is_empty() {
            continue;
        }
        s.push_str(&format!("\n{}\n", experiment.name()));
        let cartpole = experiment == Experiment::Cartpole;
        let header = if cartpole {
            "success, time to stabilize (s), fallback steps"
        } else {
            "mean / median x-z error (m), crashes, error in the first 1 s / after"
        };
        s.push_str(&format!("   {:<28} {}\n", "factor", header));
        for row in rows {
            let cells: Vec<String> = row
                .cells
                .iter()
                .filter(|c| Variant::ALL.iter().any(|v| v.name() == c.controller))
                .map(|c| {
                    if cartpole {
                        format!(
                            "{:>4.0}% {:>5.2} f{}",
                            100.0 * c.success_rate,
                            c.time_to_stabilize.mean,
                            c.fallback_steps
                        )
                    } else {
                        format!("{:.4}/{:.4} c{} {:.3}/{:.4}", c.mean, c.median, c.crashes, c.early.mean, c.late.mean)
                    }
                })
                .collect();
            s.push_str(&format!("   {:<28} {}\n", row.factor, cells.join(" | ")));
        }
    }
    s.push_str("\n(columns: nominal | MLP | MetaMLP; a crashed trial's error is held at its last value)\n");
    s
}
