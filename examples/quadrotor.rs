//! The 2D quadrotor (experiments 3 and 4): stabilization at [0, 0, 1, 0, 0, 0] or tracking of
//! the circle (centre (0, 1), radius 0.5 m, period 15 s), with nominal, MLP and MetaMLP MPC.
//!
//! `cargo run --release --example quadrotor -- --task track --trials 20 --record results/quad`

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::robots::{self, ControllerChoice};
use metampc::experiments::systems::{QuadrotorRobot, QuadrotorTask};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Task {
    Stabilize,
    Track,
}

#[derive(Parser, Debug)]
#[command(about = "2D quadrotor stabilization or circle tracking with nominal, MLP and MetaMLP MPC")]
struct Args {
    /// Which task.
    #[arg(long, value_enum, default_value = "stabilize")]
    task: Task,
    /// Trials.
    #[arg(long, default_value_t = 20)]
    trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Run the fine-tuning on a background thread (results then depend on timing).
    #[arg(long)]
    background: bool,
    /// Update at every control step.
    #[arg(long)]
    every_step: bool,
    /// Write an MCAP recording of each controller's first trial into this folder.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Cache of the meta-training.
    #[arg(long, default_value = "results/cache")]
    cache_dir: PathBuf,
    /// Episode length in seconds (default: the experiment's).
    #[arg(long)]
    duration: Option<f64>,
    /// Use this meta-learned initialization (safetensors) instead of the cached meta-training.
    #[arg(long)]
    meta_init: Option<PathBuf>,
    /// Write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let started = std::time::Instant::now();
    let config = PaperConfig::default();
    let meta = match &args.meta_init {
        Some(path) => metampc::nn::io::load(path)?,
        None => paper::quadrotor_init(&config, &args.cache_dir, true)?.0,
    };
    let (task, mut exp, name) = match args.task {
        Task::Stabilize => {
            (QuadrotorTask::Stabilize, config.quadrotor_stabilization.clone(), "quadrotor_stabilization")
        }
        Task::Track => (QuadrotorTask::Track, config.quadrotor_tracking.clone(), "quadrotor_tracking"),
    };
    exp.trials = args.trials;
    exp.first_seed = args.first_seed;
    if let Some(d) = args.duration {
        exp.duration = d;
    }
    exp.adaptation.background = args.background;
    exp.record_dir = args.record.clone();
    exp.controllers =
        ControllerChoice::paper().into_iter().map(|c| ControllerChoice { every_step: args.every_step, ..c }).collect();
    let result = robots::run(&QuadrotorRobot { task }, name, &exp, &meta)?;
    println!("{name}, {} trials of {} s", exp.trials, exp.duration);
    println!(
        "{:<24} {:<18} {:<20} {:<18} {:>10}",
        "controller", "mean x-z err (m)", "settled (s)", "steady z err (m)", "step (us)"
    );
    for c in &result.controllers {
        let settled = format!("{} ({}/{})", c.settling_time.display(1), c.settled_trials, exp.trials);
        println!(
            "{:<24} {:<18} {:<20} {:<18} {:>10.0}",
            c.controller,
            c.mean_position_error.display(4),
            settled,
            c.steady_z_error.display(4),
            c.mean_step_us
        );
        if let Some(p) = &c.recording {
            println!("    recorded first trial to {}", p.display());
        }
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string(&result)?)?;
        println!("results written to {}", path.display());
    }
    println!("finished in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
