//! `nav-core`: the helpers every nav crate shares, so each has one home.
//!
//! - [`ConfigError`]: a configuration value rejected by a range check, naming its dotted key
//!   (`sim.robot.radius`); every crate's error type wraps it, and the binary reports it with
//!   the file and line it came from.
//! - [`write_atomic`] / [`write_atomic_with`]: write a file through `<path>.tmp` and a rename,
//!   so a crash or a full disk never leaves a truncated file under the final name.
//! - [`error_chain`]: an error and its sources as one line, for messages built from strings.
//! - `shared_data` (feature `shared-data`, for tests and benchmarks, not a stable API):
//!   locating the outside reference data in `../shared`.
//! - [`fnv1a`]: the 64-bit FNV-1a hash of a text, a stable fingerprint (per-family seed
//!   streams, configuration hashes of run folders). Not a cryptographic hash.
//!
//! Written here rather than taken from a crate because each is a few lines and their exact
//! behaviour (the temporary name, the hash constants) is part of our file formats.
//!
//! # Quick start
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("nav-core-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let path = dir.join("table.md");
//! nav_core::write_atomic(&path, b"| a |\n")?;
//! assert_eq!(std::fs::read_to_string(&path)?, "| a |\n");
//! assert_eq!(nav_core::fnv1a("a"), 0xaf63_dc4c_8601_ec8c);
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "shared-data")]
pub mod shared_data;

use std::io::Write;
use std::path::{Path, PathBuf};

/// A configuration value out of range or inconsistent with another.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("config key `{key}`: {reason}")]
pub struct ConfigError {
    /// Dotted key of the field, e.g. `train.batch_size` or `model.layers.2.kernel`.
    pub key: String,
    /// Why the value is rejected.
    pub reason: String,
}

impl ConfigError {
    /// The error for `key` with this reason.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// A failed atomic write: the file that could not be written (the temporary one, or the final
/// name when the rename failed) and the I/O error.
#[derive(Debug, thiserror::Error)]
#[error("{path}")]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// The I/O error (the source: printed after the path in an error chain).
    #[source]
    pub err: std::io::Error,
}

/// The temporary name a write to `path` goes through: `path` with `.tmp` appended.
pub fn temp_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    PathBuf::from(tmp)
}

/// Writes `bytes` to [`temp_path`]`(path)`, then renames it to `path`. On failure the
/// temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// As [`write_atomic`], with the contents streamed by `write` into a 1 MiB buffered writer.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let tmp = temp_path(path);
    let result = (|| {
        let f = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        write(&mut w)?;
        w.flush()
    })();
    if let Err(err) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(WriteError { path: tmp, err });
    }
    std::fs::rename(&tmp, path).map_err(|err| WriteError {
        path: path.into(),
        err,
    })
}

/// `e` and each of its sources, joined by ": " (what `anyhow` prints for `{:#}`): the whole
/// story of an error whose I/O cause is its source, for messages built from strings.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut cur = e.source();
    while let Some(s) = cur {
        out.push_str(": ");
        out.push_str(&s.to_string());
        cur = s.source();
    }
    out
}

/// The 64-bit FNV-1a hash of `text` (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a(text: &str) -> u64 {
    fnv1a_extend(0xcbf2_9ce4_8422_2325, text.as_bytes())
}

/// Continues an FNV-1a hash `h` over `bytes` (`fnv1a(a + b)` is `fnv1a_extend(fnv1a(a), b)`).
pub fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_reference_vectors() {
        // The published FNV-1a 64 test vectors (as in Zig's std.hash.fnv tests): "", "a", "foobar".
        assert_eq!(fnv1a(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a("a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a("foobar"), 0x8594_4171_f739_67e8);
        assert_eq!(fnv1a_extend(fnv1a("foo"), b"bar"), fnv1a("foobar"));
    }

    #[test]
    fn a_failed_write_leaves_neither_the_file_nor_the_temporary() {
        let dir = std::env::temp_dir().join(format!("nav-core-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.txt");
        std::fs::write(&path, "old").unwrap();
        let err = write_atomic_with(&path, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.path, temp_path(&path));
        let msg = error_chain(&err);
        assert!(
            msg.starts_with(&temp_path(&path).display().to_string()),
            "{msg}"
        );
        assert!(msg.ends_with(": disk full"), "{msg}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert!(!temp_path(&path).exists());
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_temporary_file() {
        let path = Path::new("/nonexistent-nav-core/x.txt");
        let err = write_atomic(path, b"x").unwrap_err();
        assert_eq!(err.path, temp_path(path));
    }
}
