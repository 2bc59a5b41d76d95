//! A reduced study for the integration tests: fewer trials, episodes and meta-iterations than
//! the paper, its own cache in the test target directory.

#![allow(dead_code, missing_docs)]

use std::path::PathBuf;

use metampc::experiments::paper::PaperConfig;

pub fn cache_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("metampc-test-cache")
}

pub fn reduced() -> PaperConfig {
    let mut c = PaperConfig::default();
    c.vdp_meta.iterations = 3_000;
    c.vdp.trials = 3;
    c.cartpole_data.episodes_per_task = 2;
    c.cartpole_meta.iterations = 3_000;
    c.cartpole.trials = 12;
    c.quadrotor_data.episodes_per_task = 1;
    c.quadrotor_meta.iterations = 3_000;
    c.quadrotor_stabilization.trials = 6;
    c.quadrotor_tracking.trials = 3;
    c
}
