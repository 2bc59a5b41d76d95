//! The cache keys cover the code that computes what they cache: a dataset or weights made by
//! other code (a key without the build's code hash) is never loaded, only one made by this
//! build is.

use std::path::PathBuf;

use metampc::experiments::dataset::{DATA_CODE, PIPELINE_VERSION, cached_dataset};
use metampc::experiments::dataset::{Dataset, TaskSamples};
use metampc::experiments::metatrain::{MAML_CODE, MetaTrainingConfig};
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::progress::Quiet;

/// FNV-1a, written out here as the reference for the key's hash.
fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn dataset(config: &str, value: f64) -> Dataset {
    Dataset {
        system: "test".into(),
        input_dim: 1,
        target_dim: 1,
        tasks: vec![TaskSamples { description: String::new(), inputs: vec![value; 4], targets: vec![value; 4] }],
        config: config.into(),
    }
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("metampc-cache-keys-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn the_code_hashes_are_those_of_this_build() {
    for code in [DATA_CODE, MAML_CODE] {
        assert_eq!(code.len(), 16, "{code}");
        assert!(code.chars().all(|c| c.is_ascii_hexdigit()), "{code}");
    }
    assert_ne!(DATA_CODE, MAML_CODE);
}

#[test]
fn a_dataset_of_other_code_is_collected_again() {
    let dir = fresh_dir("data");
    let key = r#"{"episodes":1}"#;
    // What the same settings gave before the key covered the code: a file under the old name.
    let stale = dir.join(format!("t-data-{:016x}.safetensors", fnv(format!("{PIPELINE_VERSION}|{key}").as_bytes())));
    dataset(key, 1.0).save(&stale).unwrap();
    let (d, cached) = cached_dataset("t", key, &dir, &Quiet, || Ok(dataset(key, 2.0))).unwrap();
    assert!(!cached);
    assert_eq!(d.tasks[0].inputs[0], 2.0);
    // This build's entry is reused.
    let (d, cached) = cached_dataset("t", key, &dir, &Quiet, || panic!("must load the cache")).unwrap();
    assert!(cached);
    assert_eq!(d.tasks[0].inputs[0], 2.0);
    let fresh = dir
        .join(format!("t-data-{:016x}.safetensors", fnv(format!("{PIPELINE_VERSION}|{DATA_CODE}|{key}").as_bytes())));
    assert!(fresh.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_weights_key_holds_the_code_hash() {
    let config = MetaTrainingConfig { layer_sizes: vec![1, 8, 1], k: 2, ..PaperConfig::default().vdp_meta };
    let d = dataset("{}", 1.0);
    let text =
        format!("{PIPELINE_VERSION}|{MAML_CODE}|{}|{}", d.fingerprint(), serde_json::to_string(&config).unwrap());
    assert_eq!(config.cache_key(&d).unwrap(), fnv(text.as_bytes()));
    let without_code = format!("{PIPELINE_VERSION}|{}|{}", d.fingerprint(), serde_json::to_string(&config).unwrap());
    assert_ne!(config.cache_key(&d).unwrap(), fnv(without_code.as_bytes()));
}
