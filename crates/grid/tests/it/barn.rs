//! The BARN loader against the challenge's data in `../shared/data/barn`: cylinder counts, the
//! path-to-world convention, and free start and goal.

use nav_grid::barn::{
    self, CELL, Cylinder, INIT_POSITION, WORLDS, load_cylinders, load_path,
    path_cell_to_lattice_centre, path_cell_to_world, reference_length,
};

fn data() -> Option<std::path::PathBuf> {
    nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "data/barn")
}

fn blocked(cyl: &[Cylinder], p: [f64; 2], clearance: f64) -> bool {
    cyl.iter()
        .any(|c| ((c.x - p[0]).powi(2) + (c.y - p[1]).powi(2)).sqrt() < c.radius + clearance)
}

#[test]
fn every_world_loads_with_the_documented_counts() {
    let Some(dir) = data() else { return };
    let worlds = load_cylinders(&dir.join("barn_cylinders.csv")).unwrap();
    assert_eq!(worlds.len(), WORLDS);
    let total: usize = worlds.iter().map(Vec::len).sum();
    // ../shared/data/README.md §3: 78,925 rows, 181-365 cylinders per world, radius 0.075 m.
    assert_eq!(total, 78_925);
    let (lo, hi) = worlds
        .iter()
        .map(Vec::len)
        .fold((usize::MAX, 0), |(a, b), n| (a.min(n), b.max(n)));
    assert_eq!((lo, hi), (181, 365));
    assert!(
        worlds
            .iter()
            .flatten()
            .all(|c| (c.radius - 0.075).abs() < 1e-12)
    );
}

#[test]
fn the_inferred_path_convention_keeps_every_path_off_the_cylinders() {
    let Some(dir) = data() else { return };
    let worlds = load_cylinders(&dir.join("barn_cylinders.csv")).unwrap();
    let (mut inferred_hits, mut unflipped_hits, mut lengths) = (0, 0, Vec::new());
    for (i, cyl) in worlds.iter().enumerate() {
        let path = load_path(&dir.join(format!("path_files/path_{i}.npy"))).unwrap();
        assert!(
            (31..=47).contains(&path.len()),
            "world {i}: {} points",
            path.len()
        );
        // A path point on a lattice centre that holds a cylinder is a collision of the path.
        let on = |p: [f64; 2]| {
            cyl.iter()
                .any(|c| (c.x - p[0]).abs() < 1e-6 && (c.y - p[1]).abs() < 1e-6)
        };
        if path
            .iter()
            .any(|&(r, c)| on(path_cell_to_lattice_centre(r, c)))
        {
            inferred_hits += 1;
        }
        // The same without the lateral flip (lattice k = r instead of 29 − r).
        if path
            .iter()
            .any(|&(r, c)| on([-0.075 - CELL * r as f64, 5.175 + CELL * c as f64]))
        {
            unflipped_hits += 1;
        }
        // run.py's mapping is the inferred one shifted by (−0.15, −0.10) m, for every cell.
        for &(r, c) in &path {
            let (a, b) = (path_cell_to_world(r, c), path_cell_to_lattice_centre(r, c));
            assert!((a[0] - b[0] + 0.15).abs() < 1e-9 && (a[1] - b[1] + 0.10).abs() < 1e-9);
        }
        lengths.push(reference_length(&path));
    }
    // The convention of ../shared/data/README.md §3: no path cell of any world on a cylinder.
    assert_eq!(inferred_hits, 0);
    // ... and the flip matters: without it most worlds' paths run through cylinders.
    assert!(unflipped_hits >= 200, "{unflipped_hits} worlds");
    // Every reference path crosses the 30 rows of the field plus the way in and out.
    assert!(
        lengths.iter().all(|&l| l > 29.0 * CELL && l < 20.0),
        "{lengths:?}"
    );
}

#[test]
fn start_and_goal_are_free_in_every_world() {
    let Some(dir) = data() else { return };
    let worlds = load_cylinders(&dir.join("barn_cylinders.csv")).unwrap();
    for (i, cyl) in worlds.iter().enumerate() {
        let start = [INIT_POSITION[0], INIT_POSITION[1]];
        assert!(!blocked(cyl, start, 0.3), "world {i}: start blocked");
        assert!(!blocked(cyl, barn::goal(), 0.3), "world {i}: goal blocked");
    }
}
