//! The run configuration: the layered loader of `nav_experiments::config` (the embedded
//! default, `--profile`, `--config FILE`, `--set key=value`), used by every subcommand.

pub use nav_experiments::config::{Config, KeyError, load, load_with_profile};
