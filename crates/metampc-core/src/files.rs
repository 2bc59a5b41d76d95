//! Saving files so that a file that is there is whole, and nothing but regular files is replaced.
//!
//! [`replace_file`] writes the bytes to a fresh temporary file beside the target (created with
//! `create_new`, so it never follows or truncates an existing node) and renames it over the
//! target. The target must be a regular file or absent: renaming over a character device, a
//! directory or a socket would replace the node itself (`/dev/null` turned into a weights file),
//! so those are refused with [`FileError::NotRegularFile`] before anything is written. On any
//! failure the temporary file is removed: no `*.tmp` is left behind.
//!
//! The checksum every metampc file carries is [`fnv1a`] (64-bit FNV-1a) over its payload bytes.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a file could not be saved.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The target exists and is not a regular file (a directory, a device, a socket, a FIFO).
    #[error("refusing to replace {path}: it is a {kind}, not a regular file")]
    NotRegularFile {
        /// The target.
        path: String,
        /// What it is.
        kind: &'static str,
    },
    /// A file larger than [`crate::limits::MAX_FILE_BYTES`].
    #[error("{path}: {bytes} bytes exceed the limit MAX_FILE_BYTES = {max} (see metampc_core::limits)")]
    TooLarge {
        /// The file.
        path: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        max: u64,
    },
    /// The file system refused.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file involved.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// What kind of node `meta` describes, for the error message.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "character device";
        }
        if t.is_block_device() {
            return "block device";
        }
        if t.is_fifo() {
            return "FIFO";
        }
        if t.is_socket() {
            return "socket";
        }
    }
    "special file"
}

/// `Err` unless `path` is absent or (through symlinks) a regular file.
pub fn check_replaceable(path: &Path) -> Result<(), FileError> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.is_file() => Ok(()),
        Ok(meta) => Err(FileError::NotRegularFile { path: path.display().to_string(), kind: kind_of(&meta) }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(FileError::Io { path: path.display().to_string(), source }),
    }
}

/// Writes `bytes` to `path` atomically (see the module docs): a reader sees the old file or the
/// new one, never a part; a target that is not a regular file is refused; a failure leaves no
/// temporary file.
pub fn replace_file(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    check_replaceable(path)?;
    let tmp = temporary_sibling(path);
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |source| FileError::Io { path: p, source }
    };
    let written = (|| {
        let mut file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        file.write_all(bytes)?;
        file.flush()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&tmp)(e));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(path)(e));
    }
    Ok(())
}

/// Reads the regular file at `path` whole, refusing another kind of node (reading
/// `/dev/zero` would never end) and a file above [`crate::limits::MAX_FILE_BYTES`].
pub fn read_file(path: &Path) -> Result<Vec<u8>, FileError> {
    use std::io::Read;
    let io = |source| FileError::Io { path: path.display().to_string(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(FileError::NotRegularFile { path: path.display().to_string(), kind: kind_of(&meta) });
    }
    let max = crate::limits::MAX_FILE_BYTES;
    if meta.len() > max {
        return Err(FileError::TooLarge { path: path.display().to_string(), bytes: meta.len(), max });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // `take` guards against a file that grows while it is read.
    file.take(max + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(FileError::TooLarge { path: path.display().to_string(), bytes: bytes.len() as u64, max });
    }
    Ok(bytes)
}

/// A name beside `path` that no other writer uses: `.{name}.{pid}.{n}.tmp`.
fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "file".into());
    let tmp = format!(".{name}.{}.{n}.tmp", std::process::id());
    match path.parent() {
        Some(parent) => parent.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// 64-bit FNV-1a of `bytes`: the payload checksum of metampc's files.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut hash = FNV_OFFSET;
    fnv1a_extend(&mut hash, bytes);
    hash
}

/// FNV-1a's initial state.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Feeds `bytes` into a running FNV-1a `hash` (start from [`FNV_OFFSET`]).
pub fn fnv1a_extend(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("metampc-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn replaces_regular_files_and_leaves_no_temporary() {
        let dir = scratch("regular");
        let path = dir.join("a.bin");
        replace_file(&path, b"one").unwrap();
        replace_file(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_directories_and_devices() {
        let dir = scratch("special");
        let target = dir.join("sub");
        std::fs::create_dir(&target).unwrap();
        let e = replace_file(&target, b"x").unwrap_err();
        assert!(matches!(e, FileError::NotRegularFile { kind: "directory", .. }), "{e}");
        assert!(target.is_dir());
        #[cfg(unix)]
        {
            let e = replace_file(Path::new("/dev/null"), b"x").unwrap_err();
            assert!(matches!(e, FileError::NotRegularFile { kind: "character device", .. }), "{e}");
            assert!(leftovers(Path::new("/dev")).is_empty());
        }
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_only_regular_files() {
        let dir = scratch("read");
        let path = dir.join("a.bin");
        replace_file(&path, b"abc").unwrap();
        assert_eq!(read_file(&path).unwrap(), b"abc");
        assert!(matches!(read_file(&dir), Err(FileError::NotRegularFile { .. })));
        #[cfg(unix)]
        assert!(matches!(read_file(Path::new("/dev/zero")), Err(FileError::NotRegularFile { .. })));
        assert!(matches!(read_file(&dir.join("missing")), Err(FileError::Io { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_nothing() {
        let dir = scratch("missing");
        let e = replace_file(&dir.join("no/such/dir/a.bin"), b"x").unwrap_err();
        assert!(matches!(e, FileError::Io { .. }), "{e}");
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn fnv_matches_its_reference_values() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
