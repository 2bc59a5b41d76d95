//! The study's settings: [`PaperConfig`] with the paper's defaults, the authors' presets, and
//! the tracking experiment's own tasks.

use std::path::Path;

use metampc_adapt::{AdapterConfig, LabelPairing, UpdateSchedule, Variant};
use metampc_core::Dtype;
use metampc_dynamics::QuadrotorParams;
use metampc_mpc::{InitialPlan, RtiSettings, WarmStart};
use metampc_nn::{AdamConfig, TaskSplit};
use serde::{Deserialize, Serialize};

use crate::dataset::{CollectionConfig, CollectionMpc, CollectionTask, StateLimit, VanDerPolCollection};
use crate::error::Result;
use crate::metatrain::MetaTrainingConfig;
use crate::robots::{CarryWeights, ControllerChoice, RobotExperimentConfig, StabilizeTime, TrialProtocol};
use crate::vanderpol::VanDerPolConfig;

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
        network_dtype: Dtype::Float64,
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
        // The paper gives no meta-training settings for the quadrotor: these are the authors'
        // code's (Quadrotor_2D_Stabilization/MetaLearning), with the paper's network.
        let quadrotor_meta = MetaTrainingConfig {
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
            network_dtype: Dtype::Float64,
        };
        // The authors' tracking meta-training (Quadrotor_2D_Tracking/MetaLearning): the
        // stabilization one's with smaller learning rates.
        let quadrotor_tracking_meta = MetaTrainingConfig { inner_lr: 1e-3, outer_lr: 1e-4, ..quadrotor_meta.clone() };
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
                network_dtype: Dtype::Float64,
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
                network_dtype: Dtype::Float64,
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
            quadrotor_meta,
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
            quadrotor_tracking_meta,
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
    /// - the data for meta-training collected by the same MPC and plant as the experiments,
    ///   a cart-pole episode keeping the step whose pole crosses pi/2.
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
        c.cartpole_data.end_beyond = Some(StateLimit { keep_crossing_step: true, ..StateLimit::fallen_pole() });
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
    /// Every network of the study in `dtype`: the four meta-trainings and the learned
    /// controllers of every experiment (the Van der Pol predictors' too). With
    /// [`Dtype::Float64`], the default, this changes nothing.
    pub fn with_network_dtype(mut self, dtype: Dtype) -> Self {
        for meta in
            [&mut self.vdp_meta, &mut self.cartpole_meta, &mut self.quadrotor_meta, &mut self.quadrotor_tracking_meta]
        {
            meta.network_dtype = dtype;
        }
        self.vdp.network_dtype = dtype;
        self.robot_experiments_mut().into_iter().for_each(|r| r.network_dtype = dtype);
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
