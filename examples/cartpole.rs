//! Cart-pole stabilization (experiment 2): the nominal MPC, the MPC with a freshly initialized
//! residual MLP and with the meta-learned one, on the same seeded trials.
//!
//! `cargo run --release --example cartpole -- --trials 20 --background --record results/cartpole.mcap`

mod common;

use clap::Parser;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Bars;
use metampc::experiments::robots;
use metampc::experiments::systems::CartPoleRobot;

#[derive(Parser, Debug)]
#[command(about = "Cart-pole stabilization with nominal, MLP and MetaMLP MPC")]
struct Args {
    #[command(flatten)]
    experiment: common::ExperimentArgs,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse().experiment;
    let started = std::time::Instant::now();
    let config = PaperConfig::default();
    let bars = Bars::new();
    let meta = args.meta_init(|cache| Ok(paper::cartpole_init(&config, cache, &bars)?.0))?;
    let mut exp = config.cartpole.clone();
    args.apply(&mut exp);
    let result = robots::run(&CartPoleRobot, &exp, &meta, &bars)?;
    println!(
        "Cart-pole stabilization, {} trials of {} s (success: |x| < {})",
        exp.trials, exp.duration, exp.success_norm
    );
    println!(
        "{:<24} {:>8}  {:<22} {:>10} {:>10}",
        "controller", "success", "time to stabilize (s)", "step (us)", "fallbacks"
    );
    for c in &result.controllers {
        let fallbacks: usize = c.trials.iter().map(|t| t.fallback_steps).sum();
        println!(
            "{:<24} {:>7.0}%  {:<22} {:>10.0} {:>10}",
            c.controller,
            100.0 * c.success_rate,
            c.time_to_stabilize.display(2),
            c.mean_step_us,
            fallbacks
        );
        if let Some(p) = &c.recording {
            println!("    recorded first trial to {}", p.display());
        }
    }
    args.write_json(&result)?;
    println!("finished in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
