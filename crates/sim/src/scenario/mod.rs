//! Scenario families (TOML files in `scenarios/`), their seeded layout generators, and start /
//! goal sampling with reachability in the inflated static map.
//!
//! A family file names a `family` (warehouse, office, factory, mall) and holds that family's
//! table, the moving obstacles and the task. Seed `n` of a family always gives the same layout,
//! start, goal and initial obstacles. Warehouse seeds split as in the paper's 500 layouts:
//! 0..350 train, 350..400 validation, 400..500 test (see [`Split`]).

mod families;
mod generate;
mod maps;
mod planning;
mod spec;

pub use maps::{grid_rects, map_rects};
pub use planning::{path_lengths, planning_grid};
pub use spec::*;

use std::path::Path;

use nav_grid::{Cell, DistanceField, ObstacleCells, OccupancyGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SimError, cfg_err};
use crate::geometry::{Disc, Layout, Rect};

/// A generated scenario: the static layout, the lanes vehicles may use, start and goal.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Family name.
    pub family: String,
    /// Seed it was generated from.
    pub seed: u64,
    /// Static geometry.
    pub layout: Layout,
    /// Vehicle lanes: segments (x0, y0) -> (x1, y1) in free space.
    pub lanes: Vec<[f64; 4]>,
    /// Start pose (x, y, heading).
    pub start: [f64; 3],
    /// Goal position.
    pub goal: [f64; 2],
    /// Length of the shortest 8-connected path from start to goal in the inflated static map, metres.
    pub shortest_path: f64,
    /// The family's obstacle settings.
    pub obstacles: ObstacleSpec,
    /// The family's time limit, seconds, when it has its own (BARN: 100); else the config's.
    pub timeout: Option<f64>,
    /// The family's success radius, metres, when it has its own (BARN: 1); else the config's.
    pub goal_radius: Option<f64>,
    /// BARN: the challenge's reference path length, metres ([`nav_grid::barn::reference_length`]),
    /// whose half is the optimal time of the BARN score; `None` elsewhere.
    pub reference_length: Option<f64>,
}

pub use crate::geometry::PLAN_RES;
