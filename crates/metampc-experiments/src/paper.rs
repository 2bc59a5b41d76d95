//! The whole study: data collection and meta-training (cached) for the three systems, the four
//! experiments, the paper's claims checked, and one table beside the paper's numbers.

use std::path::{Path, PathBuf};
use std::time::Instant;

use metampc_adapt::{AdapterConfig, LabelPairing, UpdateSchedule, Variant};
use metampc_dynamics::QuadrotorParams;
use metampc_mpc::{InitialPlan, RtiSettings, WarmStart};
use metampc_nn::{AdamConfig, Mlp, TaskSplit};
use metampc_sim::tasks::{TaskSampling, cartpole_tasks, quadrotor_tasks};
use serde::{Deserialize, Serialize};

use crate::dataset::{
    CollectionConfig, CollectionMpc, CollectionTask, Dataset, StateLimit, VanDerPolCollection, cached_dataset,
    collect_robot, collect_robot_tasks, collect_van_der_pol_interruptible,
};
use crate::error::Result;
use crate::metatrain::{MetaTrainingConfig, MetaTrainingOutcome, meta_train};
use crate::progress::Progress;
use crate::report::{MeanStd, paper};
use crate::robots::{
    self, CarryWeights, ControllerChoice, ControllerResult, RobotExperimentConfig, RobotExperimentResult,
    StabilizeTime, TrialProtocol,
};
use crate::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use crate::vanderpol::{self, VanDerPolConfig, VanDerPolResult};

/// Every setting of the study; [`PaperConfig::default`] is docs/protocol.md (experiments).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperConfig {
    /// Van der Pol data.
    pub vdp_data: VanDerPolCollection,
    /// Van der Pol meta-training.
    pub vdp_meta: MetaTrainingConfig,
    /// Van der Pol experiment.
    pub vdp: VanDerPolConfig,
    /// Cart-pole data (per task of the grid).
    pub cartpole_data: CollectionConfig,
    /// Cart-pole meta-training.
    pub cartpole_meta: MetaTrainingConfig,
    /// Cart-pole experiment.
    pub cartpole: RobotExperimentConfig,
    /// Quadrotor data (per task of the grid; stabilization episodes).
    pub quadrotor_data: CollectionConfig,
    /// Quadrotor meta-training (one initialization for both quadrotor tasks).
    pub quadrotor_meta: MetaTrainingConfig,
    /// Quadrotor stabilization experiment.
    pub quadrotor_stabilization: RobotExperimentConfig,
    /// Quadrotor circle-tracking experiment.
    pub quadrotor_tracking: RobotExperimentConfig,
    /// Which initialization the tracking MetaMLP starts from.
    #[serde(default)]
    pub tracking_init: TrackingInit,
    /// Tracking data, for [`TrackingInit::Own`] (per task of [`tracking_tasks`]).
    pub quadrotor_tracking_data: CollectionConfig,
    /// Tracking meta-training, for [`TrackingInit::Own`].
    pub quadrotor_tracking_meta: MetaTrainingConfig,
}

/// The initialization of the tracking experiment's MetaMLP.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingInit {
    /// The stabilization one (trained on hover episodes).
    #[default]
    Stabilization,
    /// Its own, as the authors': meta-trained on episodes that fly to four targets.
    Own,
}

/// The authors' tracking tasks: the nominal quadrotor with mass ratios `linspace(0.75, 2, 10)`
/// and inertia ratios `linspace(0.75, 2, 5)`, each flown to the targets `(x, z)` = (1, 1),
/// (0, 1.5), (-1, 1) and (0, 0.5): 200 tasks.
pub fn tracking_tasks() -> Vec<CollectionTask<QuadrotorParams>> {
    let linspace = |n: usize| (0..n).map(move |i| 0.75 + 1.25 * i as f64 / (n - 1) as f64);
    let nominal = QuadrotorParams::nominal();
    let targets = [[1.0, 1.0], [0.0, 1.5], [-1.0, 1.0], [0.0, 0.5]];
    linspace(10)
        .flat_map(|r1| linspace(5).map(move |r2| nominal.scaled(r1, r2)))
        .flat_map(|params| {
            targets.map(|[x, z]| CollectionTask { params, target: Some(vec![x, 0.0, z, 0.0, 0.0, 0.0]) })
        })
        .collect()
}

fn robot_config(trials: usize, first_seed: u64, duration: f64, adaptation: AdapterConfig) -> RobotExperimentConfig {
    RobotExperimentConfig {
        trials,
        first_seed,
        duration,
        controllers: ControllerChoice::paper(),
        adaptation,
        noise_std: Vec::new(),
        success_norm: 0.05,
        settle_threshold: 0.05,
        record_dir: None,
        mpc: RtiSettings::default(),
        nominal_fallback: true,
        protocol: TrialProtocol::default(),
        scale_stage_costs: false,
        physics_substeps: 5,
        gravity: metampc_dynamics::GRAVITY,
        plant: crate::plants::BUILT_IN.into(),
        initial_iterate: None,
        carry_weights: CarryWeights::Off,
        stabilize_time: StabilizeTime::FirstState,
        keep_trajectories: false,
    }
}

impl Default for PaperConfig {
    fn default() -> Self {
        // Fine-tuning: E = 20 Adam steps (lr 1e-3) on the newest K samples every T_update, from a
        // buffer of max(10 K, 200) samples.
        let cart_adapt = AdapterConfig {
            schedule: UpdateSchedule::Period(0.2),
            epochs: 20,
            batch_size: 20,
            buffer_capacity: 200,
            optimizer: AdamConfig::with_lr(1e-3),
            ..AdapterConfig::default()
        };
        let quad_adapt =
            AdapterConfig { schedule: UpdateSchedule::Period(0.5), batch_size: 32, buffer_capacity: 320, ..cart_adapt };
        Self {
            vdp_data: VanDerPolCollection::default(),
            vdp_meta: MetaTrainingConfig {
                layer_sizes: vec![2, 64, 64, 1],
                inner_lr: 1e-2,
                outer_lr: 1e-3,
                iterations: 20_000,
                k: 50,
                tasks_per_batch: 0,
                inner_steps: 1,
                second_order: true,
                seed: 0,
                split: TaskSplit::Random,
            },
            vdp: VanDerPolConfig::default(),
            // Episodes end once the pole is beyond pi/2, as the authors' (fallen-pole samples
            // filled up to 64 % of the tasks near the true plant; docs/decisions.md).
            cartpole_data: CollectionConfig {
                episodes_per_task: 5,
                duration: 10.0,
                seed: 0,
                noise_std: Vec::new(),
                end_beyond: Some(StateLimit::fallen_pole()),
                mpc: CollectionMpc::default(),
            },
            cartpole_meta: MetaTrainingConfig {
                layer_sizes: vec![5, 64, 64, 64, 2],
                inner_lr: 1e-3,
                outer_lr: 1e-4,
                iterations: 10_000,
                k: 20,
                tasks_per_batch: 0,
                inner_steps: 1,
                second_order: true,
                seed: 0,
                split: TaskSplit::Random,
            },
            cartpole: robot_config(100, 1, 10.0, cart_adapt),
            quadrotor_data: CollectionConfig {
                episodes_per_task: 3,
                duration: 10.0,
                seed: 0,
                noise_std: Vec::new(),
                end_beyond: None,
                mpc: CollectionMpc::default(),
            },
            // The paper gives no meta-training settings for the quadrotor: these are the authors'
            // code's (Quadrotor_2D_Stabilization/MetaLearning), with the paper's network.
            quadrotor_meta: MetaTrainingConfig {
                layer_sizes: vec![8, 64, 64, 64, 3],
                inner_lr: 5e-3,
                outer_lr: 5e-4,
                iterations: 30_000,
                k: 32,
                tasks_per_batch: 10,
                inner_steps: 1,
                second_order: true,
                seed: 0,
                split: TaskSplit::Random,
            },
            // The authors' trial seeds: cart-pole 1-100, quadrotor 31-50 (docs/protocol.md).
            quadrotor_stabilization: robot_config(20, 31, 10.0, quad_adapt),
            quadrotor_tracking: robot_config(20, 31, 15.0, quad_adapt),
            tracking_init: TrackingInit::Stabilization,
            quadrotor_tracking_data: CollectionConfig {
                episodes_per_task: 1,
                duration: 10.0,
                seed: 0,
                noise_std: Vec::new(),
                end_beyond: None,
                mpc: CollectionMpc::default(),
            },
            // The authors' tracking meta-training (Quadrotor_2D_Tracking/MetaLearning).
            quadrotor_tracking_meta: MetaTrainingConfig {
                layer_sizes: vec![8, 64, 64, 64, 3],
                inner_lr: 1e-3,
                outer_lr: 1e-4,
                iterations: 30_000,
                k: 32,
                tasks_per_batch: 10,
                inner_steps: 1,
                second_order: true,
                seed: 0,
                split: TaskSplit::Random,
            },
        }
    }
}

/// The names [`PaperConfig::preset`] knows.
pub const PRESETS: [&str; 3] = ["default", "authors", "authors_as_run"];

impl PaperConfig {
    /// The authors' MPC and protocol, every choice of their code together (docs/protocol.md,
    /// "The authors' preset"):
    /// - stage costs x dt (acados' `cost_scaling`), the previous iterate kept between steps,
    ///   and each episode's first iterate at acados' `x_start` with `u = 0` (zeros for the
    ///   cart-pole, `[0, 0, 0.75, 0, 0, 0]` for the quadrotor);
    /// - one physics step per control step (PyBullet at 50 Hz), g = 9.8;
    /// - online labels paired with `x_{k+1}`; the quadrotor's updates on the 0.5-s grid (the
    ///   first at 1.0 s);
    /// - their input references (zero); their tracking protocol and their own tracking
    ///   initialization, meta-trained on 15-s episodes;
    /// - their time to stabilize ([`StabilizeTime::Authors`]);
    /// - the data for meta-training collected by the same MPC and plant as the experiments.
    ///
    /// Trials start fresh, as the paper describes; [`PaperConfig::authors_as_run`] carries the
    /// weights as their code most likely did.
    pub fn authors() -> Self {
        let mut c = Self::default();
        for r in c.robot_experiments_mut() {
            r.scale_stage_costs = true;
            r.mpc.warm_start = WarmStart::Keep;
            r.mpc.initial_plan = InitialPlan::Guess;
            r.physics_substeps = 1;
            r.gravity = 9.8;
            r.adaptation.label_pairing = LabelPairing::PostStep;
            r.stabilize_time = StabilizeTime::Authors;
        }
        c.cartpole.protocol.input_reference = Some(vec![0.0]);
        for r in [&mut c.quadrotor_stabilization, &mut c.quadrotor_tracking] {
            r.adaptation.aligned_to_period = true;
            r.initial_iterate = Some(vec![0.0, 0.0, 0.75, 0.0, 0.0, 0.0]);
            r.protocol.input_reference = Some(vec![0.0; 2]);
        }
        c.quadrotor_tracking.protocol = TrialProtocol::authors_tracking();
        c.tracking_init = TrackingInit::Own;
        c.quadrotor_tracking_data.duration = 15.0;
        c.cartpole_data.mpc = CollectionMpc::of(&c.cartpole);
        c.quadrotor_data.mpc = CollectionMpc::of(&c.quadrotor_stabilization);
        c.quadrotor_tracking_data.mpc = CollectionMpc::of(&c.quadrotor_tracking);
        c
    }

    /// [`PaperConfig::authors`] as their code most likely ran it: each learned controller's
    /// MPC starts a trial with the weights the previous trial ended with, until the trial's
    /// first update loads its own network ([`CarryWeights::UntilFirstUpdate`]).
    pub fn authors_as_run() -> Self {
        let mut c = Self::authors();
        c.robot_experiments_mut().into_iter().for_each(|r| r.carry_weights = CarryWeights::UntilFirstUpdate);
        c
    }

    /// The preset of `name`: `"default"`, `"authors"` or `"authors_as_run"` ([`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "default" => Ok(Self::default()),
            "authors" => Ok(Self::authors()),
            "authors_as_run" => Ok(Self::authors_as_run()),
            other => Err(crate::error::ExperimentError::from(metampc_core::InvalidSetting::new(
                "preset",
                format!("unknown preset {other:?}; known: {PRESETS:?}"),
            ))),
        }
    }

    /// The three robot experiments' settings: cart-pole, quadrotor stabilization, tracking.
    pub fn robot_experiments_mut(&mut self) -> [&mut RobotExperimentConfig; 3] {
        [&mut self.cartpole, &mut self.quadrotor_stabilization, &mut self.quadrotor_tracking]
    }
    /// Adds the every-step variants of the two adaptive controllers to the robot experiments.
    pub fn with_every_step(mut self) -> Self {
        for c in self.robot_experiments_mut() {
            for variant in [Variant::Mlp, Variant::MetaMlp] {
                c.controllers.push(ControllerChoice { variant, every_step: true });
            }
        }
        self
    }
    /// Records the first trial of every controller of every robot experiment into `dir`.
    pub fn with_recordings(mut self, dir: &Path) -> Self {
        for c in self.robot_experiments_mut() {
            c.record_dir = Some(dir.to_path_buf());
        }
        self
    }
}

/// How one meta-training went.
#[derive(Clone, Debug, Serialize)]
pub struct MetaSummary {
    /// Whether the data came from the cache.
    pub data_cached: bool,
    /// Samples in the dataset.
    pub samples: usize,
    /// Whether the weights came from the cache.
    pub weights_cached: bool,
    /// Where they are.
    pub path: PathBuf,
    /// Training time (0 if cached).
    pub seconds: f64,
    /// Final mean post-adaptation query loss (NaN if cached).
    pub final_meta_loss: f64,
}

impl MetaSummary {
    fn new(samples: usize, data_cached: bool, m: &MetaTrainingOutcome) -> Self {
        Self {
            data_cached,
            samples,
            weights_cached: m.cached,
            path: m.path.clone(),
            seconds: m.seconds,
            final_meta_loss: m.final_meta_loss,
        }
    }
}

/// One of the paper's claims, checked.
#[derive(Clone, Debug, Serialize)]
pub struct Claim {
    /// What is claimed.
    pub claim: String,
    /// Whether our run shows it.
    pub holds: bool,
    /// The numbers behind it.
    pub detail: String,
}

/// Everything the study produced.
#[derive(Clone, Debug, Serialize)]
pub struct PaperResults {
    /// Settings used.
    pub config: PaperConfig,
    /// Meta-training of each system.
    pub meta: Vec<(String, MetaSummary)>,
    /// Experiment 1.
    pub vanderpol: VanDerPolResult,
    /// Experiment 2.
    pub cartpole: RobotExperimentResult,
    /// Experiment 3.
    pub quadrotor_stabilization: RobotExperimentResult,
    /// Experiment 4.
    pub quadrotor_tracking: RobotExperimentResult,
    /// The paper's claims.
    pub claims: Vec<Claim>,
    /// Wall time per phase (s).
    pub timings: Vec<(String, f64)>,
    /// Total wall time (s).
    pub total_seconds: f64,
}

/// The meta-learned initializations of the three systems, trained or loaded from the cache.
pub struct MetaInits {
    /// Van der Pol.
    pub vanderpol: Mlp,
    /// Cart-pole.
    pub cartpole: Mlp,
    /// Quadrotor.
    pub quadrotor: Mlp,
    /// The tracking experiment's own, with [`TrackingInit::Own`].
    pub quadrotor_tracking: Option<Mlp>,
    /// How each was obtained.
    pub summaries: Vec<(String, MetaSummary)>,
    /// Wall time per phase.
    pub timings: Vec<(String, f64)>,
}

/// The Van der Pol meta-learned initialization (data and weights cached in `cache_dir`).
pub fn vanderpol_init(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<(Mlp, MetaSummary)> {
    let (data, cached) =
        cached_dataset("vanderpol", &serde_json::to_string(&config.vdp_data)?, cache_dir, progress, || {
            collect_van_der_pol_interruptible(&config.vdp_data, progress.interrupt())
        })?;
    let m = meta_train("vanderpol", &data, &config.vdp_meta, cache_dir, progress)?;
    let summary = MetaSummary::new(data.total_samples(), cached, &m);
    Ok((m.mlp, summary))
}

/// A robot's meta-learned initialization under `name`: the dataset cached under `key` (made
/// by `collect` when missing, its config set to `key`), then MAML with `meta` (cached too).
fn robot_init(
    name: &str,
    key: &str,
    meta: &MetaTrainingConfig,
    cache_dir: &Path,
    progress: &dyn Progress,
    collect: impl FnOnce() -> Result<Dataset>,
) -> Result<(Mlp, MetaSummary)> {
    let (data, cached) = cached_dataset(name, key, cache_dir, progress, || {
        let mut d = collect()?;
        d.config = key.to_string();
        Ok(d)
    })?;
    let m = meta_train(name, &data, meta, cache_dir, progress)?;
    let summary = MetaSummary::new(data.total_samples(), cached, &m);
    Ok((m.mlp, summary))
}

/// The cart-pole meta-learned initialization (data and weights cached in `cache_dir`).
pub fn cartpole_init(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<(Mlp, MetaSummary)> {
    let tasks = cartpole_tasks(TaskSampling::Grid);
    let key = format!("{}|{:?}", serde_json::to_string(&config.cartpole_data)?, tasks);
    robot_init("cartpole", &key, &config.cartpole_meta, cache_dir, progress, || {
        collect_robot(&CartPoleRobot, &tasks, &config.cartpole_data, progress)
    })
}

/// The quadrotor meta-learned initialization, used by both quadrotor tasks (data from
/// stabilization episodes; data and weights cached in `cache_dir`).
pub fn quadrotor_init(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<(Mlp, MetaSummary)> {
    let tasks = quadrotor_tasks(TaskSampling::Grid);
    let key = format!("{}|{:?}", serde_json::to_string(&config.quadrotor_data)?, tasks);
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    robot_init("quadrotor", &key, &config.quadrotor_meta, cache_dir, progress, || {
        collect_robot(&robot, &tasks, &config.quadrotor_data, progress)
    })
}

/// The tracking experiment's own meta-learned initialization ([`TrackingInit::Own`]): data of
/// the nominal MPC flying each of [`tracking_tasks`] from the stabilization distribution, and
/// MAML with [`PaperConfig::quadrotor_tracking_meta`] (both cached in `cache_dir`).
pub fn quadrotor_tracking_init(
    config: &PaperConfig,
    cache_dir: &Path,
    progress: &dyn Progress,
) -> Result<(Mlp, MetaSummary)> {
    let tasks = tracking_tasks();
    let key = format!("{}|{}", serde_json::to_string(&config.quadrotor_tracking_data)?, serde_json::to_string(&tasks)?);
    let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
    robot_init("quadrotor_tracking", &key, &config.quadrotor_tracking_meta, cache_dir, progress, || {
        collect_robot_tasks(&robot, &tasks, &config.quadrotor_tracking_data, progress)
    })
}

/// Collects the data and meta-trains the three systems (each step cached in `cache_dir`).
///
/// The systems are independent, so they are trained side by side: one system's meta-batches
/// (ten tasks or so, then a sequential outer step) leave gaps on the cores that another's fill.
/// Each result is the same as alone, because no computation depends on which thread runs it.
/// `timings` holds each system's own wall time, then `meta-learned initializations` for the
/// whole (less than their sum).
pub fn meta_inits(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<MetaInits> {
    config.validate()?;
    type Timed = Result<((Mlp, MetaSummary), f64)>;
    let timed = |init: &(dyn Fn() -> Result<(Mlp, MetaSummary)> + Sync)| -> Timed {
        let clock = Instant::now();
        init().map(|r| (r, clock.elapsed().as_secs_f64()))
    };
    let clock = Instant::now();
    let ((vanderpol, cartpole), (quadrotor, tracking)) = rayon::join(
        || {
            rayon::join(
                || timed(&|| vanderpol_init(config, cache_dir, progress)),
                || timed(&|| cartpole_init(config, cache_dir, progress)),
            )
        },
        || {
            rayon::join(
                || timed(&|| quadrotor_init(config, cache_dir, progress)),
                || match config.tracking_init {
                    TrackingInit::Stabilization => None,
                    TrackingInit::Own => Some(timed(&|| quadrotor_tracking_init(config, cache_dir, progress))),
                },
            )
        },
    );
    let total = clock.elapsed().as_secs_f64();
    let mut timings = Vec::new();
    let mut summaries = Vec::new();
    let mut take = |name: &str, timing: &str, result: Timed| -> Result<Mlp> {
        let ((mlp, summary), seconds) = result?;
        summaries.push((name.to_string(), summary));
        timings.push((timing.to_string(), seconds));
        Ok(mlp)
    };
    let vanderpol = take("vanderpol", "vanderpol data + meta-training", vanderpol)?;
    let cartpole = take("cartpole", "cartpole data + meta-training", cartpole)?;
    let quadrotor = take("quadrotor", "quadrotor data + meta-training", quadrotor)?;
    let quadrotor_tracking = match tracking {
        Some(result) => Some(take("quadrotor_tracking", "quadrotor tracking data + meta-training", result)?),
        None => None,
    };
    timings.push(("meta-learned initializations".to_string(), total));
    progress.message(&format!("meta-learned initializations: {total:.1} s (the systems side by side)"));
    Ok(MetaInits { vanderpol, cartpole, quadrotor, quadrotor_tracking, summaries, timings })
}

/// Runs the whole study.
pub fn run(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<PaperResults> {
    let started = Instant::now();
    let inits = meta_inits(config, cache_dir, progress)?;
    let mut timings = inits.timings.clone();
    let phase = |name: &str, timings: &mut Vec<(String, f64)>, clock: Instant| {
        let s = clock.elapsed().as_secs_f64();
        progress.message(&format!("{name}: {s:.1} s"));
        timings.push((name.to_string(), s));
    };
    let clock = Instant::now();
    let vdp = vanderpol::run_interruptible(&config.vdp, &inits.vanderpol, progress.interrupt())?;
    phase("experiment 1 (Van der Pol)", &mut timings, clock);
    let clock = Instant::now();
    let cart = robots::run(&CartPoleRobot, &config.cartpole, &inits.cartpole, progress)?;
    phase("experiment 2 (cart-pole)", &mut timings, clock);
    let clock = Instant::now();
    let stab = robots::run(
        &QuadrotorRobot { task: QuadrotorTask::Stabilize },
        &config.quadrotor_stabilization,
        &inits.quadrotor,
        progress,
    )?;
    phase("experiment 3 (quadrotor stabilization)", &mut timings, clock);
    let clock = Instant::now();
    let track = robots::run(
        &QuadrotorRobot { task: QuadrotorTask::Track },
        &config.quadrotor_tracking,
        inits.quadrotor_tracking.as_ref().unwrap_or(&inits.quadrotor),
        progress,
    )?;
    phase("experiment 4 (quadrotor tracking)", &mut timings, clock);
    let claims = claims(&vdp, &cart, &stab, &track);
    Ok(PaperResults {
        config: config.clone(),
        meta: inits.summaries,
        vanderpol: vdp,
        cartpole: cart,
        quadrotor_stabilization: stab,
        quadrotor_tracking: track,
        claims,
        timings,
        total_seconds: started.elapsed().as_secs_f64(),
    })
}

/// The paper's three controllers (periodic updates) of one experiment, looked up by variant, or
/// the variants that are missing.
fn paper_controllers(r: &RobotExperimentResult) -> std::result::Result<[&ControllerResult; 3], String> {
    let find = |v: Variant| {
        r.controllers.iter().find(|c| c.controller == ControllerChoice { variant: v, every_step: false }.label())
    };
    match Variant::ALL.map(find) {
        [Some(n), Some(m), Some(mm)] => Ok([n, m, mm]),
        found => {
            let missing: Vec<&str> =
                Variant::ALL.iter().zip(found).filter(|(_, f)| f.is_none()).map(|(v, _)| v.name()).collect();
            Err(format!("not run: {}", missing.join(", ")))
        }
    }
}

/// A claim over the three controllers of `r`; a controller that was not run fails it.
fn claim_over(
    claims: &mut Vec<Claim>,
    claim: String,
    r: &RobotExperimentResult,
    check: impl Fn([&ControllerResult; 3]) -> (bool, String),
) {
    let (holds, detail) = match paper_controllers(r) {
        Ok(c) => check(c),
        Err(missing) => (false, missing),
    };
    claims.push(Claim { claim, holds, detail });
}

/// The paper's claims, checked on our results (docs/protocol.md). A claim about a controller
/// that was not run fails.
pub fn claims(
    vdp: &VanDerPolResult,
    cart: &RobotExperimentResult,
    stab: &RobotExperimentResult,
    track: &RobotExperimentResult,
) -> Vec<Claim> {
    let mut out = Vec::new();
    let rmse = |v: Variant| vdp.variants.iter().find(|r| r.variant == v).map(|r| r.rmse.mean);
    let (holds, detail) = match Variant::ALL.map(rmse) {
        [Some(n), Some(m), Some(mm)] => (mm < m && m < n, format!("{mm:.4} < {m:.4} < {n:.4}")),
        _ => (false, "not run: a Van der Pol model".into()),
    };
    out.push(Claim { claim: "Van der Pol RMSE: MetaMLP < MLP < nominal".into(), holds, detail });
    claim_over(&mut out, "cart-pole success: MetaMLP >= MLP > nominal".into(), cart, |[n, m, mm]| {
        (
            mm.success_rate >= m.success_rate && m.success_rate > n.success_rate,
            format!(
                "{:.0} % >= {:.0} % > {:.0} %",
                100.0 * mm.success_rate,
                100.0 * m.success_rate,
                100.0 * n.success_rate
            ),
        )
    });
    claim_over(&mut out, "cart-pole: MetaMLP stabilizes faster than MLP".into(), cart, |[_, m, mm]| {
        (
            mm.time_to_stabilize.mean < m.time_to_stabilize.mean,
            format!("{:.2} s < {:.2} s", mm.time_to_stabilize.mean, m.time_to_stabilize.mean),
        )
    });
    for (name, r) in [("stabilization", stab), ("tracking", track)] {
        let claim = format!("quadrotor {name}: mean x-z error MetaMLP < MLP < nominal");
        claim_over(&mut out, claim, r, |[n, m, mm]| {
            let e = |c: &ControllerResult| c.mean_position_error.mean;
            (e(mm) < e(m) && e(m) < e(n), format!("{:.4} < {:.4} < {:.4} m", e(mm), e(m), e(n)))
        });
    }
    let claim = "quadrotor stabilization: the nominal MPC keeps a steady-state z error (MetaMLP removes it)";
    claim_over(&mut out, claim.into(), stab, |[n, m, mm]| {
        (
            n.steady_z_error.mean > 5.0 * mm.steady_z_error.mean && n.steady_z_error.mean > 0.01,
            format!(
                "nominal {:.4} m vs MetaMLP {:.4} m (MLP {:.4} m) over the last 2 s",
                n.steady_z_error.mean, mm.steady_z_error.mean, m.steady_z_error.mean
            ),
        )
    });
    out
}

/// The table beside the paper's numbers.
pub fn table(r: &PaperResults) -> String {
    let mut s = String::new();
    let line = |s: &mut String, text: String| {
        s.push_str(&text);
        s.push('\n');
    };
    line(
        &mut s,
        "metampc reproduction of \"Fast Online Adaptive Neural MPC via Meta-Learning\" (paper in brackets)".into(),
    );
    line(&mut s, String::new());
    line(
        &mut s,
        format!(
            "1. Van der Pol prediction RMSE ({} trials x {} one-second segments)",
            r.config.vdp.trials,
            r.vanderpol.variants[0].segment_rmse.first().map_or(0, Vec::len)
        ),
    );
    for (i, v) in r.vanderpol.variants.iter().enumerate() {
        let (pm, ps) = paper::VDP_RMSE[i];
        line(&mut s, format!("   {:<24} {:<20} [{pm:.4} +- {ps:.4}]", v.variant, v.rmse.display(4)));
    }
    line(&mut s, String::new());
    line(
        &mut s,
        format!("2. Cart-pole stabilization ({} trials, {} s)", r.config.cartpole.trials, r.config.cartpole.duration),
    );
    line(
        &mut s,
        format!(
            "   {:<24} {:>8}  {:<20} {}",
            "controller", "success", "time to stabilize (s)", "[paper success, time]"
        ),
    );
    for c in &r.cartpole.controllers {
        let i = paper_index(&c.controller);
        let reference =
            i.map_or(String::new(), |i| format!("[{}, {}]", paper::CARTPOLE_SUCCESS[i], paper::CARTPOLE_TIME[i]));
        line(
            &mut s,
            format!(
                "   {:<24} {:>7.0}%  {:<20} {reference}{}",
                c.controller,
                100.0 * c.success_rate,
                c.time_to_stabilize.display(2),
                c.acceptance.map_or(String::new(), |a| format!("  (updates accepted: {:.0} %)", 100.0 * a))
            ),
        );
    }
    for (title, res, refs, settle) in [
        ("3. Quadrotor stabilization", &r.quadrotor_stabilization, paper::QUAD_STABILIZE, true),
        ("4. Quadrotor circle tracking", &r.quadrotor_tracking, paper::QUAD_TRACK, false),
    ] {
        line(&mut s, String::new());
        line(&mut s, format!("{title} ({} trials, {} s)", res.config.trials, res.config.duration));
        if settle {
            line(
                &mut s,
                format!(
                    "   {:<24} {:<18} {:<16} {:<18} {}",
                    "controller", "mean x-z err (m)", "settled (s)", "steady z err (m)", "[paper err, settling]"
                ),
            );
        } else {
            line(&mut s, format!("   {:<24} {:<18} {}", "controller", "mean x-z err (m)", "[paper err]"));
        }
        for c in &res.controllers {
            let i = paper_index(&c.controller);
            if settle {
                let settled = format!("{} ({}/{})", c.settling_time.display(1), c.settled_trials, res.config.trials);
                let reference = i.map_or(String::new(), |i| format!("[{:.3}, {}]", refs[i], paper::QUAD_SETTLING[i]));
                line(
                    &mut s,
                    format!(
                        "   {:<24} {:<18} {:<16} {:<18} {reference}",
                        c.controller,
                        c.mean_position_error.display(4),
                        settled,
                        c.steady_z_error.display(4)
                    ),
                );
            } else {
                let reference = i.map_or(String::new(), |i| format!("[{:.3}]", refs[i]));
                line(&mut s, format!("   {:<24} {:<18} {reference}", c.controller, c.mean_position_error.display(4)));
            }
        }
        line(
            &mut s,
            format!(
                "   {:<24} {:<10} {:<8} {:<18} {:<18} {}",
                "  (same trials)", "median", "crashes", "first 1 s", "after 1 s", "updates accepted"
            ),
        );
        for c in &res.controllers {
            line(
                &mut s,
                format!(
                    "   {:<24} {:<10.4} {:<8} {:<18} {:<18} {}",
                    c.controller,
                    c.median_position_error,
                    c.crashes,
                    c.early_error.display(4),
                    c.late_error.display(4),
                    c.acceptance.map_or("-".to_string(), |a| format!("{:.0} %", 100.0 * a))
                ),
            );
        }
    }
    line(
        &mut s,
        "   (errors: means over every control instant; a crashed trial's error is held at its last value)".into(),
    );
    line(&mut s, String::new());
    line(&mut s, "Claims of the paper:".into());
    for c in &r.claims {
        line(&mut s, format!("   [{}] {} ({})", if c.holds { "holds" } else { "FAILS" }, c.claim, c.detail));
    }
    line(&mut s, String::new());
    line(&mut s, "Meta-training:".into());
    for (name, m) in &r.meta {
        let how = if m.weights_cached {
            "cached".to_string()
        } else {
            format!("trained in {:.1} s, final meta-loss {:.3e}", m.seconds, m.final_meta_loss)
        };
        line(
            &mut s,
            format!(
                "   {name:<10} {} samples{}; weights {how}",
                m.samples,
                if m.data_cached { " (cached)" } else { "" }
            ),
        );
    }
    line(&mut s, "Controller step time (mean, us):".into());
    for res in [&r.cartpole, &r.quadrotor_stabilization, &r.quadrotor_tracking] {
        let times: Vec<String> =
            res.controllers.iter().map(|c| format!("{} {:.0}", c.controller, c.mean_step_us)).collect();
        line(&mut s, format!("   {:<24} {}", res.system, times.join(", ")));
    }
    line(&mut s, format!("Total time: {:.1} s", r.total_seconds));
    s
}

/// Where a controller's numbers stand in the paper's tables (the periodic-update controllers).
fn paper_index(label: &str) -> Option<usize> {
    Variant::ALL.iter().position(|v| v.name() == label)
}

/// Mean and std helper re-exported for the examples.
pub fn mean_std(values: &[f64]) -> MeanStd {
    MeanStd::of(values)
}
