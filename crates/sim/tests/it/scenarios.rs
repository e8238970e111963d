//! Every scenario family generates valid episodes over many seeds; bad family files are
//! rejected with the file and the field.

use nav_sim::{Scenario, ScenarioSpec, Subset, World};

use crate::sim_cfg;

#[test]
fn every_family_generates_reachable_tasks() {
    for family in ["warehouse", "office", "factory", "mall"] {
        let spec = ScenarioSpec::load(family).unwrap();
        for seed in 0..12 {
            let sc = Scenario::generate(&spec, seed, 0.25).unwrap_or_else(|e| panic!("{e}"));
            let d =
                ((sc.goal[0] - sc.start[0]).powi(2) + (sc.goal[1] - sc.start[1]).powi(2)).sqrt();
            assert!(
                (8.0 - 0.15..=14.0 + 0.15).contains(&d),
                "{family} {seed}: {d}"
            );
            assert!(sc.shortest_path.is_finite() && sc.shortest_path >= d - 0.2);
            let w = World::new(&sc, &sim_cfg().robot, seed).unwrap();
            assert!(
                w.clearance() > 0.1,
                "{family} {seed}: robot starts too close"
            );
            assert_eq!(w.pedestrians.len(), spec.obstacles.pedestrians);
        }
    }
}

#[test]
fn warehouse_split_is_350_50_100() {
    let spec = ScenarioSpec::load("warehouse").unwrap();
    assert_eq!(spec.split.seeds(Subset::Train), 0..350);
    assert_eq!(spec.split.seeds(Subset::Val), 350..400);
    assert_eq!(spec.split.seeds(Subset::Test), 400..500);
}

#[test]
fn bad_family_files_name_the_field() {
    let good = nav_sim::scenario::BUILTIN[0].1;
    let cases = [
        (
            good.replace("family = \"warehouse\"", "family = \"castle\""),
            "unknown family",
        ),
        (
            good.replace("pedestrians = 6", "pedestrians = -2"),
            "pedestrians",
        ),
        (
            good.replace("aisle_width = 2.2", "aisle_width = -1.0"),
            "warehouse.aisle_width",
        ),
        (good.replace("[task]", "[task]\nspeed = 3"), "unknown field"),
        (good.replace("width = 30.0", "width = nan"), "width"),
    ];
    for (text, needle) in cases {
        let dir = std::env::temp_dir().join(format!("nav-sim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let e = ScenarioSpec::load(p.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.toml") && e.contains(needle),
            "{needle}: {e}"
        );
    }
}

#[test]
fn impossible_scenarios_fail_fast_with_an_error() {
    let mut spec = ScenarioSpec::load("mall").unwrap();
    spec.obstacles.pedestrians = 500;
    spec.obstacles.pedestrian_radius = 1.5;
    let sc = Scenario::generate(&spec, 0, 0.25).unwrap();
    let e = World::new(&sc, &sim_cfg().robot, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot place pedestrian"), "{e}");
    let mut spec = ScenarioSpec::load("office").unwrap();
    spec.task.distance = [80.0, 90.0];
    let e = Scenario::generate(&spec, 0, 0.25).unwrap_err().to_string();
    assert!(e.contains("no reachable start/goal"), "{e}");
}

#[test]
fn map_layouts_merge_cells_into_few_rectangles_and_keep_every_cell() {
    let Some(dir) = nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "data") else {
        return;
    };
    for (file, res) in [
        ("rosmaps/turtlebot3_house/turtlebot3_house.yaml", 1.0),
        ("rosmaps/pal_small_office/map.yaml", 1.0),
        ("movingai/mapf/room-64-64-8.map", 0.25),
    ] {
        let path = dir.join(file);
        let g = nav_grid::load_any_map(&path, res).unwrap();
        let (w, h, rects) = nav_sim::map_rects(&path, res).unwrap();
        let blocked = g
            .cells()
            .iter()
            .filter(|c| **c != nav_grid::Cell::Free)
            .count();
        let area: f64 = rects
            .iter()
            .map(|r| (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]))
            .sum();
        let cell = g.resolution() * g.resolution();
        assert!(
            (area / cell - blocked as f64).abs() < 0.5,
            "{file}: rectangles cover {} cells, {blocked} blocked",
            area / cell
        );
        assert!(
            rects.len() * 4 < blocked,
            "{file}: {} rectangles for {blocked} cells",
            rects.len()
        );
        assert!((w - g.width() as f64 * g.resolution()).abs() < 1e-9 && h > 0.0);
        // Tasks on a real map: the robot must find start/goal pairs with a path.
        let mut template = ScenarioSpec::load("office").unwrap();
        template.task.distance = [2.0, 6.0];
        let spec = ScenarioSpec::from_map(&path, &template);
        let sc = Scenario::generate(&spec, 0, 0.2).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(sc.shortest_path.is_finite());
    }
}

#[test]
fn a_tiny_map_is_an_error_not_a_panic() {
    let dir = std::env::temp_dir().join(format!("nav-sim-tiny-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let map = dir.join("tiny.map");
    std::fs::write(&map, "type octile\nheight 1\nwidth 3\nmap\n...\n").unwrap();
    let mut template = ScenarioSpec::load("office").unwrap();
    template.task.distance = [0.5, 2.0];
    template.task.clearance = 0.0;
    let mut spec = ScenarioSpec::from_map(&map, &template);
    if let Some(m) = spec.map.as_mut() {
        m.movingai_resolution = 0.4;
    }
    match Scenario::generate(&spec, 0, 0.05) {
        Err(e) => assert!(!e.to_string().is_empty()),
        Ok(sc) => {
            let e = World::new(&sc, &sim_cfg().robot, 0)
                .unwrap_err()
                .to_string();
            assert!(e.contains("too small"), "{e}");
        }
    }
}

/// The built-in `barn` family pointed at `../shared/data/barn`.
fn barn_spec() -> Option<ScenarioSpec> {
    let dir = nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "data/barn")?;
    let mut spec = ScenarioSpec::load("barn").unwrap();
    spec.barn.as_mut().unwrap().data = dir.display().to_string();
    Some(spec)
}

#[test]
fn every_barn_world_has_its_cylinders_a_free_start_and_the_challenge_rules() {
    let Some(spec) = barn_spec() else { return };
    let dir = std::path::PathBuf::from(&spec.barn.as_ref().unwrap().data);
    let worlds = nav_grid::barn::load_cylinders(&dir.join("barn_cylinders.csv")).unwrap();
    assert_eq!(spec.split.seeds(Subset::Test), 0..300);
    for seed in 0..300u64 {
        let sc = Scenario::generate(&spec, seed, 0.25).unwrap();
        assert_eq!(
            sc.layout.discs.len(),
            worlds[seed as usize].len(),
            "world {seed}"
        );
        // run.py: the goal is 10 m straight ahead (+y) of the start; 100 s; 1 m.
        assert!((sc.goal[1] - sc.start[1] - 10.0).abs() < 1e-9 && sc.goal[0] == sc.start[0]);
        assert_eq!((sc.timeout, sc.goal_radius), (Some(100.0), Some(1.0)));
        let reference = sc.reference_length.unwrap();
        assert!(
            (10.0..20.0).contains(&reference),
            "world {seed}: {reference}"
        );
        let w = World::new(&sc, &sim_cfg().robot, seed).unwrap();
        assert!(
            w.clearance() > 0.2,
            "world {seed}: the robot starts touching a cylinder"
        );
        assert!(
            sc.layout.distance(sc.goal, 1.0) > 0.3,
            "world {seed}: goal blocked"
        );
    }
}

#[test]
fn a_missing_barn_folder_is_an_error_naming_it() {
    let mut spec = ScenarioSpec::load("barn").unwrap();
    spec.barn.as_mut().unwrap().data = "/nonexistent/barn".into();
    let e = Scenario::generate(&spec, 0, 0.25).unwrap_err().to_string();
    assert!(
        e.contains("/nonexistent/barn") && e.contains("NAV_BARN_DATA"),
        "{e}"
    );
}
