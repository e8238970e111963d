//! `nav-grid`: occupancy grids and the robot-centred local maps the planners see.
//!
//! - [`OccupancyGrid`]: tri-state cells, metric frame, row 0 at the bottom (ROS convention);
//! - map I/O: ROS `map_server` YAML + PGM/PNG ([`load_ros_map`], [`save_ros_map`]) and Moving
//!   AI `.map` / `.scen` files ([`MovingAiMap`], [`Scenario`]);
//! - [`DistanceField`]: exact Euclidean distance transform in metres, and [`inflate`];
//! - [`Scan`] / [`ScanGeometry`]: planar lidar scans, cast on a grid with [`cast_scan`];
//! - [`LocalMapBuilder`]: the `C x 64 x 64` f32 tensor of the CNN input (see [`local_map`]).
//!
//! Units are SI (metres, radians). Images are read with the `image` crate (PGM P2/P5, PNG) and
//! the ROS YAML with `yaml-rust2` (maintained, pure Rust; `serde_yaml` is deprecated); the
//! distance transform and the local-map rasteriser are written here because they are the hot
//! kernels of the simulator (budgets in `DESIGN.md`). Nothing here knows about physics or
//! neural networks.
//!
//! # Quick start
//!
//! ```
//! use nav_grid::{Cell, DistanceField, ObstacleCells, OccupancyGrid, Pose2};
//! // A 5 m x 3 m room at 0.05 m per cell with a wall at x = 2.5 m; `load_ros_map` and
//! // `MovingAiMap::load` read the same grids from files.
//! let mut grid = OccupancyGrid::new(100, 60, 0.05, Pose2::default(), Cell::Free)?;
//! for row in 0..60 {
//!     grid.set(50, row, Cell::Occupied);
//! }
//! let field = DistanceField::compute(&grid, ObstacleCells::Occupied);
//! assert!((field.at_world(1.0, 1.5).unwrap() - 1.5).abs() < 0.1); // metres to the wall
//! # Ok::<(), nav_grid::GridError>(())
//! ```
//!
//! More in `crates/grid/examples/` (`cargo run --release -p nav-grid --example ros_map --
//! MAP.yaml`).

pub mod barn;
#[cfg(feature = "bench-fixtures")]
pub mod bench_fixtures;
pub mod distance;
pub mod error;
pub mod grid;
pub mod local_map;
pub mod movingai;
pub mod render;
pub mod ros;
pub mod scan;

pub use distance::{DistanceField, DistanceScratch, ObstacleCells, inflate};
pub use error::{GridError, Result};
pub use grid::{Cell, CellCounts, OccupancyGrid, Pose2};
pub use local_map::{Channel, LocalMap, LocalMapBuilder, LocalMapConfig, PATH_VALUE};
pub use movingai::{MovingAiMap, ScenProblem, Scenario};
pub use render::{render_grid, save_png};
pub use ros::{MapMode, RosMapMeta, load_ros_map, save_ros_map};
pub use scan::{Scan, ScanGeometry, cast_scan};

/// Loads any supported map file as an occupancy grid, by extension: `.yaml`/`.yml` (ROS
/// map_server) or `.map` (Moving AI, 1 m per cell unless `movingai_resolution` says otherwise).
pub fn load_any_map(path: &std::path::Path, movingai_resolution: f64) -> Result<OccupancyGrid> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("yaml") | Some("yml") => Ok(load_ros_map(path)?.0),
        Some("map") => MovingAiMap::load(path)?.to_occupancy(movingai_resolution),
        _ => Err(GridError::invalid(
            path,
            "extension",
            "expected a ROS map (.yaml) or a Moving AI map (.map)",
        )),
    }
}
