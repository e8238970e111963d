//! One module per subcommand family.

pub mod bench;
pub mod config;
pub mod map;
pub mod model;
pub mod plan;
pub mod scenario;
pub mod train;
