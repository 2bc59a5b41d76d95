//! Van der Pol prediction (experiment 1): every second, the nominal model and the residual
//! models (fresh MLP and MetaMLP, fine-tuned on the previous second) predict the next second.
//!
//! `cargo run --release --example vanderpol -- --trials 10 --label-noise 0.025`

use std::path::PathBuf;

use clap::Parser;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Bars;
use metampc::experiments::vanderpol;

#[derive(Parser, Debug)]
#[command(about = "Van der Pol one-second predictions with nominal, MLP and MetaMLP models")]
struct Args {
    /// Trials (network initializations and noise realizations).
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Adam steps per update (both residual models).
    #[arg(long)]
    epochs: Option<usize>,
    /// Noise on the states the labels come from (0: the authors' code; 0.025: the paper's words).
    #[arg(long, default_value_t = 0.0)]
    label_noise: f64,
    /// Cache of the meta-training.
    #[arg(long, default_value = "results/cache")]
    cache_dir: PathBuf,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let config = PaperConfig::default();
    let (meta, _) = paper::vanderpol_init(&config, &args.cache_dir, &Bars::new())?;
    let mut exp = config.vdp.clone();
    exp.trials = args.trials;
    exp.first_seed = args.first_seed;
    exp.label_noise_std = args.label_noise;
    if let Some(e) = args.epochs {
        exp.epochs_mlp = e;
        exp.epochs_meta = e;
    }
    let result = vanderpol::run(&exp, &meta)?;
    println!("Van der Pol prediction RMSE over {} trials x {} segments", exp.trials, (exp.duration as usize));
    for v in &result.variants {
        println!("  {:<10} {}", v.variant, v.rmse.display(4));
    }
    Ok(())
}
