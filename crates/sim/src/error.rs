//! The error type of `nav-sim`.

use std::path::PathBuf;

/// Errors from scenario files, configuration values and scenario generation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range (e.g. `sim.robot.radius` or
    /// `obstacles.pedestrians`).
    #[error(transparent)]
    Config(#[from] nav_core::ConfigError),
    /// A scenario file could not be read.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error (the source: printed after the path in an error chain).
        #[source]
        err: std::io::Error,
    },
    /// A scenario file is not valid TOML or has unknown / mistyped fields.
    #[error("{path}: {reason}")]
    Scenario {
        /// The file (or `<builtin NAME>`).
        path: PathBuf,
        /// What the parser reported (with line and column).
        reason: String,
    },
    /// A scenario could not be generated within the bounded number of tries.
    #[error("scenario `{family}` seed {seed}: {reason}")]
    Generation {
        /// Family name.
        family: String,
        /// Seed.
        seed: u64,
        /// What could not be placed.
        reason: String,
    },
    /// A policy could not start an episode (a planner found no path, a model does not fit).
    #[error("policy `{policy}`: {reason}")]
    Policy {
        /// Policy name.
        policy: String,
        /// What went wrong.
        reason: String,
    },
    /// A map-based layout could not be loaded.
    #[error(transparent)]
    Map(#[from] nav_grid::GridError),
    /// A step the environment cannot take ([`crate::NavEnv::try_step`]): before the first
    /// reset, after the episode ended, an action out of range or a non-finite command.
    #[error("step refused: {0}")]
    Step(String),
}

impl SimError {
    /// Whether the user's input caused it (exit code 2 in the binary): always, every variant
    /// is about a scenario, a configuration value, a map, a policy file or a step the user
    /// gave.
    pub fn is_input_error(&self) -> bool {
        true
    }
}

/// Shorthand result type of this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// Checks that every `(field, value, lo, hi, unit)` is finite and in `[lo, hi]`; the error
/// names `prefix.field` and says "`value` `unit` not in [lo, hi]".
pub(crate) fn check_ranges(prefix: &str, checks: &[(&str, f64, f64, f64, &str)]) -> Result<()> {
    for &(name, v, lo, hi, unit) in checks {
        if !(v.is_finite() && v >= lo && v <= hi) {
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            return Err(cfg_err(
                format!("{prefix}.{name}"),
                format!("{v}{unit} not in [{lo}, {hi}]"),
            ));
        }
    }
    Ok(())
}

pub(crate) fn cfg_err(key: impl Into<String>, reason: impl Into<String>) -> SimError {
    SimError::Config(nav_core::ConfigError::new(key, reason))
}
