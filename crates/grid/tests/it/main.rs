//! Integration tests of `nav-grid` against outside data: every ROS map and Moving AI map in
//! `shared/data` loads with the sizes and cell counts their READMEs state, and the parsers
//! never panic on arbitrary bytes.

// Test and benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

mod barn;
mod fuzz;
mod movingai;
mod rosmaps;

/// `shared/data/<sub>`, or `None` (skip) when absent; see `nav_core::shared_data`.
pub fn data(sub: &str) -> Option<std::path::PathBuf> {
    nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), &format!("data/{sub}"))
}
