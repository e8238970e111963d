//! The error type of `nav-cnn`: configuration and checkpoint problems (user input). Shape
//! mismatches inside our own code are programmer errors and panic with a message instead.

use std::path::PathBuf;

/// Errors from model configurations and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum CnnError {
    /// A model configuration value is invalid (e.g. `model.layers.2.kernel`).
    #[error(transparent)]
    Config(#[from] nav_core::ConfigError),
    /// A checkpoint file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error (the source: printed after the path in an error chain).
        #[source]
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

impl CnnError {
    /// Whether the user's input caused it (exit code 2 in the binary): always, every variant
    /// is about a model description or a checkpoint the user gave.
    pub fn is_input_error(&self) -> bool {
        true
    }
}

/// Shorthand result type of this crate.
pub type Result<T, E = CnnError> = std::result::Result<T, E>;
