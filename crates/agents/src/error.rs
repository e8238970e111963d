//! The error type of `nav-agents`.

use std::path::PathBuf;

/// Errors from training settings, run folders and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// A training setting is out of range (e.g. `train.batch_size`).
    #[error(transparent)]
    Config(#[from] nav_core::ConfigError),
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error (the source: printed after the path in an error chain).
        #[source]
        err: std::io::Error,
    },
    /// A run folder or training-state file is missing, corrupt or from another configuration.
    #[error("{path}: {reason}")]
    State {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Training produced a non-finite loss or gradient; nothing was written after the last
    /// good checkpoint.
    #[error(
        "{path}: training diverged at episode {episode}, gradient step {grad_step}: the {what} is {value}; the last checkpoint and best.safetensors are from before it (lower train.adam.lr or set train.grad_clip)"
    )]
    Diverged {
        /// The run folder.
        path: PathBuf,
        /// Episode (0-based) in which it happened.
        episode: u64,
        /// Gradient step (1-based) that was refused.
        grad_step: u64,
        /// Which quantity was not finite.
        what: &'static str,
        /// Its value.
        value: f32,
    },
    /// Another live process holds the folder's lock (a run being trained, a unit being run).
    #[error(
        "{path}: in use by {} (only one process may write it; wait for it or choose another --out)",
        holder.map_or("another process".to_string(), |p| format!("process {p}"))
    )]
    Locked {
        /// The locked folder or unit.
        path: PathBuf,
        /// PID of the holder, when it could be read.
        holder: Option<u32>,
    },
    /// The network engine rejected something (a checkpoint, a model description).
    #[error(transparent)]
    Cnn(#[from] nav_cnn::CnnError),
    /// The simulator rejected something (a scenario family, an episode).
    #[error(transparent)]
    Sim(#[from] nav_sim::SimError),
}

impl From<nav_core::WriteError> for AgentError {
    fn from(nav_core::WriteError { path, err }: nav_core::WriteError) -> Self {
        AgentError::Io { path, err }
    }
}

/// A gradient step that found a non-finite value (the step was not applied).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// Which quantity: "TD loss" or "gradient norm".
    pub what: &'static str,
    /// Its value (NaN or ±infinity).
    pub value: f32,
}

impl AgentError {
    /// The refusal of gradient step `grad_step` (in episode `episode` of the run in `path`)
    /// for the non-finite quantity `d`.
    pub(crate) fn diverged(
        path: &std::path::Path,
        episode: u64,
        grad_step: u64,
        d: Divergence,
    ) -> Self {
        AgentError::Diverged {
            path: path.into(),
            episode,
            grad_step,
            what: d.what,
            value: d.value,
        }
    }

    /// Whether the user's input caused it (exit code 2): everything but a diverged training.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, AgentError::Diverged { .. })
    }
}

/// Shorthand result type of this crate.
pub type Result<T, E = AgentError> = std::result::Result<T, E>;

pub(crate) fn cfg_err(key: impl Into<String>, reason: impl Into<String>) -> AgentError {
    AgentError::Config(nav_core::ConfigError::new(key, reason))
}

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> AgentError {
    let path = path.into();
    move |err| AgentError::Io { path, err }
}
