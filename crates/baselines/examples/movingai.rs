//! Plans every problem of a Moving AI `.scen` file with our A* and compares each length with
//! the benchmark's optimal one.
//!
//! `cargo run --release -p nav-baselines --example movingai -- MAP.map.scen [MAP.map]`
//! (e.g. `../shared/data/movingai/grid2d/arena.map.scen`; the map defaults to the `.scen` path
//! without its extension).

use nav_baselines::{AstarConfig, movingai_planner};
use nav_grid::{MovingAiMap, Scenario};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scen_path = args
        .next()
        .ok_or("usage: movingai MAP.map.scen [MAP.map]")?;
    let map_path = args
        .next()
        .unwrap_or_else(|| scen_path.trim_end_matches(".scen").to_string());
    let map = MovingAiMap::load(&map_path)?;
    let scen = Scenario::load(&scen_path)?;
    // Moving AI's rules: 8-connected, no corner cutting.
    let cfg = AstarConfig {
        diagonal: true,
        corner_cutting: false,
    };
    let mut astar = movingai_planner(&map, cfg);
    let t = std::time::Instant::now();
    let (mut worst, mut expanded) = (0.0f64, 0usize);
    for p in &scen.problems {
        let path = astar.plan(p.start, p.goal)?;
        worst = worst.max((path.length - p.optimal_length).abs());
        expanded += path.expanded;
    }
    println!(
        "{map_path}: {} problems in {:.1} ms, {expanded} nodes expanded; largest |length − optimal| = {worst:.2e}",
        scen.problems.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
