//! The ablation study: each protocol choice of the reproduction changed alone from the default
//! (warm start, initial plan, nominal fallback, stage-cost scaling, update grid, physics rate,
//! cart-pole data, tracking protocol and initialization, trial seeds), on the robot experiments
//! it can affect, with mean, median, crashes and the error before and after the first second.
//!
//! `cargo run --release --example ablations -- [--preset NAME] [--json PATH] [--only NAME ...] [--experiment NAME ...]`
//!
//! Each row changes one factor of the preset's configuration (`default` unless `--preset`).

use std::path::PathBuf;

use clap::Parser;
use metampc::experiments::ablation;
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::progress::Bars;

#[derive(Parser, Debug)]
#[command(about = "Change each protocol choice alone and compare the three controllers")]
struct Args {
    /// Where datasets and meta-learned weights are cached (shared with the paper example).
    #[arg(long, default_value = "results/cache")]
    cache_dir: PathBuf,
    /// Where the results go (JSON).
    #[arg(long, default_value = "results/ablations.json")]
    json: PathBuf,
    /// Only these factors (by name, e.g. "default"); all by default.
    #[arg(long)]
    only: Vec<String>,
    /// Only these experiments (cartpole, quadrotor_stabilization, quadrotor_tracking); all by default.
    #[arg(long)]
    experiment: Vec<String>,
    /// The configuration the rows change: default, authors or authors_as_run.
    #[arg(long, default_value = "default")]
    preset: String,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let mut factors = ablation::factors();
    if !args.only.is_empty() {
        let known: Vec<&str> = factors.iter().map(|f| f.name).collect();
        if let Some(bad) = args.only.iter().find(|n| !known.contains(&n.as_str())) {
            return Err(format!("unknown factor {bad:?}; known: {known:?}").into());
        }
        factors.retain(|f| args.only.iter().any(|n| n == f.name));
    }
    if !args.experiment.is_empty() {
        let known: Vec<&str> = ablation::Experiment::ALL.iter().map(|e| e.name()).collect();
        if let Some(bad) = args.experiment.iter().find(|n| !known.contains(&n.as_str())) {
            return Err(format!("unknown experiment {bad:?}; known: {known:?}").into());
        }
        for f in &mut factors {
            f.experiments.retain(|e| args.experiment.iter().any(|n| n == e.name()));
        }
        factors.retain(|f| !f.experiments.is_empty());
    }
    let results = ablation::run(&PaperConfig::preset(&args.preset)?, &factors, &args.cache_dir, &Bars::new())?;
    println!("{}", ablation::table(&results));
    for (name, description) in &results.factors {
        println!("   {name}: {description}");
    }
    if let Some(parent) = args.json.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(&args.json, serde_json::to_string(&results)?)?;
    println!("Results written to {}; finished in {:.1} s.", args.json.display(), results.seconds);
    Ok(())
}
