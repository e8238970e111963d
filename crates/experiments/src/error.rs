//! The error type of `nav-experiments`.

use std::path::PathBuf;

/// Errors of evaluation and experiment runs.
#[derive(Debug, thiserror::Error)]
pub enum ExpError {
    /// Bad input: an argument, a missing policy, a protocol mismatch.
    #[error("{0}")]
    Input(String),
    /// A file could not be read or written.
    #[error("{path}: {err}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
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
    Dqn(#[from] nav_dqn::DqnError),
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

/// Shorthand result type of this crate.
pub type Result<T, E = ExpError> = std::result::Result<T, E>;

/// Maps an I/O error to [`ExpError::Io`] naming `path`.
pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ExpError {
    let path = path.into();
    move |err| ExpError::Io { path, err }
}
