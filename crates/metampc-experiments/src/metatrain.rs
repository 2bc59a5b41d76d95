//! The meta-training pipeline: MAML over a [`Dataset`], with a progress bar, checkpoints and a
//! cache.
//!
//! The cache key is a hash of everything the result depends on: the dataset's fingerprint, the
//! training settings, the pipeline's version and a hash of the code that computes it
//! ([`MAML_CODE`]; the data's own key holds [`DATA_CODE`](crate::dataset::DATA_CODE)): weights
//! made by older code are never reused. Re-running with the same inputs loads the
//! cached weights instead of training again (and says so); any change retrains.
//!
//! Every tenth of the run a checkpoint is written beside the cache entry (atomically: a file
//! that is there is whole): the weights, the outer Adam's moments and step count, the iteration
//! and the loss window, under the same cache key. The task sampling is a function of the seed
//! and the iteration, so that is the whole state of the run: an interrupted training started
//! again resumes from its last checkpoint and ends bitwise equal to an uninterrupted one. A
//! checkpoint of other inputs, or one that does not read back intact, is reported and ignored.
//!
//! The network can be meta-trained in `f32` ([`MetaTrainingConfig::network_dtype`]): the
//! dataset is rounded to `f32` once, and the initialization, the MAML steps and the outer Adam
//! all compute in `f32` from the same seed. The setting is left out of the configuration's JSON
//! when it is `float64`, so the keys of `f64` trainings are those of before it existed, and an
//! `f32` training never shares an entry with an `f64` one. The weights are stored as F32 tensors
//! and handed out widened to `f64` ([`MetaTrainingOutcome::mlp`]), which is exact: an `f32`
//! controller narrows them back to the same bits. Checkpoints hold the `f32` state widened
//! likewise, so a resumed `f32` run also ends bitwise equal to an uninterrupted one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use metampc_core::Dtype as NetworkDtype;
use metampc_core::files::fnv1a;
use metampc_core::{InvalidSetting, Real};
use metampc_nn::{Activation, AdamConfig, Loss, Maml, MamlConfig, MamlOrder, Mlp, Samples, TaskSplit, io};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, PIPELINE_VERSION};
use crate::error::{ExperimentError, Result, io_error};
use crate::progress::Progress;

/// A hash of the code that meta-trains (network, MAML, training loop), comments left out.
pub const MAML_CODE: &str = env!("METAMPC_MAML_CODE");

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
    /// How each task's support and query samples are drawn: at random over the task's pool
    /// (the paper's), or as consecutive windows of one episode (`{"consecutive": {"episode_len":
    /// 500}}` for the quadrotor's 10 s episodes at 50 Hz).
    #[serde(default)]
    pub split: TaskSplit,
    /// The dtype the network is meta-trained in: `"float64"` (the default; then left out of the
    /// JSON, so the cache key is as before the setting existed) or `"float32"`.
    #[serde(default, skip_serializing_if = "NetworkDtype::is_float64")]
    pub network_dtype: NetworkDtype,
}

impl MetaTrainingConfig {
    pub(crate) fn maml(&self) -> MamlConfig {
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
            split: self.split,
        }
    }

    /// The cache key for this configuration and `dataset`.
    pub fn cache_key(&self, dataset: &Dataset) -> Result<u64> {
        let text = format!("{PIPELINE_VERSION}|{MAML_CODE}|{}|{}", dataset.fingerprint(), serde_json::to_string(self)?);
        Ok(fnv1a(text.as_bytes()))
    }
}

/// The result of meta-training.
#[derive(Clone, Debug)]
pub struct MetaTrainingOutcome {
    /// The meta-learned initialization (an `f32` training's widened to `f64`, exactly).
    pub mlp: Mlp,
    /// Whether it came from the cache.
    pub cached: bool,
    /// Where it is stored.
    pub path: PathBuf,
    /// Mean post-adaptation query loss over the last tenth of the iterations (NaN if cached).
    pub final_meta_loss: f64,
    /// Wall time of the training (0 if cached).
    pub seconds: f64,
    /// The iteration a checkpoint of an interrupted run resumed from, if one did.
    pub resumed_from: Option<usize>,
}

/// Value of the `format` metadata key of a checkpoint.
pub const CHECKPOINT_FORMAT: &str = "metampc-maml-checkpoint/1";

/// The state of an unfinished meta-training.
struct Checkpoint {
    iteration: usize,
    params: Vec<f64>,
    exp_avg: Vec<f64>,
    exp_avg_sq: Vec<f64>,
    adam_steps: u64,
    last_window: f64,
}

impl Checkpoint {
    fn save(&self, path: &Path, key: u64, sizes: &[usize]) -> Result<()> {
        let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let buffers =
            [("params", le(&self.params)), ("exp_avg", le(&self.exp_avg)), ("exp_avg_sq", le(&self.exp_avg_sq))];
        let bad = |e: safetensors::SafeTensorError| ExperimentError::Data(e.to_string());
        let mut views = Vec::with_capacity(buffers.len());
        for (name, bytes) in &buffers {
            views.push((name.to_string(), TensorView::new(Dtype::F64, vec![bytes.len() / 8], bytes).map_err(bad)?));
        }
        let all: Vec<u8> = buffers.iter().flat_map(|(_, b)| b.iter().copied()).collect();
        let metadata = HashMap::from([
            ("format".to_string(), CHECKPOINT_FORMAT.to_string()),
            ("cache_key".to_string(), format!("{key:016x}")),
            ("layer_sizes".to_string(), serde_json::to_string(sizes)?),
            ("iteration".to_string(), self.iteration.to_string()),
            ("adam_steps".to_string(), self.adam_steps.to_string()),
            ("last_window".to_string(), format!("{:016x}", self.last_window.to_bits())),
            ("checksum".to_string(), format!("{:016x}", fnv1a(&all))),
        ]);
        let bytes = safetensors::serialize(views, Some(metadata)).map_err(bad)?;
        Ok(metampc_core::files::replace_file(path, &bytes)?)
    }

    /// The checkpoint at `path` if it is one of this run (`key`, `sizes`) and reads back
    /// intact; otherwise why not.
    fn load(path: &Path, key: u64, sizes: &[usize]) -> std::result::Result<Self, String> {
        let bytes = metampc_core::files::read_file(path).map_err(|e| e.to_string())?;
        let st = SafeTensors::deserialize(&bytes).map_err(|e| e.to_string())?;
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| e.to_string())?;
        let meta = header.metadata().clone().unwrap_or_default();
        let get = |k: &str| meta.get(k).cloned().ok_or_else(|| format!("no `{k}` in its metadata"));
        if get("format")? != CHECKPOINT_FORMAT {
            return Err("not a meta-training checkpoint".into());
        }
        let sizes_json = serde_json::to_string(sizes).map_err(|e| e.to_string())?;
        if get("cache_key")? != format!("{key:016x}") || get("layer_sizes")? != sizes_json {
            return Err("a checkpoint of other data or settings".into());
        }
        let p: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        let mut all = Vec::with_capacity(3 * 8 * p);
        let mut tensor = |name: &str| -> std::result::Result<Vec<f64>, String> {
            let t = st.tensor(name).map_err(|e| format!("{name}: {e}"))?;
            if t.dtype() != Dtype::F64 || t.shape() != [p] {
                return Err(format!("{name}: expected {p} f64 values, got {:?} {:?}", t.dtype(), t.shape()));
            }
            all.extend_from_slice(t.data());
            Ok(t.data().chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
        };
        let (params, exp_avg, exp_avg_sq) = (tensor("params")?, tensor("exp_avg")?, tensor("exp_avg_sq")?);
        if get("checksum")? != format!("{:016x}", fnv1a(&all)) {
            return Err("its checksum does not match its contents".into());
        }
        let number = |k: &str| get(k)?.parse::<u64>().map_err(|e| format!("{k}: {e}"));
        let last_window = u64::from_str_radix(&get("last_window")?, 16).map_err(|e| format!("last_window: {e}"))?;
        Ok(Self {
            iteration: number("iteration")? as usize,
            params,
            exp_avg,
            exp_avg_sq,
            adam_steps: number("adam_steps")?,
            last_window: f64::from_bits(last_window),
        })
    }
}

/// Meta-trains on `dataset`, or loads the cached result from `cache_dir` if the inputs are
/// unchanged. The iterations and the meta-loss go to `progress` (a hundred updates a run).
pub fn meta_train(
    name: &str,
    dataset: &Dataset,
    config: &MetaTrainingConfig,
    cache_dir: &Path,
    progress: &dyn Progress,
) -> Result<MetaTrainingOutcome> {
    config.validate()?;
    let key = config.cache_key(dataset)?;
    let path = cache_dir.join(format!("{name}-meta-{key:016x}.safetensors"));
    if path.exists() {
        match io::load_with_metadata(&path) {
            Ok((mlp, meta))
                if meta.get("cache_key") == Some(&format!("{key:016x}"))
                    && mlp.architecture().sizes() == config.layer_sizes =>
            {
                progress.message(&format!("meta-training {name}: cached, loaded {}", path.display()));
                return Ok(MetaTrainingOutcome {
                    mlp,
                    cached: true,
                    path,
                    final_meta_loss: f64::NAN,
                    seconds: 0.0,
                    resumed_from: None,
                });
            }
            Ok(_) => progress.message(&format!(
                "warning: meta-training {name}: cache entry {} is of other settings, training again",
                path.display()
            )),
            Err(e) => progress.message(&format!(
                "warning: meta-training {name}: cache entry {} unusable ({e}), training again",
                path.display()
            )),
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
    match config.network_dtype {
        NetworkDtype::Float64 => train::<f64>(name, dataset, config, key, path, cache_dir, progress),
        NetworkDtype::Float32 => train::<f32>(name, dataset, config, key, path, cache_dir, progress),
    }
}

/// `values` rounded to `T` (a copy for `f64`).
fn rounded<T: Real>(values: &[f64]) -> Vec<T> {
    values.iter().map(|&v| T::from_f64(v)).collect()
}

/// The training of [`meta_train`] in `T`, saved to `path` under `key`.
fn train<T: Real>(
    name: &str,
    dataset: &Dataset,
    config: &MetaTrainingConfig,
    key: u64,
    path: PathBuf,
    cache_dir: &Path,
    progress: &dyn Progress,
) -> Result<MetaTrainingOutcome> {
    let mut mlp = Mlp::<T>::new(&config.layer_sizes, Activation::Relu, config.seed)?;
    let mut maml = Maml::new(mlp.architecture(), config.maml())?;
    let samples: Vec<(Vec<T>, Vec<T>)> = dataset
        .tasks
        .iter()
        .filter(|t| t.inputs.len() / dataset.input_dim >= 2 * config.k)
        .map(|t| (rounded(&t.inputs), rounded(&t.targets)))
        .collect();
    let tasks: Vec<Samples<'_, T>> = samples.iter().map(|(x, y)| Samples::new(x, y)).collect();
    if tasks.is_empty() {
        return Err(ExperimentError::Data(format!("no task of {name} has the {} samples MAML needs", 2 * config.k)));
    }
    let started = Instant::now();
    let tenth = (config.iterations / 10).max(1);
    let mut window = 0.0;
    let mut last_window = f64::NAN;
    let checkpoint = cache_dir.join(format!("{name}-meta-{key:016x}.checkpoint.safetensors"));
    let mut resumed_from = None;
    if checkpoint.exists() {
        match Checkpoint::load(&checkpoint, key, &config.layer_sizes) {
            Ok(c) if c.iteration < config.iterations => {
                mlp.set_params(&rounded(&c.params))?;
                maml.resume(c.iteration as u64, &rounded(&c.exp_avg), &rounded(&c.exp_avg_sq), c.adam_steps)?;
                last_window = c.last_window;
                resumed_from = Some(c.iteration);
                progress.message(&format!(
                    "meta-training {name}: resuming from the checkpoint at iteration {}",
                    c.iteration
                ));
            }
            Ok(_) => {}
            Err(why) => {
                progress
                    .message(&format!("meta-training {name}: ignoring checkpoint {} ({why})", checkpoint.display()));
            }
        }
    }
    let stage = format!("meta-training {name}");
    let report_every = (config.iterations / 100).max(1);
    for it in resumed_from.map_or(1, |i| i + 1)..=config.iterations {
        // Stopping leaves the last checkpoint (a tenth of the run at most behind) to resume from.
        progress.interrupt().check()?;
        let report = maml.meta_step(&mut mlp, &tasks)?;
        window += report.query_loss;
        if it % report_every == 0 || it == config.iterations {
            let (done, total) = (it as u64, config.iterations as u64);
            progress.update(&stage, done, total, &[("meta-loss", report.query_loss)]);
        }
        if it % tenth == 0 || it == config.iterations {
            last_window = window / ((it - 1) % tenth + 1) as f64;
            window = 0.0;
            if it < config.iterations {
                let (exp_avg, exp_avg_sq) = maml.outer_optimizer().moments();
                let widened = |v: &[T]| v.iter().map(|x| x.to_f64()).collect();
                let state = Checkpoint {
                    iteration: it,
                    params: widened(mlp.params()),
                    exp_avg: widened(exp_avg),
                    exp_avg_sq: widened(exp_avg_sq),
                    adam_steps: maml.outer_optimizer().steps(),
                    last_window,
                };
                state.save(&checkpoint, key, &config.layer_sizes)?;
            }
        }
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
    progress.message(&format!("meta-training {name}: trained in {seconds:.1} s, saved {}", path.display()));
    let mlp = mlp.to_dtype::<f64>()?;
    Ok(MetaTrainingOutcome { mlp, cached: false, path, final_meta_loss: last_window, seconds, resumed_from })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::TaskSamples;

    fn dataset(value: f64) -> Dataset {
        Dataset {
            system: "test".into(),
            input_dim: 1,
            target_dim: 1,
            tasks: vec![TaskSamples { description: String::new(), inputs: vec![value; 4], targets: vec![1.0; 4] }],
            config: "{}".into(),
        }
    }

    #[test]
    fn the_cache_key_changes_with_every_input_and_only_with_them() {
        let config = small_config();
        let key = config.cache_key(&dataset(0.5)).unwrap();
        assert_eq!(key, config.clone().cache_key(&dataset(0.5)).unwrap(), "the same inputs, the same key");
        let variants = [
            MetaTrainingConfig { seed: 1, ..config.clone() },
            MetaTrainingConfig { iterations: config.iterations + 1, ..config.clone() },
            MetaTrainingConfig { inner_lr: config.inner_lr * 2.0, ..config.clone() },
            MetaTrainingConfig { outer_lr: config.outer_lr * 2.0, ..config.clone() },
            MetaTrainingConfig { k: config.k + 1, ..config.clone() },
            MetaTrainingConfig { second_order: !config.second_order, ..config.clone() },
            MetaTrainingConfig { layer_sizes: vec![1, 16, 1], ..config.clone() },
        ];
        for other in variants {
            assert_ne!(other.cache_key(&dataset(0.5)).unwrap(), key, "{other:?}");
        }
        assert_ne!(config.cache_key(&dataset(0.25)).unwrap(), key, "another dataset, another key");
    }

    /// `float64` is left out of the JSON, so every `f64` key is the one of before the setting
    /// existed; `float32` enters it, so `f32` inits never share a cache entry with `f64` ones.
    #[test]
    fn the_network_dtype_enters_the_key_only_when_it_is_not_the_default() {
        let config = small_config();
        let json = serde_json::to_string(&config).unwrap();
        assert!(!json.contains("network_dtype"), "{json}");
        let back: MetaTrainingConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back.network_dtype, NetworkDtype::Float64);
        let single = MetaTrainingConfig { network_dtype: NetworkDtype::Float32, ..config.clone() };
        let json32 = serde_json::to_string(&single).unwrap();
        assert!(json32.ends_with(r#","network_dtype":"float32"}"#), "{json32}");
        assert_eq!(serde_json::from_str::<MetaTrainingConfig>(&json32).unwrap(), single);
        assert_ne!(single.cache_key(&dataset(0.5)).unwrap(), config.cache_key(&dataset(0.5)).unwrap());

        let study = crate::paper::PaperConfig::default();
        let whole = serde_json::to_string(&study).unwrap();
        assert!(!whole.contains("network_dtype"), "the default study's JSON is unchanged");
        assert_eq!(study.clone().with_network_dtype(NetworkDtype::Float64), study);
        let study32 = serde_json::to_string(&study.with_network_dtype(NetworkDtype::Float32)).unwrap();
        // Four meta-trainings, the Van der Pol experiment and the three robot experiments.
        assert_eq!(study32.matches(r#""network_dtype":"float32""#).count(), 8, "{study32}");
    }

    fn small_config() -> MetaTrainingConfig {
        MetaTrainingConfig { layer_sizes: vec![1, 8, 1], k: 2, ..crate::paper::PaperConfig::default().vdp_meta }
    }
}
