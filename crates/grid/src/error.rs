//! The error type of `nav-grid`: every failure names the file (or input label) and what is wrong.

use std::path::PathBuf;

/// Errors from loading, parsing or saving maps and from invalid configuration values.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// The file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The I/O error (the source: printed after the path in an error chain).
        #[source]
        err: std::io::Error,
    },
    /// The YAML of a ROS map is not valid YAML or not a mapping.
    #[error("{path}: invalid YAML: {reason}")]
    Yaml {
        /// The YAML file.
        path: PathBuf,
        /// What the YAML parser reported.
        reason: String,
    },
    /// A required field is missing from a map description.
    #[error("{path}: missing field `{field}`")]
    MissingField {
        /// The file.
        path: PathBuf,
        /// The field name.
        field: &'static str,
    },
    /// A field is present but its value is unusable.
    #[error("{path}: field `{field}`: {reason}")]
    InvalidField {
        /// The file.
        path: PathBuf,
        /// The field name.
        field: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// The map image could not be decoded (truncated, wrong format, ...).
    #[error("{path}: cannot decode map image: {reason}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// What the decoder reported.
        reason: String,
    },
    /// A text map or scenario file is malformed at a given line (1-based).
    #[error("{path}:{line}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong on that line.
        reason: String,
    },
    /// A scenario file does not belong to the map it is used with.
    #[error("{path}: scenario does not match map {map}: {reason}")]
    ScenarioMismatch {
        /// The scenario file.
        path: PathBuf,
        /// The map it was checked against.
        map: PathBuf,
        /// What disagrees.
        reason: String,
    },
    /// A configuration value is out of range (e.g. `local_map.resolution`).
    #[error(transparent)]
    Config(#[from] nav_core::ConfigError),
    /// Grid dimensions or arguments are invalid (zero size, non-positive resolution, ...).
    #[error("invalid grid: {0}")]
    InvalidGrid(String),
}

impl GridError {
    /// Whether the user's input caused it (exit code 2 in the binary): always, every variant
    /// is about a map file or a configuration value the user gave.
    pub fn is_input_error(&self) -> bool {
        true
    }
}

/// Shorthand result type of this crate.
pub type Result<T, E = GridError> = std::result::Result<T, E>;

impl From<nav_core::WriteError> for GridError {
    fn from(e: nav_core::WriteError) -> Self {
        GridError::io(e.path, e.err)
    }
}

impl GridError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        GridError::Io {
            path: path.into(),
            err: source,
        }
    }
    pub(crate) fn format(path: impl Into<PathBuf>, line: usize, reason: impl Into<String>) -> Self {
        GridError::Format {
            path: path.into(),
            line,
            reason: reason.into(),
        }
    }
    pub(crate) fn invalid(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        GridError::InvalidField {
            path: path.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}
