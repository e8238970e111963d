//! Loads a ROS map_server map (YAML + image) and prints its size, cell counts and clearance.
//!
//! `cargo run --release -p nav-grid --example ros_map -- path/to/map.yaml`
//! (e.g. `../shared/data/rosmaps/nav2_depot/depot.yaml`).

use nav_grid::{DistanceField, ObstacleCells, load_ros_map};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: ros_map MAP.yaml (a ROS map_server map)")?;
    let (grid, meta) = load_ros_map(&path)?;
    let c = grid.counts();
    println!(
        "{path}: {} x {} cells of {} m (origin {:.2}, {:.2}); free {}, occupied {}, unknown {}",
        grid.width(),
        grid.height(),
        meta.resolution,
        meta.origin.x,
        meta.origin.y,
        c.free,
        c.occupied,
        c.unknown
    );
    // Clearance of every cell to the nearest occupied cell (unknown counts as free here).
    let field = DistanceField::compute(&grid, ObstacleCells::Occupied);
    println!(
        "largest clearance to an occupied cell: {:.2} m",
        field.max_finite()
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
