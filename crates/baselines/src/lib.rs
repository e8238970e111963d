//! `nav-baselines`: the classic planners the learned policy is compared against, each made as a
//! careful practitioner would make it and usable on its own.
//!
//! Grid A* ([`astar`]): 8- or 4-connected, octile heuristic, Moving AI's no-corner-cutting
//! rule, ties toward the goal, flat arrays with generation stamps (no per-node or per-query
//! allocation), a radix heap as the open list (monotone integer f keys: 2.4-3.4x faster than
//! the `BinaryHeap` it replaced on the 512 x 512 maps), and string-pulling smoothing. It matches every optimal length of the Moving AI
//! benchmark files in `../shared/data` and is benchmarked against the `pathfinding` crate
//! (`nav bench astar`). Written by hand because the general-purpose crate's hash map of
//! visited nodes costs 1.4-1.8x on grids (`shared/PITFALLS.md`).
//!
//! On top of it, two navigators implementing `nav_sim::Policy`, so `nav eval --method` runs
//! them exactly like the learned policy: [`AstarNavigator`] (global A* on the inflated static
//! map, regulated pure pursuit, a costmap of off-map lidar hits with rate-limited replanning)
//! and [`Dwa`] (the Dynamic Window Approach with a distance-field clearance check). Both act
//! through the discrete action set of the learned policy, for a fair comparison. [`Mppi`]
//! (Model Predictive Path Integral control with Nav2's critics) emits continuous commands
//! through `Policy::command`, or the discrete actions with `discrete = true`. [`Recovering`]
//! wraps any of them in Nav2's progress checker and recovery round robin (clear costmaps,
//! spin, wait), as `nav eval` runs them.
//!
//! # Quick start
//!
//! ```
//! use nav_baselines::{AstarConfig, movingai_planner};
//! use nav_grid::MovingAiMap;
//! let map = MovingAiMap::parse("type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n", "inline.map".as_ref())?;
//! let mut astar = movingai_planner(&map, AstarConfig { diagonal: true, corner_cutting: false });
//! let path = astar.plan((0, 1), (3, 1)).expect("a path round the wall");
//! assert!((path.length - 5.0).abs() < 1e-9); // no corner cutting past the wall
//! # Ok::<(), nav_grid::GridError>(())
//! ```
//!
//! More in `crates/baselines/examples/` (`movingai`: a Moving AI scenario file; `navigate`:
//! the A* navigator and DWA driving office layouts).

pub mod astar;
pub mod astar_nav;
pub mod config;
pub mod dwa;
pub mod mppi;
pub mod navigate;
pub mod recovery;

pub use astar::{Astar, AstarConfig, GridPath, PlanError};
pub use astar_nav::AstarNavigator;
pub use config::{AstarNavConfig, BaselinesConfig, DwaConfig, MppiConfig};
pub use dwa::Dwa;
pub use mppi::Mppi;
pub use recovery::{Recovering, RecoveryConfig};

use nav_grid::MovingAiMap;

/// An A* planner for a Moving AI map, in the map's own coordinates (y from the top line).
pub fn movingai_planner(map: &MovingAiMap, cfg: AstarConfig) -> Astar {
    Astar::new(map.width(), map.height(), map.passable_mask(), cfg)
}
