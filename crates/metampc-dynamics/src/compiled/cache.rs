//! Compiling generated C into a shared library with the system C compiler, cached.
//!
//! The compiler is `settings.compiler`, else `$CC` (when set and not empty; it may carry
//! arguments, as in `CC="ccache gcc"`), else `cc`. Its identity is the output of
//! `<compiler> --version`. The flags are fixed, [`COMPILE_FLAGS`]:
//! - `-O3`: generated models are long straight-line arithmetic; full optimization is what
//!   makes them as fast as hand-written Rust. No `-ffast-math`: it would reorder the arithmetic
//!   (values would no longer match CasADi's own evaluation to rounding) and let the compiler
//!   assume no NaN, which would defeat the finiteness checks.
//! - `-fPIC`: code in a shared library must be position independent to be loaded anywhere.
//! - `-shared`: produce a shared library (`.so`), not an executable.
//! - `-lm`: the math library for `sin`, `sqrt`, ... (a linker input after the source, listed
//!   with the flags because it is part of the same fixed command).
//!
//! No `-march=native`: a cache directory may be shared by machines of different CPUs, which the
//! compiler's identity does not tell apart.
//!
//! The library lands in `cache_dir/<stem>-<key>.so`, where `key` is a 64-bit FNV-1a hash of the
//! source, the compiler's command and identity, and the flags: a new source, compiler or flag
//! set gets a new file, and an unchanged one is compiled once. Beside it,
//! `<stem>-<key>.so.check` records the key and the FNV-1a checksum of the library's bytes; a
//! library whose record is missing, names another key, or whose bytes do not match the checksum
//! (a truncated write, a file overwritten by another build, a corrupted disk) is compiled again.
//! Every file is written under a temporary name and renamed into place, so a reader never sees
//! a half-written library and a library already loaded by a process is never modified.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use metampc_core::InvalidSetting;
use metampc_core::files::{FNV_OFFSET, fnv1a_extend};

use super::CompiledModelError;
use crate::error::Result;

/// The fixed compiler flags (see the module docs for why each).
pub const COMPILE_FLAGS: [&str; 4] = ["-O3", "-fPIC", "-shared", "-lm"];

/// Version tag of the cache layout, part of every key.
const CACHE_FORMAT: &str = "metampc-compiled/1";

/// How much of the compiler's error output an error keeps.
const STDERR_KEPT: usize = 4000;

/// Where and with what to compile.
#[derive(Clone, Debug, PartialEq)]
pub struct CompileSettings {
    /// The cache directory (created if missing).
    pub cache_dir: PathBuf,
    /// The compiler command; `None`: `$CC` if set and not empty, else `cc`.
    pub compiler: Option<String>,
    /// Longest a compilation may take before it is stopped (seconds, > 0).
    pub timeout_seconds: f64,
}

impl CompileSettings {
    /// Compiling into `cache_dir` with the default compiler and a 10-minute limit.
    pub fn new(cache_dir: impl Into<PathBuf>) -> Self {
        Self { cache_dir: cache_dir.into(), compiler: None, timeout_seconds: 600.0 }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        if !(self.timeout_seconds > 0.0 && self.timeout_seconds.is_finite()) {
            return Err(
                InvalidSetting::value("timeout_seconds", self.timeout_seconds, "must be positive and finite").into()
            );
        }
        if self.compiler.as_deref().is_some_and(|c| c.split_whitespace().next().is_none()) {
            return Err(InvalidSetting::new("compiler", "is empty").into());
        }
        Ok(())
    }
}

/// A C compiler that answered `--version`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Compiler {
    /// The program and its leading arguments.
    pub command: Vec<String>,
    /// What `--version` printed.
    pub identity: String,
}

impl Compiler {
    /// The compiler `settings` name (see the module docs), checked by running `--version`.
    pub fn find(settings: &CompileSettings) -> Result<Self> {
        settings.validate()?;
        let text = match &settings.compiler {
            Some(c) => c.clone(),
            None => std::env::var("CC").ok().filter(|c| !c.trim().is_empty()).unwrap_or_else(|| "cc".to_string()),
        };
        let mut command: Vec<String> = text.split_whitespace().map(str::to_string).collect();
        // The compiler runs in a temporary directory: a relative path to it is made absolute.
        if command[0].contains(std::path::MAIN_SEPARATOR) && Path::new(&command[0]).is_relative() {
            if let Ok(cwd) = std::env::current_dir() {
                command[0] = cwd.join(&command[0]).display().to_string();
            }
        }
        let not_found = |reason: String| CompiledModelError::CompilerNotFound { compiler: text.clone(), reason };
        let output = Command::new(&command[0])
            .args(&command[1..])
            .arg("--version")
            .stdin(Stdio::null())
            .output()
            .map_err(|e| not_found(e.to_string()))?;
        if !output.status.success() {
            return Err(not_found(format!("`--version` exited with {}", output.status)).into());
        }
        let mut identity = String::from_utf8_lossy(&output.stdout).into_owned();
        identity.push_str(&String::from_utf8_lossy(&output.stderr));
        Ok(Self { command, identity })
    }

    /// The command as one string.
    pub fn display(&self) -> String {
        self.command.join(" ")
    }
}

/// A compiled library in the cache.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CompiledLibrary {
    /// The shared library.
    pub path: PathBuf,
    /// Whether it was compiled now (false: taken from the cache).
    pub rebuilt: bool,
}

/// 64-bit FNV-1a, continued from `hash`.
fn fnv(mut hash: u64, bytes: &[u8]) -> u64 {
    fnv1a_extend(&mut hash, bytes);
    hash
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> CompiledModelError + '_ {
    move |source| CompiledModelError::Io { path: path.to_path_buf(), source }
}

/// The cache key of `source` compiled by `compiler` with the fixed flags.
fn cache_key(source: &[u8], compiler: &Compiler) -> u64 {
    let mut h = fnv(FNV_OFFSET, CACHE_FORMAT.as_bytes());
    for part in [source, b"\0", compiler.display().as_bytes(), b"\0", compiler.identity.as_bytes(), b"\0"] {
        h = fnv(h, part);
    }
    for flag in COMPILE_FLAGS {
        h = fnv(fnv(h, flag.as_bytes()), b"\0");
    }
    h
}

fn checksum_of(path: &Path) -> Option<u64> {
    std::fs::read(path).ok().map(|bytes| fnv(FNV_OFFSET, &bytes))
}

fn record(key: u64, checksum: u64) -> String {
    format!("format={CACHE_FORMAT}\nkey={key:016x}\nchecksum={checksum:016x}\n")
}

/// Whether the library at `lib` is the intact build of `key`.
fn is_valid(lib: &Path, check: &Path, key: u64) -> bool {
    let Ok(stored) = std::fs::read_to_string(check) else { return false };
    match checksum_of(lib) {
        Some(sum) => stored == record(key, sum),
        None => false,
    }
}

/// A name unique to this process and call, for a temporary directory.
fn temporary(dir: &Path, name: &str, suffix: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(".{name}.{}.{n}.tmp{suffix}", std::process::id()))
}

/// Compiles `source` (C text) into `settings.cache_dir`, or returns the cached library of the
/// same source, compiler and flags if it is intact (module docs). `stem` starts the file
/// name (only ASCII letters, digits, `_` and `-` are kept). `interrupted` is polled about every
/// 20 ms while the compiler runs; when it returns true, the compiler is killed and
/// [`CompiledModelError::Interrupted`] returned.
pub fn compile_c(
    source: &[u8],
    stem: &str,
    settings: &CompileSettings,
    interrupted: &dyn Fn() -> bool,
) -> Result<CompiledLibrary> {
    let compiler = Compiler::find(settings)?;
    let stem: String = stem.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-').take(64).collect();
    let stem = if stem.is_empty() { "model".to_string() } else { stem };
    let dir = &settings.cache_dir;
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let key = cache_key(source, &compiler);
    let name = format!("{stem}-{key:016x}");
    let lib = dir.join(format!("{name}.so"));
    let check = dir.join(format!("{name}.so.check"));
    if is_valid(&lib, &check, key) {
        return Ok(CompiledLibrary { path: lib, rebuilt: false });
    }

    // Compiled in a private directory under fixed names, so that the library's bytes do not
    // depend on which process built it (the source's name is recorded in the library).
    let work = temporary(dir, &name, "");
    std::fs::create_dir(&work).map_err(io_error(&work))?;
    let c_file = work.join(format!("{stem}.c"));
    let so_tmp = work.join(format!("{stem}.so"));
    let check_tmp = work.join(format!("{stem}.so.check"));
    let result = (|| {
        std::fs::write(&c_file, source).map_err(io_error(&c_file))?;
        run_compiler(&compiler, &work, &stem, settings.timeout_seconds, interrupted)?;
        let sum = checksum_of(&so_tmp).ok_or_else(|| CompiledModelError::Io {
            path: so_tmp.clone(),
            source: std::io::Error::other("the compiler wrote no library"),
        })?;
        std::fs::write(&check_tmp, record(key, sum)).map_err(io_error(&check_tmp))?;
        // The library first, then its record: a reader between the two sees a record that
        // does not match and compiles again, never a record vouching for a stale file.
        std::fs::rename(&so_tmp, &lib).map_err(io_error(&lib))?;
        std::fs::rename(&check_tmp, &check).map_err(io_error(&check))?;
        Ok(CompiledLibrary { path: lib.clone(), rebuilt: true })
    })();
    let _ = std::fs::remove_dir_all(&work);
    result
}

/// Runs the compiler in `work` on `<name>.c`, writing `<name>.so`.
fn run_compiler(
    compiler: &Compiler,
    work: &Path,
    name: &str,
    timeout_seconds: f64,
    interrupted: &dyn Fn() -> bool,
) -> Result<()> {
    let c_file = work.join(format!("{name}.c"));
    let mut child = Command::new(&compiler.command[0])
        .args(&compiler.command[1..])
        .args(&COMPILE_FLAGS[..3])
        .arg("-o")
        .arg(format!("{name}.so"))
        .arg(format!("{name}.c"))
        .arg(COMPILE_FLAGS[3])
        .current_dir(work)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| CompiledModelError::CompilerNotFound { compiler: compiler.display(), reason: e.to_string() })?;
    // The error output is read on a thread so that a chatty compiler cannot block on a full pipe.
    let mut stderr = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        if let Some(s) = stderr.as_mut() {
            let _ = s.read_to_end(&mut text);
        }
        text
    });
    let start = Instant::now();
    let limit = Duration::from_secs_f64(timeout_seconds);
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => {}
            Err(e) => return Err(io_error(&c_file)(e).into()),
        }
        let stop = if interrupted() {
            Some(CompiledModelError::Interrupted)
        } else if start.elapsed() > limit {
            Some(CompiledModelError::CompileTimeout { compiler: compiler.display(), seconds: timeout_seconds })
        } else {
            None
        };
        if let Some(e) = stop {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e.into());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = reader.join().unwrap_or_default();
    if !status.success() {
        let text = String::from_utf8_lossy(&text);
        let start = text.len().saturating_sub(STDERR_KEPT);
        let start = (start..text.len()).find(|&i| text.is_char_boundary(i)).unwrap_or(text.len());
        return Err(CompiledModelError::CompileFailed {
            compiler: compiler.display(),
            name: name.to_string(),
            status: status.to_string(),
            stderr: text[start..].to_string(),
        }
        .into());
    }
    Ok(())
}
