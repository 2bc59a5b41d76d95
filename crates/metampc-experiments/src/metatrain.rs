//! The meta-training pipeline: MAML over a [`Dataset`], with a progress bar, checkpoints and a
//! cache.
//!
//! The cache key is a hash of everything the result depends on: the dataset's fingerprint, the
//! training settings and the pipeline's version. Re-running with the same inputs loads the
//! cached weights instead of training again (and says so); any change retrains. Checkpoints are
//! written every tenth of the run, in the neural core's safetensors format (loadable with
//! `metampc_nn::io::load` or `safetensors.torch.load_file`).

use std::collections::HashMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use metampc_core::InvalidSetting;
use metampc_nn::{Activation, AdamConfig, Loss, Maml, MamlConfig, MamlOrder, Mlp, Samples, io};
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::error::{ExperimentError, Result, io_error};

/// Bumped whenever the pipeline changes what it computes, so that old cache entries are not
/// reused.
/// 2: the MPC's QPs without equilibration (the data-collecting controller changed).
pub const PIPELINE_VERSION: u32 = 2;

/// MAML settings of one system (docs/protocol.md (experiments)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetaTrainingConfig {
    /// Layer sizes of the residual network.
    pub layer_sizes: Vec<usize>,
    /// Inner learning rate alpha.
    pub inner_lr: f64,
    /// Meta learning rate beta (Adam).
    pub outer_lr: f64,
    /// Meta-iterations.
    pub iterations: usize,
    /// Support and query samples per task (K).
    pub k: usize,
    /// Tasks per meta-batch (0: all).
    pub tasks_per_batch: usize,
    /// Inner SGD steps.
    pub inner_steps: usize,
    /// Exact second order (true) or first order.
    pub second_order: bool,
    /// Seed of the initialization and the sampling.
    pub seed: u64,
}

impl MetaTrainingConfig {
    fn maml(&self) -> MamlConfig {
        MamlConfig {
            inner_lr: self.inner_lr,
            inner_steps: self.inner_steps,
            order: if self.second_order { MamlOrder::Second } else { MamlOrder::First },
            loss: Loss::Mse,
            support_size: self.k,
            query_size: self.k,
            tasks_per_batch: self.tasks_per_batch,
            outer: AdamConfig::with_lr(self.outer_lr),
            seed: self.seed,
            threads: 0,
        }
    }

    /// The cache key for this configuration and `dataset`.
    pub fn cache_key(&self, dataset: &Dataset) -> Result<u64> {
        let text = format!("{}|{}|{}", PIPELINE_VERSION, dataset.fingerprint(), serde_json::to_string(self)?);
        Ok(fnv(text.as_bytes()))
    }
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The result of meta-training.
#[derive(Clone, Debug)]
pub struct MetaTrainingOutcome {
    /// The meta-learned initialization.
    pub mlp: Mlp,
    /// Whether it came from the cache.
    pub cached: bool,
    /// Where it is stored.
    pub path: PathBuf,
    /// Mean post-adaptation query loss over the last tenth of the iterations (NaN if cached).
    pub final_meta_loss: f64,
    /// Wall time of the training (0 if cached).
    pub seconds: f64,
}

/// Meta-trains on `dataset`, or loads the cached result from `cache_dir` if the inputs are
/// unchanged. Progress goes to stderr (a live bar on a terminal, a line per tenth otherwise).
pub fn meta_train(
    name: &str,
    dataset: &Dataset,
    config: &MetaTrainingConfig,
    cache_dir: &Path,
    progress: bool,
) -> Result<MetaTrainingOutcome> {
    let key = config.cache_key(dataset)?;
    let path = cache_dir.join(format!("{name}-meta-{key:016x}.safetensors"));
    if path.exists() {
        match io::load_with_metadata(&path) {
            Ok((mlp, meta))
                if meta.get("cache_key") == Some(&format!("{key:016x}"))
                    && mlp.architecture().sizes() == config.layer_sizes =>
            {
                if progress {
                    eprintln!("meta-training {name}: cached, loaded {}", path.display());
                }
                return Ok(MetaTrainingOutcome { mlp, cached: true, path, final_meta_loss: f64::NAN, seconds: 0.0 });
            }
            _ => {
                if progress {
                    eprintln!("meta-training {name}: cache entry {} unusable, training again", path.display());
                }
            }
        }
    }
    std::fs::create_dir_all(cache_dir).map_err(io_error(cache_dir))?;
    if dataset.input_dim != config.layer_sizes[0] || dataset.target_dim != *config.layer_sizes.last().unwrap_or(&0) {
        return Err(ExperimentError::from(InvalidSetting::new(
            "layer_sizes",
            format!(
                "{:?} do not map {} inputs to {} targets",
                config.layer_sizes, dataset.input_dim, dataset.target_dim
            ),
        )));
    }
    let mut mlp = Mlp::new(&config.layer_sizes, Activation::Relu, config.seed)?;
    let mut maml = Maml::new(mlp.architecture(), config.maml())?;
    let tasks: Vec<Samples<'_>> = dataset
        .tasks
        .iter()
        .filter(|t| t.inputs.len() / dataset.input_dim >= 2 * config.k)
        .map(|t| Samples::new(&t.inputs, &t.targets))
        .collect();
    if tasks.is_empty() {
        return Err(ExperimentError::Data(format!("no task of {name} has the {} samples MAML needs", 2 * config.k)));
    }
    let started = Instant::now();
    let tenth = (config.iterations / 10).max(1);
    let live = progress && std::io::stderr().is_terminal();
    let mut window = 0.0;
    let mut last_window = f64::NAN;
    let checkpoint = cache_dir.join(format!("{name}-meta-{key:016x}.checkpoint.safetensors"));
    for it in 1..=config.iterations {
        let report = maml.meta_step(&mut mlp, &tasks)?;
        window += report.query_loss;
        let bar_due = live && (it % 20 == 0 || it == config.iterations);
        if it % tenth == 0 || it == config.iterations {
            last_window = window / ((it - 1) % tenth + 1) as f64;
            window = 0.0;
            let meta = HashMap::from([
                ("iteration".to_string(), it.to_string()),
                ("cache_key".to_string(), format!("{key:016x}")),
            ]);
            io::save_with_metadata(&mlp, &checkpoint, &meta)?;
        }
        if progress && (bar_due || (!live && it % tenth == 0)) {
            let elapsed = started.elapsed().as_secs_f64();
            let eta = elapsed / it as f64 * (config.iterations - it) as f64;
            let filled = it * 30 / config.iterations;
            let line = format!(
                "meta-training {name} [{}{}] {it}/{} meta-loss {:.3e} elapsed {:.0}s ETA {:.0}s",
                "#".repeat(filled),
                "-".repeat(30 - filled),
                config.iterations,
                report.query_loss,
                elapsed,
                eta
            );
            if live {
                eprint!("\r{line}");
                let _ = std::io::stderr().flush();
            } else {
                eprintln!("{line}");
            }
        }
    }
    if live {
        eprintln!();
    }
    let seconds = started.elapsed().as_secs_f64();
    let meta = HashMap::from([
        ("cache_key".to_string(), format!("{key:016x}")),
        ("system".to_string(), name.to_string()),
        ("iterations".to_string(), config.iterations.to_string()),
        ("config".to_string(), serde_json::to_string(config)?),
        ("final_meta_loss".to_string(), format!("{last_window:e}")),
    ]);
    io::save_with_metadata(&mlp, &path, &meta)?;
    let _ = std::fs::remove_file(&checkpoint);
    if progress {
        eprintln!("meta-training {name}: trained in {seconds:.1} s, saved {}", path.display());
    }
    Ok(MetaTrainingOutcome { mlp, cached: false, path, final_meta_loss: last_window, seconds })
}

/// Loads a dataset from `cache_dir` under `key` (and [`PIPELINE_VERSION`]), or builds it with
/// `collect` and stores it. Returns the dataset and whether it came from the cache.
pub fn cached_dataset(
    name: &str,
    key: &str,
    cache_dir: &Path,
    progress: bool,
    collect: impl FnOnce() -> Result<Dataset>,
) -> Result<(Dataset, bool)> {
    let versioned = format!("{PIPELINE_VERSION}|{key}");
    let path = cache_dir.join(format!("{name}-data-{:016x}.safetensors", fnv(versioned.as_bytes())));
    if let Ok(d) = Dataset::load(&path) {
        if d.config == key {
            if progress {
                eprintln!(
                    "data {name}: cached, loaded {} ({} samples in {} tasks)",
                    path.display(),
                    d.total_samples(),
                    d.tasks.len()
                );
            }
            return Ok((d, true));
        }
    }
    let started = Instant::now();
    let d = collect()?;
    d.save(&path)?;
    if progress {
        eprintln!(
            "data {name}: collected {} samples in {} tasks in {:.1} s, saved {}",
            d.total_samples(),
            d.tasks.len(),
            started.elapsed().as_secs_f64(),
            path.display()
        );
    }
    Ok((d, false))
}
