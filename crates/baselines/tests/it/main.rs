//! Moving AI conformance: A* (8-connected, √2 diagonals, no corner cutting) reproduces the
//! optimal length of every problem of every `.scen` in `shared/data/movingai` (20,970 problems)
//! within the data README's tolerances: 1e-6·max(1, opt) for the 8-decimal files, 1e-5 for the
//! three v1 files rounded to 6 significant digits.

// Test code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

mod navigators;

use nav_baselines::{AstarConfig, movingai_planner};
use nav_grid::{MovingAiMap, Scenario};

const V1: [&str; 3] = ["8room_000.map", "maze512-32-0.map", "random512-10-0.map"];

fn pairs(dir: &std::path::Path) -> Vec<(std::path::PathBuf, std::path::PathBuf)> {
    let mut out = Vec::new();
    for sub in ["mapf", "grid2d"] {
        let mut entries: Vec<_> = std::fs::read_dir(dir.join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for map in entries
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "map"))
        {
            let stem = map.file_stem().unwrap().to_string_lossy().into_owned();
            let scen = entries
                .iter()
                .find(|p| {
                    let n = p.file_name().unwrap().to_string_lossy();
                    n.ends_with(".scen")
                        && (n.starts_with(&format!("{stem}.map"))
                            || n.starts_with(&format!("{stem}-even")))
                })
                .unwrap_or_else(|| panic!("no .scen for {}", map.display()))
                .clone();
            out.push((map.clone(), scen));
        }
    }
    out
}

#[test]
fn every_moving_ai_problem_has_the_optimal_length() {
    let Some(dir) = nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "data/movingai")
    else {
        return;
    };
    let cfg = AstarConfig {
        diagonal: true,
        corner_cutting: false,
    };
    // Problems are independent: split every file into chunks of 400 and check them on every
    // core (one file, maze512-32-0, holds 5,760 long queries).
    let mut jobs = Vec::new();
    for (map_path, scen_path) in pairs(&dir) {
        let n = Scenario::load(&scen_path).unwrap().problems.len();
        for lo in (0..n).step_by(400) {
            jobs.push((map_path.clone(), scen_path.clone(), lo..(lo + 400).min(n)));
        }
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let total = std::sync::atomic::AtomicUsize::new(0);
    let threads = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .min(4);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let j = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((map_path, scen_path, range)) = jobs.get(j) else {
                        break;
                    };
                    let map = MovingAiMap::load(map_path).unwrap();
                    let scen = Scenario::load(scen_path).unwrap();
                    let v1 = V1.iter().any(|n| map_path.ends_with(n));
                    let mut a = movingai_planner(&map, cfg);
                    for k in range.clone() {
                        let p = &scen.problems[k];
                        let got = a
                            .plan(p.start, p.goal)
                            .unwrap_or_else(|e| panic!("{} #{k}: {e}", scen_path.display()));
                        let tol = if v1 { 1e-5 } else { 1e-6 } * p.optimal_length.max(1.0);
                        assert!(
                            (got.length - p.optimal_length).abs() <= tol,
                            "{} #{k}: {} vs optimal {}",
                            scen_path.display(),
                            got.length,
                            p.optimal_length
                        );
                        total.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let total = total.into_inner();
    assert_eq!(total, 20_970);
}

#[test]
fn corner_cutting_breaks_the_maze_as_the_data_readme_says() {
    let Some(dir) = nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "data/movingai")
    else {
        return;
    };
    let map = MovingAiMap::load(dir.join("mapf/maze-128-128-1.map")).unwrap();
    let scen = Scenario::load(dir.join("mapf/maze-128-128-1-even-1.scen")).unwrap();
    let mut a = movingai_planner(
        &map,
        AstarConfig {
            diagonal: true,
            corner_cutting: true,
        },
    );
    let wrong = scen
        .problems
        .iter()
        .filter(|p| (a.plan(p.start, p.goal).unwrap().length - p.optimal_length).abs() > 1e-6)
        .count();
    assert_eq!(
        wrong, 2030,
        "the data README reports 2030 of 2040 differ with corner cutting"
    );
}
