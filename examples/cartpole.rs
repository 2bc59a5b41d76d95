//! Cart-pole stabilization (experiment 2): the nominal MPC, the MPC with a freshly initialized
//! residual MLP and with the meta-learned one, on the same seeded trials.
//!
//! `cargo run --release --example cartpole -- --trials 20 --background --record results/cartpole.mcap`

use std::path::PathBuf;

use clap::Parser;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::robots::{self, ControllerChoice, VariantName};
use metampc::experiments::systems::CartPoleRobot;

#[derive(Parser, Debug)]
#[command(about = "Cart-pole stabilization with nominal, MLP and MetaMLP MPC")]
struct Args {
    /// Trials (seeds first_seed..).
    #[arg(long, default_value_t = 100)]
    trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Run the fine-tuning on a background thread (results then depend on timing).
    #[arg(long)]
    background: bool,
    /// Update at every control step instead of every T_update.
    #[arg(long)]
    every_step: bool,
    /// Only this controller (nominal, mlp, meta_mlp).
    #[arg(long)]
    only: Option<String>,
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
        None => paper::cartpole_init(&config, &args.cache_dir, true)?.0,
    };
    let mut exp = config.cartpole.clone();
    exp.trials = args.trials;
    exp.first_seed = args.first_seed;
    if let Some(d) = args.duration {
        exp.duration = d;
    }
    exp.adaptation.background = args.background;
    exp.record_dir = args.record.clone();
    exp.controllers = ControllerChoice::paper()
        .into_iter()
        .map(|c| ControllerChoice { every_step: args.every_step, ..c })
        .filter(|c| args.only.as_deref().is_none_or(|o| c.variant == parse(o)))
        .collect();
    let result = robots::run(&CartPoleRobot, "cartpole", &exp, &meta)?;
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
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string(&result)?)?;
        println!("results written to {}", path.display());
    }
    println!("finished in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

fn parse(name: &str) -> VariantName {
    match name {
        "nominal" => VariantName::Nominal,
        "mlp" => VariantName::Mlp,
        _ => VariantName::MetaMlp,
    }
}
