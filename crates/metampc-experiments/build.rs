//! Hashes the code that determines the cached datasets and meta-learned weights, so that the
//! cache keys change whenever that code does (docs/decisions.md, "Cache keys cover the code").
//! Comments and blank lines are left out: a doc change does not retrain.

use std::fs;
use std::path::{Path, PathBuf};

/// FNV-1a, as the cache keys use.
fn fnv(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

/// The `.rs` files under `dir` (recursively) in a fixed order.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The hash of the code lines of `files`, relative to `root` (so the checkout's place does
/// not matter).
fn code_hash(root: &Path, files: &[PathBuf]) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325;
    for file in files {
        println!("cargo:rerun-if-changed={}", file.display());
        let Ok(text) = fs::read_to_string(file) else { continue };
        fnv(&mut hash, file.strip_prefix(root).unwrap_or(file).to_string_lossy().as_bytes());
        for line in text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with("//")) {
            fnv(&mut hash, line.as_bytes());
            fnv(&mut hash, b"\n");
        }
    }
    hash
}

fn main() {
    let here = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let crates = here.parent().expect("crates/").to_path_buf();
    let files = |crate_dirs: &[&str], own: &[&str]| {
        let mut out = Vec::new();
        for c in crate_dirs {
            let dir = crates.join(c).join("src");
            println!("cargo:rerun-if-changed={}", dir.display());
            sources(&dir, &mut out);
        }
        out.extend(own.iter().map(|f| here.join("src").join(f)));
        out
    };
    // The data: the plants, models and nominal MPC that collect it, and the labels.
    let data = files(
        &["metampc-core", "metampc-dynamics", "metampc-mpc", "metampc-sim", "metampc-adapt"],
        &["dataset.rs", "systems.rs"],
    );
    // The weights: the network, MAML, and the training loop (the data enter by fingerprint).
    let maml = files(&["metampc-core", "metampc-nn"], &["metatrain.rs"]);
    println!("cargo:rustc-env=METAMPC_DATA_CODE={:016x}", code_hash(&crates, &data));
    println!("cargo:rustc-env=METAMPC_MAML_CODE={:016x}", code_hash(&crates, &maml));
}
