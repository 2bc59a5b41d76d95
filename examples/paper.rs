//! Reproduces the whole paper: data collection and MAML meta-training for the three systems
//! (cached), the four experiments with every controller, one table beside the paper's
//! numbers, the paper's claims checked, and the results as JSON.
//!
//! `cargo run --release --example paper -- [--preset NAME] [--config FILE] [--every-step] [--record DIR] [--json PATH] [--network-dtype float32]`
//!
//! `--preset authors` runs every choice of the authors' code together (docs/protocol.md, "The
//! authors' preset"); `--preset authors_as_run` adds the weights carried between trials.
//!
//! Every protocol option (docs/protocol.md) is a field of `PaperConfig`: `--print-config` writes
//! the defaults as JSON, and `--config FILE` runs with a file of that form (e.g. with
//! `"label_pairing": "post_step"` in a robot experiment's `adaptation`).
//!
//! `--network-dtype float32` meta-trains and runs every network in `f32` (the MPC stays `f64`;
//! the `f32` inits are cached under keys of their own, docs/decisions.md, "f32 networks in the
//! closed loop").

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use metampc::experiments::paper::{self, PaperConfig};
use metampc::experiments::progress::Bars;
use metampc::nn::Dtype;

#[derive(Parser, Debug)]
#[command(about = "Reproduce the paper's four experiments")]
struct Args {
    /// Where datasets and meta-learned weights are cached.
    #[arg(long, default_value = "results/cache")]
    cache_dir: PathBuf,
    /// Where the results go (JSON).
    #[arg(long, default_value = "results/paper.json")]
    json: PathBuf,
    /// Also run the adaptive controllers with an update at every control step.
    #[arg(long)]
    every_step: bool,
    /// Record the first trial of every controller as MCAP files into this folder.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Worker threads (default: all cores). The results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// A small run (few trials and iterations) to check the pipeline, not to reproduce numbers.
    #[arg(long)]
    quick: bool,
    /// Run with this configuration (JSON, the form `--print-config` writes) instead of the defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the configuration (of the preset) as JSON and exit.
    #[arg(long)]
    print_config: bool,
    /// The settings to start from: default, authors or authors_as_run (`--config` replaces them).
    #[arg(long, default_value = "default")]
    preset: String,
    /// Every network (meta-training and the controllers) in this dtype: float64 or float32.
    #[arg(long, value_parser = dtype)]
    network_dtype: Option<Dtype>,
}

fn dtype(name: &str) -> Result<Dtype, String> {
    Dtype::from_name(name).ok_or_else(|| format!("{name:?} is not float32 or float64"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let started = Instant::now();
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global()?;
    }
    let preset = PaperConfig::preset(&args.preset)?;
    if args.print_config {
        println!("{}", serde_json::to_string_pretty(&preset)?);
        return Ok(());
    }
    let mut config: PaperConfig = match &args.config {
        Some(path) => serde_json::from_str(&std::fs::read_to_string(path)?)?,
        None => preset,
    };
    if args.quick {
        config = quick(config);
    }
    if args.every_step {
        config = config.with_every_step();
    }
    if let Some(dtype) = args.network_dtype {
        config = config.with_network_dtype(dtype);
    }
    if let Some(dir) = &args.record {
        config = config.with_recordings(dir);
    }
    let results = paper::run(&config, &args.cache_dir, &Bars::new())?;
    println!("{}", paper::table(&results));
    if let Some(parent) = args.json.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(&args.json, serde_json::to_string(&results)?)?;
    println!("Results written to {}; finished in {:.1} s.", args.json.display(), started.elapsed().as_secs_f64());
    Ok(())
}

/// Few trials and iterations: checks the pipeline end to end in seconds.
fn quick(mut c: PaperConfig) -> PaperConfig {
    c.vdp_meta.iterations = 200;
    c.vdp.trials = 2;
    c.cartpole_data.episodes_per_task = 1;
    c.cartpole_meta.iterations = 100;
    c.cartpole.trials = 4;
    c.quadrotor_data.episodes_per_task = 1;
    c.quadrotor_meta.iterations = 100;
    c.quadrotor_stabilization.trials = 2;
    c.quadrotor_tracking.trials = 2;
    c.quadrotor_tracking_meta.iterations = 100;
    c.quadrotor_tracking_data.episodes_per_task = 1;
    c
}
