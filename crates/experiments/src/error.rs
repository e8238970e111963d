//! The error type of `nav-experiments`.

use std::path::PathBuf;

/// Errors of evaluation and experiment runs.
#[derive(Debug, thiserror::Error)]
pub enum ExpError {
    /// `--method dqn` without a policy file.
    #[error("--method dqn needs --policy FILE (e.g. runs/<name>/best.safetensors)")]
    MissingPolicy,
    /// A policy evaluated under another observation than its training run's.
    #[error(
        "{path}: the policy was trained with `{key}` = {trained}, the current configuration has {current}; evaluate it under its own configuration (the same --profile / --config / --set as its training run, see the run's config.toml)"
    )]
    ObservationMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// The first differing configuration key.
        key: String,
        /// Its value in the training run.
        trained: String,
        /// Its value now.
        current: String,
    },
    /// A results folder holds (or a merge source has) results of another protocol.
    #[error("{path}: {what}: {difference}; {advice}")]
    ProtocolMismatch {
        /// The protocol file or results folder.
        path: PathBuf,
        /// What differs.
        what: String,
        /// The first differing field of `protocol.json` with its value there (the folder, or
        /// the merge source) and here (this run, or the merge destination).
        difference: String,
        /// What to do.
        advice: &'static str,
    },
    /// The experiment cannot run on this configuration (e.g. `interpret` without a
    /// multi-scale first layer, a `barn` family without its `[barn]` table).
    #[error("{experiment}: {reason}")]
    Unsupported {
        /// The experiment or command.
        experiment: &'static str,
        /// What it needs.
        reason: String,
    },
    /// No model of this name ships in `configs/models/`.
    #[error("no shipped model `{0}` (mlp, single_3x3, single_5x5)")]
    UnknownModel(String),
    /// A folder holds nothing the command can use (no maps, no experiment results).
    #[error("{path}: {what}")]
    Empty {
        /// The folder.
        path: PathBuf,
        /// What is missing and how to get it.
        what: &'static str,
    },
    /// A value of ours could not be serialised (a bug, not bad input).
    #[error("serialising {what}: {reason}")]
    Serialize {
        /// What was being written.
        what: &'static str,
        /// The serialiser's message.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error (the source: printed after the path in an error chain).
        #[source]
        err: std::io::Error,
    },
    /// A result file is malformed.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Training failed.
    #[error(transparent)]
    Dqn(#[from] nav_agents::AgentError),
    /// The simulator rejected something.
    #[error(transparent)]
    Sim(#[from] nav_sim::SimError),
    /// The network engine rejected something (a checkpoint).
    #[error(transparent)]
    Cnn(#[from] nav_cnn::CnnError),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// A map or benchmark data file could not be read.
    #[error(transparent)]
    Grid(#[from] nav_grid::GridError),
}

impl ExpError {
    /// Whether the user's input caused it (a bad argument, file or configuration: exit code
    /// 2), rather than a failure of the run or a bug (exit code 1).
    pub fn is_input_error(&self) -> bool {
        match self {
            ExpError::Serialize { .. } | ExpError::Plot(_) => false,
            ExpError::Dqn(e) => e.is_input_error(),
            _ => true,
        }
    }
}

/// Shorthand result type of this crate.
pub type Result<T, E = ExpError> = std::result::Result<T, E>;

/// Maps an I/O error to [`ExpError::Io`] naming `path`.
pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ExpError {
    let path = path.into();
    move |err| ExpError::Io { path, err }
}
