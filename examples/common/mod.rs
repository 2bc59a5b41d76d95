//! Command-line settings shared by the closed-loop examples (`cartpole`, `quadrotor`).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use metampc::adapt::{UpdateMode, Variant};
use metampc::experiments::robots::{ControllerChoice, RobotExperimentConfig};
use metampc::nn::Mlp;
use serde::Serialize;

/// A controller of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Controller {
    Nominal,
    Mlp,
    #[value(name = "meta_mlp")]
    MetaMlp,
}

impl From<Controller> for Variant {
    fn from(c: Controller) -> Self {
        match c {
            Controller::Nominal => Variant::Nominal,
            Controller::Mlp => Variant::Mlp,
            Controller::MetaMlp => Variant::MetaMlp,
        }
    }
}

/// Trials, adaptation, recording and output of one robot experiment.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Trials, seeds first_seed.. (default: the experiment's).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Run the fine-tuning on a background thread (results then depend on timing).
    #[arg(long)]
    pub background: bool,
    /// Update at every control step instead of every T_update.
    #[arg(long)]
    pub every_step: bool,
    /// Only this controller.
    #[arg(long, value_enum)]
    pub only: Option<Controller>,
    /// Write an MCAP recording of each controller's first trial into this folder.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Cache of the meta-training.
    #[arg(long, default_value = "results/cache")]
    pub cache_dir: PathBuf,
    /// Episode length in seconds (default: the experiment's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Use this meta-learned initialization (safetensors) instead of the cached meta-training.
    #[arg(long)]
    pub meta_init: Option<PathBuf>,
    /// Write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

impl ExperimentArgs {
    /// The meta-learned initialization: `--meta-init`, or `cached` (trained if need be).
    pub fn meta_init(
        &self,
        cached: impl FnOnce(&Path) -> Result<Mlp, Box<dyn std::error::Error>>,
    ) -> Result<Mlp, Box<dyn std::error::Error>> {
        match &self.meta_init {
            Some(path) => Ok(metampc::nn::io::load(path)?),
            None => cached(&self.cache_dir),
        }
    }

    /// Applies the flags to the experiment's settings.
    pub fn apply(&self, exp: &mut RobotExperimentConfig) {
        if let Some(trials) = self.trials {
            exp.trials = trials;
        }
        exp.first_seed = self.first_seed;
        if let Some(d) = self.duration {
            exp.duration = d;
        }
        exp.adaptation.mode = if self.background { UpdateMode::Background } else { UpdateMode::Inline };
        exp.record_dir = self.record.clone();
        exp.controllers = ControllerChoice::paper()
            .into_iter()
            .map(|c| ControllerChoice { every_step: self.every_step, ..c })
            .filter(|c| self.only.is_none_or(|o| c.variant == o.into()))
            .collect();
    }

    /// Writes `result` as JSON if `--json` was given.
    pub fn write_json(&self, result: &impl Serialize) -> Result<(), Box<dyn std::error::Error>> {
        if let Some(path) = &self.json {
            std::fs::write(path, serde_json::to_string(result)?)?;
            println!("results written to {}", path.display());
        }
        Ok(())
    }
}
