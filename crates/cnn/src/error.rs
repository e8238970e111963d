//! The error type of `nav-cnn`: configuration and checkpoint problems (user input). Shape
//! mismatches inside our own code are programmer errors and panic with a message instead.

use std::path::PathBuf;

/// Errors from model configurations and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum CnnError {
    /// A model configuration value is invalid; `key` is the dotted path (e.g. `model.layers.2.kernel`).
    #[error("config key `{key}`: {reason}")]
    Config {
        /// Dotted key.
        key: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A checkpoint file could not be read or written.
    #[error("{path}: {err}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
    /// A checkpoint is corrupt, truncated, or does not match the model.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Shorthand result type of this crate.
pub type Result<T, E = CnnError> = std::result::Result<T, E>;
