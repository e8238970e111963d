//! Every Moving AI map and scenario in `shared/data/movingai` parses, with the sizes the data
//! README lists and the passable fraction it states; scenarios match their maps.

use std::path::PathBuf;

use nav_grid::{MovingAiMap, Scenario};

/// (file, width, height, passable percent to 0.1, problems) from the data README §1.1.
const MAPS: &[(&str, usize, usize, f64, usize)] = &[
    ("mapf/warehouse-10-20-10-2-1.map", 161, 63, 56.2, 450),
    ("mapf/warehouse-20-40-10-2-2.map", 340, 164, 69.5, 1000),
    ("mapf/room-64-64-8.map", 64, 64, 78.9, 310),
    ("mapf/maze-128-128-1.map", 128, 128, 50.0, 2040),
    ("mapf/random-64-64-10.map", 64, 64, 90.0, 210),
    ("mapf/Berlin_1_256.map", 256, 256, 72.5, 950),
    ("grid2d/arena.map", 49, 49, 85.5, 130),
    ("grid2d/den520d.map", 256, 257, 42.8, 870),
    ("grid2d/brc202d.map", 530, 481, 16.9, 2550),
    ("grid2d/AR0011SR.map", 512, 512, 46.0, 2180),
    ("grid2d/8room_000.map", 512, 512, 78.8, 1940),
    ("grid2d/maze512-32-0.map", 512, 512, 96.8, 5760),
    ("grid2d/random512-10-0.map", 512, 512, 90.0, 1670),
    ("grid2d/Berlin_0_256.map", 256, 256, 73.5, 910),
];

/// The scenario file beside a map: `X.map.scen` (2D set) or `X-even-N.scen` (MAPF set).
pub fn scen_for(map: &std::path::Path) -> PathBuf {
    let with_suffix = PathBuf::from(format!("{}.scen", map.display()));
    if with_suffix.exists() {
        return with_suffix;
    }
    let stem = map.file_stem().unwrap().to_string_lossy().into_owned();
    std::fs::read_dir(map.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with(&format!("{stem}-even")) && n.ends_with(".scen")
        })
        .unwrap_or_else(|| panic!("no scenario for {}", map.display()))
}

#[test]
fn every_moving_ai_map_and_scenario_loads() {
    let Some(dir) = crate::data("movingai") else {
        return;
    };
    for &(file, w, h, pct, problems) in MAPS {
        let path = dir.join(file);
        let m = MovingAiMap::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((m.width(), m.height()), (w, h), "{file}");
        let free = m.passable_mask().iter().filter(|&&p| p).count();
        let got = (1000.0 * free as f64 / (w * h) as f64).round() / 10.0;
        assert!(
            (got - pct).abs() < 0.051,
            "{file}: {got}% passable, README says {pct}%"
        );
        let scen_path = scen_for(&path);
        let s = Scenario::load(&scen_path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.problems.len(), problems, "{file}");
        s.check_against(&scen_path, &path, &m)
            .unwrap_or_else(|e| panic!("{e}"));
        let g = m.to_occupancy(1.0).unwrap();
        assert_eq!(g.counts().free, free);
    }
}

#[test]
fn arena_first_problems_match_readme() {
    let Some(dir) = crate::data("movingai") else {
        return;
    };
    let s = Scenario::load(dir.join("grid2d/arena.map.scen")).unwrap();
    assert_eq!(s.problems[0].start, (19, 26));
    assert_eq!(s.problems[0].goal, (19, 29));
    assert_eq!(s.problems[0].optimal_length, 3.0);
    assert_eq!(s.problems[1].start, (44, 30));
    assert!((s.problems[1].optimal_length - 2.41421356).abs() < 1e-8);
}

#[test]
fn scenario_naming_another_map_is_rejected() {
    let Some(dir) = crate::data("movingai") else {
        return;
    };
    let map_path = dir.join("grid2d/arena.map");
    let m = MovingAiMap::load(&map_path).unwrap();
    let other = dir.join("grid2d/den520d.map.scen");
    let s = Scenario::load(&other).unwrap();
    let e = s
        .check_against(&other, &map_path, &m)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("den520d.map.scen") && e.contains("arena.map"),
        "{e}"
    );
}
