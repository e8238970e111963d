//! The whole run configuration (`configs/default.toml` has every key): what the binary loads
//! and layers, what a training run records in its `config.toml`, and what the experiments
//! derive their variants from.

mod load;

pub use load::{LoadError, load, load_with_profile};

use nav_grid::{LocalMapConfig, ScanGeometry};
use serde::{Deserialize, Serialize};

/// Map loading and rendering (`[map]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapConfig {
    /// Metres per cell for Moving AI maps (default 1.0).
    pub movingai_resolution: f64,
    /// Clearance (metres) at which the distance overlay saturates (default 2.0).
    pub render_distance_max: f64,
}

/// The sizes of the experiments (`[experiment]`): how many episodes and seeds `nav compare`,
/// `ablation`, `generalize`, `convergence`, `interpret` and `barn` run. Profiles set their own
/// (`smoke`: a handful, for tests).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Evaluation episodes per method and scenario family (the paper's n = 100).
    pub episodes: usize,
    /// Seeds per evaluation unit (a unit is what one worker runs and writes at once).
    pub chunk: usize,
    /// Training seeds per method of `nav convergence` (the paper: 10).
    pub convergence_seeds: usize,
    /// BARN worlds `nav barn` runs, from the first test world (all 300 by default).
    pub barn_worlds: usize,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            episodes: 100,
            chunk: 25,
            convergence_seeds: 10,
            barn_worlds: nav_grid::barn::WORLDS,
        }
    }
}

impl ExperimentConfig {
    /// Range checks; errors name `prefix.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<(), KeyError> {
        let bad = |k: &str, reason: String| Err(KeyError::new(format!("{prefix}.{k}"), reason));
        if self.episodes == 0 {
            return bad("episodes", "must be at least 1".into());
        }
        if self.chunk == 0 {
            return bad("chunk", "must be at least 1".into());
        }
        if self.convergence_seeds < 2 {
            return bad(
                "convergence_seeds",
                format!("{} < 2: the test compares seeds", self.convergence_seeds),
            );
        }
        if !(1..=nav_grid::barn::WORLDS).contains(&self.barn_worlds) {
            return bad(
                "barn_worlds",
                format!("{} not in 1..={}", self.barn_worlds, nav_grid::barn::WORLDS),
            );
        }
        Ok(())
    }
}

/// The whole configuration (version 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Format version, 1.
    pub version: u32,
    /// Master seed (default 42).
    pub seed: u64,
    /// The simulator: robot, actions, episode, reward.
    pub sim: nav_sim::SimConfig,
    /// Lidar geometry.
    pub lidar: ScanGeometry,
    /// Local map tensor.
    pub local_map: LocalMapConfig,
    /// Map loading.
    pub map: MapConfig,
    /// The Q-network description.
    pub model: nav_cnn::ModelConfig,
    /// Training settings.
    pub train: nav_agents::TrainConfig,
    /// The classic baselines.
    pub baselines: nav_baselines::BaselinesConfig,
    /// The experiments' sizes.
    pub experiment: ExperimentConfig,
}

/// A range error on one key, before it is traced to its source: the configuration error of
/// every crate ([`nav_core::ConfigError`]).
pub type KeyError = nav_core::ConfigError;

fn positive(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(KeyError {
            key: key.into(),
            reason: format!("{v} must be positive and finite"),
        })
    }
}

impl Config {
    /// Range checks of every field.
    pub fn validate(&self) -> Result<(), KeyError> {
        if self.version != 1 {
            return Err(KeyError {
                key: "version".into(),
                reason: format!("{} is not a supported config version (1)", self.version),
            });
        }
        self.sim.validate("sim").map_err(|e| match e {
            nav_sim::SimError::Config(e) => e,
            other => KeyError {
                key: "sim".into(),
                reason: other.to_string(),
            },
        })?;
        positive("map.movingai_resolution", self.map.movingai_resolution)?;
        positive("map.render_distance_max", self.map.render_distance_max)?;
        let grid = |e: nav_grid::GridError| match e {
            nav_grid::GridError::Config(e) => e,
            other => KeyError {
                key: String::new(),
                reason: other.to_string(),
            },
        };
        self.lidar.validate("lidar").map_err(grid)?;
        self.local_map.validate("local_map").map_err(grid)?;
        self.model.validate("model").map_err(|e| match e {
            nav_cnn::CnnError::Config(e) => e,
            other => KeyError {
                key: "model".into(),
                reason: other.to_string(),
            },
        })?;
        self.train.validate("train").map_err(|e| match e {
            nav_agents::AgentError::Config(e) => e,
            other => KeyError {
                key: "train".into(),
                reason: other.to_string(),
            },
        })?;
        self.baselines.validate("baselines")?;
        self.experiment.validate("experiment")?;
        let want = [
            self.local_map.channels.len(),
            self.local_map.size,
            self.local_map.size,
        ];
        if self.model.input != want {
            return Err(KeyError {
                key: "model.input".into(),
                reason: format!(
                    "{:?} does not match the local map ({want:?} from local_map.channels and local_map.size)",
                    self.model.input
                ),
            });
        }
        Ok(())
    }

    /// The resolved configuration as TOML (what a run records in its folder), complete: it
    /// loads back (over the embedded default, as every file does) to this configuration.
    ///
    /// Three `[train]` keys are left out of the structs' serialisation at their values of
    /// before 2026-12-24 (`unshielded_validation = false`, `best_by = "shielded"`,
    /// `shield_margin_weight = 0`), so that run names and hashes stay as they were; the
    /// embedded default holds other values for them, so this text writes them back in.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        let text = toml::to_string_pretty(self)?;
        let t = &self.train;
        let mut left_out: Vec<(&str, toml_edit::Value)> = Vec::new();
        if !t.unshielded_validation {
            left_out.push(("unshielded_validation", false.into()));
        }
        if t.best_by.is_shielded() {
            left_out.push(("best_by", "shielded".into()));
        }
        if t.shield_margin_weight == 0.0 {
            left_out.push(("shield_margin_weight", 0.0.into()));
        }
        if left_out.is_empty() {
            return Ok(text);
        }
        let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
            <toml::ser::Error as serde::ser::Error>::custom(e)
        })?;
        let Some(train) = doc.get_mut("train").and_then(|i| i.as_table_mut()) else {
            return Ok(text);
        };
        for (k, v) in left_out {
            if !train.contains_key(k) {
                train.insert(k, toml_edit::Item::Value(v));
            }
        }
        Ok(doc.to_string())
    }

    /// The training run this configuration describes (seed, simulator, lidar, local map, model,
    /// training settings and the resolved TOML it records).
    pub fn run_spec(&self) -> Result<nav_agents::RunSpec, toml::ser::Error> {
        Ok(nav_agents::RunSpec {
            seed: self.seed,
            sim: self.sim.clone(),
            lidar: self.lidar,
            local_map: self.local_map.clone(),
            model: self.model.clone(),
            train: self.train.clone(),
            config_toml: self.to_toml()?,
        })
    }

    /// The embedded default configuration ([`DEFAULT_TOML`], what `nav` runs without
    /// `--profile` or `--config`): the starting point for library users.
    pub fn embedded_default() -> Result<Self, toml::de::Error> {
        toml::from_str(DEFAULT_TOML)
    }
}

/// `configs/default.toml`, embedded: every key with its documented default.
pub const DEFAULT_TOML: &str = include_str!("../../configs/default.toml");

/// The named training profiles (`nav --profile NAME`), embedded like the default: each a TOML
/// overlay of a subset of the default's keys (`configs/profiles/NAME.toml`).
pub const PROFILES: &[(&str, &str)] = &[
    ("smoke", include_str!("../../configs/profiles/smoke.toml")),
    ("quick", include_str!("../../configs/profiles/quick.toml")),
    ("paper", include_str!("../../configs/profiles/paper.toml")),
    ("sac", include_str!("../../configs/profiles/sac.toml")),
    ("crowd", include_str!("../../configs/profiles/crowd.toml")),
];
