//! What each experiment of the study needs, in one place: the meta-learned initialization its
//! MetaMLP starts from (and so which data and MAML settings it is trained on), the key of its
//! settings in [`PaperConfig`], and a run of any experiment by name.
//!
//! Drivers that run parts of the study (sweeps, a cluster's trials) ask here rather than restate
//! it: which trainings a set of experiments shares follows from [`StudyExperiment::init`], and
//! [`StudyInit::training_key`] names a training by exactly the settings it depends on.

use std::path::Path;

use metampc_core::InvalidSetting;
use metampc_nn::Mlp;
use serde::Serialize;

use crate::ablation::Experiment;
use crate::error::Result;
use crate::paper::{self, MetaSummary, PaperConfig, TrackingInit};
use crate::progress::Progress;
use crate::robots::{self, RobotExperimentResult};
use crate::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use crate::vanderpol::{self, VanDerPolResult};

/// One of the study's four experiments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StudyExperiment {
    /// Experiment 1: Van der Pol prediction.
    VanDerPol,
    /// Experiments 2-4: a robot in closed loop.
    Robot(Experiment),
}

impl StudyExperiment {
    /// All four, in the paper's order.
    pub const ALL: [StudyExperiment; 4] = [
        StudyExperiment::VanDerPol,
        StudyExperiment::Robot(Experiment::Cartpole),
        StudyExperiment::Robot(Experiment::QuadrotorStabilization),
        StudyExperiment::Robot(Experiment::QuadrotorTracking),
    ];

    /// Its name in results and on the command line (`"vanderpol"`, `"cartpole"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            StudyExperiment::VanDerPol => "vanderpol",
            StudyExperiment::Robot(e) => e.name(),
        }
    }

    /// The experiment named `name` ([`StudyExperiment::name`]).
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|e| e.name()).collect();
            InvalidSetting::value("experiment", format!("{name:?}"), &format!("must be one of {}", known.join(", ")))
                .into()
        })
    }

    /// The field of [`PaperConfig`] that holds its settings.
    pub fn config_key(self) -> &'static str {
        match self {
            StudyExperiment::VanDerPol => "vdp",
            StudyExperiment::Robot(e) => e.name(),
        }
    }

    /// The initialization its MetaMLP starts from under `config`: each system's own, except
    /// that the tracking experiment uses the stabilization one unless
    /// [`PaperConfig::tracking_init`] asks for its own.
    pub fn init(self, config: &PaperConfig) -> StudyInit {
        match self {
            StudyExperiment::VanDerPol => StudyInit::VanDerPol,
            StudyExperiment::Robot(Experiment::Cartpole) => StudyInit::Cartpole,
            StudyExperiment::Robot(Experiment::QuadrotorStabilization) => StudyInit::Quadrotor,
            StudyExperiment::Robot(Experiment::QuadrotorTracking) => match config.tracking_init {
                TrackingInit::Stabilization => StudyInit::Quadrotor,
                TrackingInit::Own => StudyInit::QuadrotorTracking,
            },
        }
    }

    /// Runs the experiment with `config`'s settings ([`StudyExperiment::config_key`]), the
    /// MetaMLP starting from `meta_init`: the same as [`paper::run`] does for it.
    pub fn run(self, config: &PaperConfig, meta_init: &Mlp, progress: &dyn Progress) -> Result<StudyResult> {
        Ok(match self {
            StudyExperiment::VanDerPol => {
                StudyResult::VanDerPol(vanderpol::run_interruptible(&config.vdp, meta_init, progress.interrupt())?)
            }
            StudyExperiment::Robot(Experiment::Cartpole) => {
                StudyResult::Robot(Box::new(robots::run(&CartPoleRobot, &config.cartpole, meta_init, progress)?))
            }
            StudyExperiment::Robot(Experiment::QuadrotorStabilization) => StudyResult::Robot(Box::new(robots::run(
                &QuadrotorRobot { task: QuadrotorTask::Stabilize },
                &config.quadrotor_stabilization,
                meta_init,
                progress,
            )?)),
            StudyExperiment::Robot(Experiment::QuadrotorTracking) => StudyResult::Robot(Box::new(robots::run(
                &QuadrotorRobot { task: QuadrotorTask::Track },
                &config.quadrotor_tracking,
                meta_init,
                progress,
            )?)),
        })
    }
}

/// The result of [`StudyExperiment::run`]; it serializes as the experiment's own result.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum StudyResult {
    /// Experiment 1.
    VanDerPol(VanDerPolResult),
    /// Experiments 2-4 (boxed: the larger result by far).
    Robot(Box<RobotExperimentResult>),
}

/// One of the study's meta-learned initializations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StudyInit {
    /// Van der Pol ([`PaperConfig::vdp_data`], [`PaperConfig::vdp_meta`]).
    VanDerPol,
    /// The cart-pole ([`PaperConfig::cartpole_data`], [`PaperConfig::cartpole_meta`]).
    Cartpole,
    /// The quadrotor, from stabilization episodes ([`PaperConfig::quadrotor_data`],
    /// [`PaperConfig::quadrotor_meta`]).
    Quadrotor,
    /// The tracking experiment's own ([`PaperConfig::quadrotor_tracking_data`],
    /// [`PaperConfig::quadrotor_tracking_meta`]).
    QuadrotorTracking,
}

impl StudyInit {
    /// All four.
    pub const ALL: [StudyInit; 4] =
        [StudyInit::VanDerPol, StudyInit::Cartpole, StudyInit::Quadrotor, StudyInit::QuadrotorTracking];

    /// Its name in the cache and in results (`"vanderpol"`, `"cartpole"`, `"quadrotor"`,
    /// `"quadrotor_tracking"`).
    pub fn name(self) -> &'static str {
        match self {
            StudyInit::VanDerPol => "vanderpol",
            StudyInit::Cartpole => "cartpole",
            StudyInit::Quadrotor => "quadrotor",
            StudyInit::QuadrotorTracking => "quadrotor_tracking",
        }
    }

    /// The initialization named `name` ([`StudyInit::name`]).
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|s| s.name()).collect();
            InvalidSetting::value("system", format!("{name:?}"), &format!("must be one of {}", known.join(", "))).into()
        })
    }

    /// The fields of [`PaperConfig`] it is trained from: the data collection's and MAML's.
    pub fn config_keys(self) -> [&'static str; 2] {
        match self {
            StudyInit::VanDerPol => ["vdp_data", "vdp_meta"],
            StudyInit::Cartpole => ["cartpole_data", "cartpole_meta"],
            StudyInit::Quadrotor => ["quadrotor_data", "quadrotor_meta"],
            StudyInit::QuadrotorTracking => ["quadrotor_tracking_data", "quadrotor_tracking_meta"],
        }
    }

    /// A name of its training under `config`: 16 hex digits of the FNV-1a hash of the
    /// initialization's name and the two settings it is trained from, so two configurations
    /// share a training exactly when their keys are equal (the settings of the experiments
    /// themselves do not enter). The cache's own file keys add the code's version to these.
    pub fn training_key(self, config: &PaperConfig) -> Result<String> {
        let whole = serde_json::to_value(config)?;
        let [data, meta] = self.config_keys().map(|k| &whole[k]);
        let text = serde_json::to_string(&(self.name(), data, meta))?;
        Ok(format!("{:016x}", metampc_core::files::fnv1a(text.as_bytes())))
    }

    /// Collects its data and meta-trains it, both cached in `cache_dir` (see [`paper::meta_inits`]).
    pub fn train(self, config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<(Mlp, MetaSummary)> {
        match self {
            StudyInit::VanDerPol => paper::vanderpol_init(config, cache_dir, progress),
            StudyInit::Cartpole => paper::cartpole_init(config, cache_dir, progress),
            StudyInit::Quadrotor => paper::quadrotor_init(config, cache_dir, progress),
            StudyInit::QuadrotorTracking => paper::quadrotor_tracking_init(config, cache_dir, progress),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for e in StudyExperiment::ALL {
            assert_eq!(StudyExperiment::from_name(e.name()).unwrap(), e);
        }
        for s in StudyInit::ALL {
            assert_eq!(StudyInit::from_name(s.name()).unwrap(), s);
        }
        let err = StudyExperiment::from_name("pendulum").unwrap_err().to_string();
        assert!(err.contains("pendulum") && err.contains("quadrotor_tracking"), "{err}");
        assert!(StudyInit::from_name("vdp").is_err());
    }

    #[test]
    fn every_key_names_a_field_of_the_config() {
        let whole = serde_json::to_value(PaperConfig::default()).unwrap();
        for e in StudyExperiment::ALL {
            assert!(whole.get(e.config_key()).is_some(), "{}", e.config_key());
        }
        for s in StudyInit::ALL {
            for k in s.config_keys() {
                assert!(whole.get(k).is_some(), "{k}");
            }
        }
    }

    #[test]
    fn tracking_uses_the_stabilization_init_unless_told_otherwise() {
        let mut config = PaperConfig::default();
        let tracking = StudyExperiment::Robot(Experiment::QuadrotorTracking);
        assert_eq!(tracking.init(&config), StudyInit::Quadrotor);
        assert_eq!(StudyExperiment::VanDerPol.init(&config), StudyInit::VanDerPol);
        config.tracking_init = TrackingInit::Own;
        assert_eq!(tracking.init(&config), StudyInit::QuadrotorTracking);
        let stabilization = StudyExperiment::Robot(Experiment::QuadrotorStabilization);
        assert_eq!(stabilization.init(&config), StudyInit::Quadrotor);
    }

    #[test]
    fn training_keys_follow_the_training_settings_only() {
        let base = PaperConfig::default();
        let key = |c: &PaperConfig, s: StudyInit| s.training_key(c).unwrap();
        // Distinct per initialization.
        let keys: std::collections::HashSet<String> = StudyInit::ALL.iter().map(|&s| key(&base, s)).collect();
        assert_eq!(keys.len(), 4);
        // An experiment's own settings do not change any training.
        let mut trials = base.clone();
        trials.cartpole.trials = 3;
        trials.vdp.trials = 2;
        for s in StudyInit::ALL {
            assert_eq!(key(&trials, s), key(&base, s));
        }
        // A MAML setting changes its own training and no other.
        let mut meta = base.clone();
        meta.quadrotor_meta.iterations += 1;
        assert_ne!(key(&meta, StudyInit::Quadrotor), key(&base, StudyInit::Quadrotor));
        assert_eq!(key(&meta, StudyInit::QuadrotorTracking), key(&base, StudyInit::QuadrotorTracking));
        assert_eq!(key(&meta, StudyInit::Cartpole), key(&base, StudyInit::Cartpole));
        // So does a data setting.
        let mut data = base.clone();
        data.cartpole_data.seed += 1;
        assert_ne!(key(&data, StudyInit::Cartpole), key(&base, StudyInit::Cartpole));
        assert_eq!(key(&data, StudyInit::VanDerPol), key(&base, StudyInit::VanDerPol));
    }

    #[test]
    fn a_run_by_name_is_the_experiments_own_run() {
        let mut config = PaperConfig::default();
        config.vdp.trials = 1;
        config.vdp.duration = 2.0;
        let init = Mlp::new(&config.vdp_meta.layer_sizes, metampc_nn::Activation::Relu, 3).unwrap();
        let by_name = StudyExperiment::VanDerPol.run(&config, &init, &crate::progress::Quiet).unwrap();
        let direct = vanderpol::run(&config.vdp, &init).unwrap();
        assert!(matches!(by_name, StudyResult::VanDerPol(_)));
        assert_eq!(serde_json::to_string(&by_name).unwrap(), serde_json::to_string(&direct).unwrap());
    }
}
