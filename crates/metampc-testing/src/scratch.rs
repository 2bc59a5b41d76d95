//! A scratch directory per test binary and process, for files a test writes.

use std::path::PathBuf;

/// `<temp>/metampc-<tag>-<pid>`, created.
pub fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("metampc-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `name` in [`scratch_dir`]`(tag)`.
pub fn scratch_path(tag: &str, name: &str) -> PathBuf {
    scratch_dir(tag).join(name)
}
