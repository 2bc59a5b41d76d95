//! The whole study: data collection and meta-training (cached) for the three systems, the four
//! experiments and the paper's claims checked ([`run`]). The settings ([`PaperConfig`], the
//! presets) and the claims ([`claims()`]) have files of their own (`config.rs`, `claims.rs`);
//! the results and their table beside the paper's numbers are [`crate::report`]'s. All are
//! re-exported here.

use std::path::Path;
use std::time::Instant;

use metampc_nn::Mlp;
use metampc_sim::tasks::{TaskSampling, cartpole_tasks, quadrotor_tasks};

use crate::dataset::{Dataset, cached_dataset, collect_robot, collect_robot_tasks, collect_van_der_pol_interruptible};
use crate::error::Result;
use crate::metatrain::{MetaTrainingConfig, meta_train};
use crate::progress::Progress;
use crate::robots;
use crate::systems::{CartPoleRobot, QuadrotorRobot, QuadrotorTask};
use crate::vanderpol;

pub use crate::claims::{Claim, claims};
pub use crate::config::{PRESETS, PaperConfig, TrackingInit, tracking_tasks};
pub use crate::report::{MetaSummary, PaperResults, table};
pub use crate::stats::mean_std;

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

/// A result with the wall time it took.
type Timed<T> = Result<(T, f64)>;

/// A system's initialization with the wall time it took.
type TimedInit = ((Mlp, MetaSummary), f64);

fn timed<T>(work: impl FnOnce() -> Result<T>) -> Timed<T> {
    let clock = Instant::now();
    work().map(|r| (r, clock.elapsed().as_secs_f64()))
}

/// [`timed`], the time announced as `name`'s.
fn announced<T>(progress: &dyn Progress, name: &str, work: impl FnOnce() -> Result<T>) -> Timed<T> {
    let (result, seconds) = timed(work)?;
    progress.message(&format!("{name}: {seconds:.1} s"));
    Ok((result, seconds))
}

/// Enters `system`'s init in `summaries` and `timings`; returns its network.
fn record(
    system: &str,
    ((mlp, summary), seconds): TimedInit,
    summaries: &mut Vec<(String, MetaSummary)>,
    timings: &mut Vec<(String, f64)>,
) -> Mlp {
    summaries.push((system.to_string(), summary));
    timings.push((format!("{} data + meta-training", system.replace('_', " ")), seconds));
    mlp
}

/// The experiments' names in `timings` and in the progress messages.
const EXPERIMENTS: [&str; 4] = [
    "experiment 1 (Van der Pol)",
    "experiment 2 (cart-pole)",
    "experiment 3 (quadrotor stabilization)",
    "experiment 4 (quadrotor tracking)",
];

/// Collects the data and meta-trains the three systems (each step cached in `cache_dir`).
///
/// The systems are independent, so they are trained side by side: one system's meta-batches
/// (ten tasks or so, then a sequential outer step) leave gaps on the cores that another's fill.
/// Each result is the same as alone, because no computation depends on which thread runs it.
/// `timings` holds each system's own wall time, then `meta-learned initializations` for the
/// whole (less than their sum).
pub fn meta_inits(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<MetaInits> {
    config.validate()?;
    let clock = Instant::now();
    let ((vanderpol, cartpole), (quadrotor, tracking)) = rayon::join(
        || {
            rayon::join(
                || timed(|| vanderpol_init(config, cache_dir, progress)),
                || timed(|| cartpole_init(config, cache_dir, progress)),
            )
        },
        || {
            rayon::join(
                || timed(|| quadrotor_init(config, cache_dir, progress)),
                || match config.tracking_init {
                    TrackingInit::Stabilization => None,
                    TrackingInit::Own => Some(timed(|| quadrotor_tracking_init(config, cache_dir, progress))),
                },
            )
        },
    );
    let total = clock.elapsed().as_secs_f64();
    let (mut summaries, mut timings) = (Vec::new(), Vec::new());
    let vanderpol = record("vanderpol", vanderpol?, &mut summaries, &mut timings);
    let cartpole = record("cartpole", cartpole?, &mut summaries, &mut timings);
    let quadrotor = record("quadrotor", quadrotor?, &mut summaries, &mut timings);
    let quadrotor_tracking =
        tracking.transpose()?.map(|init| record("quadrotor_tracking", init, &mut summaries, &mut timings));
    timings.push(("meta-learned initializations".to_string(), total));
    progress.message(&format!("meta-learned initializations: {total:.1} s (the systems side by side)"));
    Ok(MetaInits { vanderpol, cartpole, quadrotor, quadrotor_tracking, summaries, timings })
}

/// Runs the whole study.
///
/// Each system's experiment starts as soon as its own initialization is ready, while the
/// others still train, so the study takes as long as its longest chain (the quadrotor's) and
/// the cores stay busy, instead of all the inits followed by all the experiments. As in
/// [`meta_inits`], every result is the same as in sequence. `timings` holds each phase's own
/// wall time (while sharing the cores), `total_seconds` the whole.
pub fn run(config: &PaperConfig, cache_dir: &Path, progress: &dyn Progress) -> Result<PaperResults> {
    config.validate()?;
    let started = Instant::now();
    let [vdp_name, cart_name, stab_name, track_name] = EXPERIMENTS;
    let stabilize = |init: &Mlp| {
        let robot = QuadrotorRobot { task: QuadrotorTask::Stabilize };
        announced(progress, stab_name, || robots::run(&robot, &config.quadrotor_stabilization, init, progress))
    };
    let track = |init: &Mlp| {
        let robot = QuadrotorRobot { task: QuadrotorTask::Track };
        announced(progress, track_name, || robots::run(&robot, &config.quadrotor_tracking, init, progress))
    };
    let vanderpol_chain = || -> Result<_> {
        let init = timed(|| vanderpol_init(config, cache_dir, progress))?;
        let result = announced(progress, vdp_name, || {
            vanderpol::run_interruptible(&config.vdp, &init.0.0, progress.interrupt())
        })?;
        Ok((init, result))
    };
    let cartpole_chain = || -> Result<_> {
        let init = timed(|| cartpole_init(config, cache_dir, progress))?;
        let result =
            announced(progress, cart_name, || robots::run(&CartPoleRobot, &config.cartpole, &init.0.0, progress))?;
        Ok((init, result))
    };
    // The quadrotor's init and both of its experiments; with its own tracking init, the
    // tracking chain runs beside the stabilization one.
    let quadrotor_chain = || -> Result<_> {
        match config.tracking_init {
            TrackingInit::Own => {
                let (stab, tracking) = rayon::join(
                    || -> Result<_> {
                        let init = timed(|| quadrotor_init(config, cache_dir, progress))?;
                        let result = stabilize(&init.0.0)?;
                        Ok((init, result))
                    },
                    || -> Result<_> {
                        let init = timed(|| quadrotor_tracking_init(config, cache_dir, progress))?;
                        let result = track(&init.0.0)?;
                        Ok((init, result))
                    },
                );
                let ((init, stab), (tracking_init, tracking)) = (stab?, tracking?);
                Ok((init, stab, Some(tracking_init), tracking))
            }
            TrackingInit::Stabilization => {
                let init = timed(|| quadrotor_init(config, cache_dir, progress))?;
                let (stab, tracking) = rayon::join(|| stabilize(&init.0.0), || track(&init.0.0));
                Ok((init, stab?, None, tracking?))
            }
        }
    };
    let ((vanderpol, cartpole), quadrotor) =
        rayon::join(|| rayon::join(vanderpol_chain, cartpole_chain), quadrotor_chain);
    let ((vdp_init, vdp), (cart_init, cart)) = (vanderpol?, cartpole?);
    let (quad_init, stab, tracking_init, tracking) = quadrotor?;

    let (mut meta, mut timings) = (Vec::new(), Vec::new());
    record("vanderpol", vdp_init, &mut meta, &mut timings);
    record("cartpole", cart_init, &mut meta, &mut timings);
    record("quadrotor", quad_init, &mut meta, &mut timings);
    if let Some(init) = tracking_init {
        record("quadrotor_tracking", init, &mut meta, &mut timings);
    }
    timings.extend(EXPERIMENTS.iter().map(|name| name.to_string()).zip([vdp.1, cart.1, stab.1, tracking.1]));
    let claims = claims(&vdp.0, &cart.0, &stab.0, &tracking.0);
    Ok(PaperResults {
        config: config.clone(),
        meta,
        vanderpol: vdp.0,
        cartpole: cart.0,
        quadrotor_stabilization: stab.0,
        quadrotor_tracking: tracking.0,
        claims,
        timings,
        total_seconds: started.elapsed().as_secs_f64(),
    })
}
