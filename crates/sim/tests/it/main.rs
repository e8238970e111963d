//! Integration tests of `nav-sim`: kinematics, collisions, lidar against rapier's query
//! pipeline and known geometry, reward terms by hand, terminated vs truncated, determinism
//! (bit-identical runs, 1 vs 2 threads), every scenario family, and bad scenario files.

// Test code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

mod determinism;
mod env;
mod movers;
mod scenarios;

use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::SimConfig;

/// The `[sim]` table of the default configuration (`SimConfig::default`, checked equal to
/// `configs/default.toml` by nav-experiments' tests).
pub fn sim_cfg() -> SimConfig {
    SimConfig::default()
}

/// [`sim_cfg`] without the default's departures from the paper: no static-map guidance
/// (Euclidean R_dist, goal inputs at the goal), no shield and no time cost.
pub fn paper_sim_cfg() -> SimConfig {
    let mut c = sim_cfg();
    c.guidance = nav_sim::GuidanceConfig::default();
    c.shield = nav_sim::ShieldConfig::default();
    c.reward.time_cost = 0.0;
    c
}

/// Default lidar geometry.
pub fn lidar() -> ScanGeometry {
    ScanGeometry::default()
}

/// Default local map.
pub fn local_map() -> LocalMapConfig {
    LocalMapConfig::default()
}
