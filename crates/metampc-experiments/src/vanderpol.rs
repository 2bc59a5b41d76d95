//! Experiment 1: Van der Pol prediction.
//!
//! The true oscillator (`mu = 0.2`) runs from `x0 = [0.5, 0.5]` for `duration` seconds, RK4 at
//! 0.02 s. At every whole second `t_j` the three models predict the next second (50 RK4 steps
//! of the model, from the state measured at `t_j` with N(0, 0.025^2) noise): the nominal model
//! (`mu = 0.7`), and the nominal model plus a residual MLP fine-tuned on the previous second of
//! observed data (the last K = 50 samples; E Adam steps at lr 1e-3) from a fresh (MLP) or the
//! meta-learned (MetaMLP) initialization. The prediction error of a segment is the RMSE over its
//! 51 x 2 entries against the true trajectory; the table reports mean +- std over all segments
//! of all trials (each trial: its own network initialization and noise).
//!
//! Where the noise enters follows the authors' code by default: on the initial state of each
//! prediction, with labels from the noise-free states; `label_noise_std` adds it to the labels'
//! states as well (the paper's wording).
//!
//! The residual networks compute and fine-tune in `f64` or `f32` ([`VanDerPolConfig::network_dtype`]);
//! the simulation and the predictions' integration stay `f64`.

use metampc_adapt::{Adapter, AdapterConfig, UpdateSchedule, Variant};
use metampc_core::interrupt::{Interrupt, Never};
use metampc_core::{Dtype, Real, Rng};
use metampc_dynamics::{ResidualDynamics, Rk4, VanDerPol, VanDerPolParams};
use metampc_nn::{Activation, AdamConfig, Mlp};
use metampc_sim::tasks::Trial;
use metampc_sim::{AnalyticPlant, Plant, PlantSettings};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::stats::MeanStd;

/// Settings of the Van der Pol experiment (docs/protocol.md, experiment 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VanDerPolConfig {
    /// Damping of the true oscillator.
    pub mu_true: f64,
    /// Damping of the nominal model.
    pub mu_nominal: f64,
    /// Initial state.
    pub x0: [f64; 2],
    /// Length of a trial (s).
    pub duration: f64,
    /// Step of the simulation and of the predictions (s).
    pub dt: f64,
    /// Prediction horizon in steps (1 s).
    pub horizon_steps: usize,
    /// Samples per fine-tuning update (the previous second).
    pub k: usize,
    /// Adam steps per update of the fresh MLP (paper 50; code 50).
    pub epochs_mlp: usize,
    /// Adam steps per update of the MetaMLP (paper 50; code 100).
    pub epochs_meta: usize,
    /// Fine-tuning learning rate.
    pub lr: f64,
    /// Noise on the initial state of each prediction.
    pub prediction_noise_std: f64,
    /// Noise on the states the labels are computed from (0 in the authors' code).
    pub label_noise_std: f64,
    /// Trials (network initializations and noise realizations).
    pub trials: usize,
    /// Seed of the first trial (trials use `first_seed..first_seed + trials`).
    pub first_seed: u64,
    /// The dtype the residual networks compute and fine-tune in: `"float64"` (the default; then
    /// left out of the JSON) or `"float32"`.
    #[serde(default, skip_serializing_if = "Dtype::is_float64")]
    pub network_dtype: Dtype,
}

impl Default for VanDerPolConfig {
    fn default() -> Self {
        Self {
            mu_true: 0.2,
            mu_nominal: 0.7,
            x0: [0.5, 0.5],
            duration: 10.0,
            dt: 0.02,
            horizon_steps: 50,
            k: 50,
            epochs_mlp: 50,
            epochs_meta: 50,
            lr: 1e-3,
            prediction_noise_std: 0.025,
            label_noise_std: 0.0,
            trials: 10,
            first_seed: 1,
            network_dtype: Dtype::Float64,
        }
    }
}

/// One prediction segment of the representative trial (for figures).
#[derive(Clone, Debug, Serialize)]
pub struct Segment {
    /// Start time (s).
    pub t0: f64,
    /// Predicted states, `horizon_steps + 1` rows.
    pub states: Vec<[f64; 2]>,
    /// Its RMSE.
    pub rmse: f64,
}

/// The result of one model.
#[derive(Clone, Debug, Serialize)]
pub struct VanDerPolVariant {
    /// `"nominal"`, `"mlp"` or `"meta_mlp"`.
    pub variant: Variant,
    /// RMSE over all segments of all trials.
    pub rmse: MeanStd,
    /// Every segment's RMSE, trial by trial.
    pub segment_rmse: Vec<Vec<f64>>,
    /// The first trial's segments.
    pub example_segments: Vec<Segment>,
}

/// The experiment's result.
#[derive(Clone, Debug, Serialize)]
pub struct VanDerPolResult {
    /// Settings used.
    pub config: VanDerPolConfig,
    /// The true trajectory of the first trial, `[t, x1, x2]` rows.
    pub example_truth: Vec<[f64; 3]>,
    /// One entry per model, in the paper's order.
    pub variants: Vec<VanDerPolVariant>,
}

fn model(mu: f64) -> Result<VanDerPol> {
    Ok(VanDerPol::new(VanDerPolParams { mu, with_input: false })?)
}

/// One trial's segment RMSEs, its segments, and the true trajectory (`[t, x1, x2]` rows).
type TrialOutcome = (Vec<f64>, Vec<Segment>, Vec<[f64; 3]>);

/// Runs the experiment with the meta-learned initialization `meta_init` ([2, 64, 64, 1]).
pub fn run(config: &VanDerPolConfig, meta_init: &Mlp) -> Result<VanDerPolResult> {
    run_interruptible(config, meta_init, &Never)
}

/// [`run`], asking `interrupt` at every step of every trial: once it is requested the run
/// stops with [`crate::ExperimentError::Interrupted`].
pub fn run_interruptible(
    config: &VanDerPolConfig,
    meta_init: &Mlp,
    interrupt: &dyn Interrupt,
) -> Result<VanDerPolResult> {
    config.validate()?;
    let jobs: Vec<(Variant, usize)> =
        Variant::ALL.iter().flat_map(|&v| (0..config.trials).map(move |t| (v, t))).collect();
    let outcomes: Vec<Result<TrialOutcome>> = jobs
        .par_iter()
        .map(|&(variant, t)| trial(config, variant, config.first_seed + t as u64, meta_init, interrupt))
        .collect();
    let mut outcomes = outcomes.into_iter();
    let mut variants = Vec::new();
    let mut example_truth = Vec::new();
    for variant in Variant::ALL {
        let mut segment_rmse = Vec::new();
        let mut example_segments = Vec::new();
        for t in 0..config.trials {
            let (rmse, segments, truth) = outcomes.next().expect("one outcome per job")?;
            if t == 0 {
                example_segments = segments;
                example_truth = truth;
            }
            segment_rmse.push(rmse);
        }
        let all: Vec<f64> = segment_rmse.iter().flatten().copied().collect();
        variants.push(VanDerPolVariant { variant, rmse: MeanStd::of(&all), segment_rmse, example_segments });
    }
    Ok(VanDerPolResult { config: config.clone(), example_truth, variants })
}

/// One trial of one model: segment RMSEs, segments, and the true trajectory.
fn trial(
    config: &VanDerPolConfig,
    variant: Variant,
    seed: u64,
    meta_init: &Mlp,
    interrupt: &dyn Interrupt,
) -> Result<TrialOutcome> {
    match config.network_dtype {
        Dtype::Float64 => trial_as::<f64>(config, variant, seed, meta_init, interrupt),
        Dtype::Float32 => trial_as::<f32>(config, variant, seed, meta_init, interrupt),
    }
}

/// [`trial`] with the network in `T`.
fn trial_as<T: Real>(
    config: &VanDerPolConfig,
    variant: Variant,
    seed: u64,
    meta_init: &Mlp,
    interrupt: &dyn Interrupt,
) -> Result<TrialOutcome> {
    interrupt.check()?;
    let trial = Trial::new(seed);
    let steps = (config.duration / config.dt).round() as usize;
    let settings = PlantSettings { control_rate: 1.0 / config.dt, substeps: 1, ..PlantSettings::default() };
    let mut plant = AnalyticPlant::van_der_pol(config.mu_true, settings)?;
    plant.reset(&config.x0)?;
    // The true trajectory, with one extra second for the last prediction.
    let mut truth = vec![config.x0];
    for _ in 0..steps + config.horizon_steps {
        plant.step(&[])?;
        truth.push([plant.state()[0], plant.state()[1]]);
    }
    let mlp = match variant {
        Variant::MetaMlp => meta_init.to_dtype::<T>()?,
        _ => Mlp::<T>::new(&[2, 64, 64, 1], Activation::Relu, trial.network_seed())?,
    };
    let epochs = if variant == Variant::MetaMlp { config.epochs_meta } else { config.epochs_mlp };
    let adapter_config = AdapterConfig {
        schedule: UpdateSchedule::Manual,
        epochs,
        batch_size: config.k,
        buffer_capacity: config.k,
        optimizer: AdamConfig::with_lr(config.lr),
        max_loss_ratio: f64::INFINITY,
        ..AdapterConfig::default()
    };
    let nominal = model(config.mu_nominal)?;
    let mut adapter = match variant {
        Variant::Nominal => None,
        _ => Some(Adapter::new_as(nominal.clone(), &[1], &mlp, adapter_config, config.dt)?),
    };
    let mut predictor = ResidualDynamics::new(nominal, mlp, &[1])?;
    predictor.set_residual_enabled(variant != Variant::Nominal);
    let mut rk4 = Rk4::new(2, 0, 1, 1)?;
    let mut noise = Rng::new(trial.noise_seed());
    let (mut rmse, mut segments) = (Vec::new(), Vec::new());
    for k in 0..steps {
        interrupt.check()?;
        // Observe x_k first, so that at t_j the buffer holds the samples of the previous second.
        if let Some(a) = adapter.as_mut() {
            let mut y = truth[k];
            if config.label_noise_std > 0.0 {
                y[0] += config.label_noise_std * noise.normal();
                y[1] += config.label_noise_std * noise.normal();
            }
            a.observe(&y, &[])?;
        }
        if k % config.horizon_steps == 0 {
            if let Some(a) = adapter.as_mut() {
                a.update_now();
                if let (_, Some(w)) = a.poll()? {
                    predictor.set_weights(w)?;
                }
            }
            let mut x = [
                truth[k][0] + config.prediction_noise_std * noise.normal(),
                truth[k][1] + config.prediction_noise_std * noise.normal(),
            ];
            let mut states = vec![x];
            let mut next = [0.0; 2];
            for _ in 0..config.horizon_steps {
                rk4.step(&mut predictor, &x, &[], config.dt, &mut next)?;
                x = next;
                states.push(x);
            }
            let err: f64 =
                states.iter().zip(&truth[k..]).map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sum();
            let r = (err / (2 * states.len()) as f64).sqrt();
            rmse.push(r);
            segments.push(Segment { t0: k as f64 * config.dt, states, rmse: r });
        }
    }
    let truth_rows =
        truth.iter().take(steps + 1).enumerate().map(|(k, s)| [k as f64 * config.dt, s[0], s[1]]).collect();
    Ok((rmse, segments, truth_rows))
}
