//! An interrupted meta-training resumes from its last checkpoint and ends bitwise equal to an
//! uninterrupted one; a checkpoint of other settings, or a corrupt one, is ignored.
//!
//! The interruption is real: the test runs this test binary again as a child process doing the
//! training (`child_meta_training`, a no-op unless the parent sets its environment variable),
//! kills it once the first checkpoint is on disk, and resumes in this process. The same holds for
//! a training in `f32`, whose checkpoints hold its state widened to `f64`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use metampc::experiments::dataset::{Dataset, VanDerPolCollection, collect_van_der_pol};
use metampc::experiments::metatrain::{MetaTrainingConfig, MetaTrainingOutcome, meta_train};
use metampc::experiments::progress::Quiet;
use metampc::nn::{Dtype, TaskSplit};

const CHILD_CACHE: &str = "METAMPC_RESUME_CHILD_CACHE";
/// The dtype the child trains in (`float64` if unset).
const CHILD_DTYPE: &str = "METAMPC_RESUME_CHILD_DTYPE";

fn data() -> Dataset {
    collect_van_der_pol(&VanDerPolCollection { duration: 4.0, ..VanDerPolCollection::default() }).unwrap()
}

fn config() -> MetaTrainingConfig {
    config_in(Dtype::Float64)
}

fn config_in(network_dtype: Dtype) -> MetaTrainingConfig {
    MetaTrainingConfig {
        layer_sizes: vec![2, 32, 32, 1],
        inner_lr: 1e-2,
        outer_lr: 1e-3,
        iterations: 4_000,
        k: 20,
        tasks_per_batch: 4,
        inner_steps: 1,
        second_order: true,
        seed: 5,
        split: TaskSplit::Random,
        network_dtype,
    }
}

fn train(cache: &Path) -> MetaTrainingOutcome {
    train_in(cache, Dtype::Float64)
}

fn train_in(cache: &Path, dtype: Dtype) -> MetaTrainingOutcome {
    meta_train("resume", &data(), &config_in(dtype), cache, &Quiet).unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn checkpoint_in(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .find(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.ends_with(".checkpoint.safetensors")))
}

/// The child's side: trains into the directory the parent names (and is killed midway).
#[test]
fn child_meta_training() {
    if let Ok(dir) = std::env::var(CHILD_CACHE) {
        let dtype = std::env::var(CHILD_DTYPE).ok().and_then(|name| Dtype::from_name(&name));
        train_in(Path::new(&dir), dtype.unwrap_or_default());
    }
}

/// Runs the training in a child process and kills it once its first checkpoint is on disk.
fn interrupted_run(dir: &Path) -> PathBuf {
    interrupted_run_in(dir, Dtype::Float64)
}

fn interrupted_run_in(dir: &Path, dtype: Dtype) -> PathBuf {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "resume::child_meta_training", "--nocapture", "--test-threads", "1"])
        .env(CHILD_CACHE, dir)
        .env(CHILD_DTYPE, dtype.name())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let checkpoint = loop {
        if let Some(p) = checkpoint_in(dir) {
            break p;
        }
        assert!(child.try_wait().unwrap().is_none(), "the child finished before its first checkpoint");
        assert!(started.elapsed() < Duration::from_secs(120), "no checkpoint after 120 s");
        std::thread::sleep(Duration::from_millis(2));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    checkpoint
}

#[test]
fn an_interrupted_training_resumes_to_the_same_weights() {
    let whole = train(&fresh_dir("whole"));
    assert!(whole.resumed_from.is_none());
    let dir = fresh_dir("interrupted");
    interrupted_run(&dir);
    let resumed = train(&dir);
    let from = resumed.resumed_from.expect("the second run resumed from the checkpoint");
    assert!(from > 0 && from < config().iterations, "resumed from iteration {from}");
    assert!(resumed.mlp.params() == whole.mlp.params(), "resumed from {from}: the weights differ");
    assert_eq!(resumed.final_meta_loss.to_bits(), whole.final_meta_loss.to_bits());
    assert!(checkpoint_in(&dir).is_none(), "the checkpoint is removed once the training is done");
}

#[test]
fn an_interrupted_f32_training_resumes_to_the_same_weights() {
    let whole = train_in(&fresh_dir("whole-f32"), Dtype::Float32);
    let dir = fresh_dir("interrupted-f32");
    interrupted_run_in(&dir, Dtype::Float32);
    let resumed = train_in(&dir, Dtype::Float32);
    let from = resumed.resumed_from.expect("the second run resumed from the checkpoint");
    assert!(resumed.mlp.params() == whole.mlp.params(), "resumed from {from}: the weights differ");
    assert_eq!(resumed.final_meta_loss.to_bits(), whole.final_meta_loss.to_bits());
    // The weights are f32 numbers, stored as F32 tensors (4 bytes a weight, and a header).
    assert!(whole.mlp.params().iter().all(|&w| f64::from(w as f32) == w));
    let stored = std::fs::read(&whole.path).unwrap();
    assert!(stored.len() < 8 * whole.mlp.params().len(), "{} bytes", stored.len());
    assert_eq!(metampc::nn::io::from_bytes_as::<f32>(&stored).unwrap().0, whole.mlp.to_dtype::<f32>().unwrap());
}

#[test]
fn foreign_or_corrupt_checkpoints_are_ignored() {
    // A corrupt file where this run's checkpoint would be.
    let whole = train(&fresh_dir("reference"));
    let dir = fresh_dir("corrupt");
    let key = config().cache_key(&data()).unwrap();
    std::fs::write(dir.join(format!("resume-meta-{key:016x}.checkpoint.safetensors")), b"not a checkpoint").unwrap();
    let out = train(&dir);
    assert!(out.resumed_from.is_none());
    assert!(out.mlp.params() == whole.mlp.params());
    // A real checkpoint of other settings, under the name of this run's.
    let stale = interrupted_run(&fresh_dir("other"));
    let mut shifted = config();
    shifted.outer_lr = 2e-3;
    let dir = fresh_dir("foreign");
    let key = shifted.cache_key(&data()).unwrap();
    std::fs::copy(&stale, dir.join(format!("resume-meta-{key:016x}.checkpoint.safetensors"))).unwrap();
    let out = meta_train("resume", &data(), &shifted, &dir, &Quiet).unwrap();
    assert!(out.resumed_from.is_none(), "a checkpoint of other settings is not loaded");
    let reference = meta_train("resume", &data(), &shifted, &fresh_dir("shifted"), &Quiet).unwrap();
    assert!(out.mlp.params() == reference.mlp.params());
}
