//! The 2D quadrotor (experiments 3 and 4): stabilization at [0, 0, 1, 0, 0, 0] or tracking of
//! the circle (centre (0, 1), radius 0.5 m, period 15 s), with nominal, MLP and MetaMLP MPC.
//!
//! `cargo run --release --example quadrotor -- --task track --trials 20 --record results/quad`

mod common;

use clap::{Parser, ValueEnum};
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Bars;
use metampc::experiments::robots;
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
    #[command(flatten)]
    experiment: common::ExperimentArgs,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Args { task, experiment: args } = Args::parse();
    let started = std::time::Instant::now();
    let config = PaperConfig::default();
    let bars = Bars::new();
    let meta = args.meta_init(|cache| Ok(paper::quadrotor_init(&config, cache, &bars)?.0))?;
    let (task, mut exp) = match task {
        Task::Stabilize => (QuadrotorTask::Stabilize, config.quadrotor_stabilization.clone()),
        Task::Track => (QuadrotorTask::Track, config.quadrotor_tracking.clone()),
    };
    args.apply(&mut exp);
    let result = robots::run(&QuadrotorRobot { task }, &exp, &meta, &bars)?;
    println!("{}, {} trials of {} s", result.system, exp.trials, exp.duration);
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
    args.write_json(&result)?;
    println!("finished in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
