//! One module per subcommand family.

pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod export;
pub mod map;
pub mod model;
pub mod plan;
pub mod render;
pub mod ros2;
pub mod scenario;
pub mod train;
