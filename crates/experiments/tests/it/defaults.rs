//! The defaults the lower crates offer library users are the `nav` binary's defaults.

use nav_experiments::config::Config;

#[test]
fn the_paper_network_of_nav_cnn_is_the_default_model() {
    let cfg = Config::embedded_default().unwrap();
    assert_eq!(cfg.model, nav_cnn::ModelConfig::paper());
    let net = nav_cnn::Network::new(&nav_cnn::ModelConfig::paper(), 1).unwrap();
    assert_eq!(net.param_count(), 279_199);
}

#[test]
fn each_crate_default_is_the_embedded_default_section() {
    let cfg = Config::embedded_default().unwrap();
    assert_eq!(cfg.sim, nav_sim::SimConfig::default(), "[sim]");
    assert_eq!(cfg.lidar, nav_grid::ScanGeometry::default(), "[lidar]");
    assert_eq!(
        cfg.local_map,
        nav_grid::LocalMapConfig::default(),
        "[local_map]"
    );
    assert_eq!(
        cfg.baselines,
        nav_baselines::BaselinesConfig::default(),
        "[baselines]"
    );
    assert_eq!(cfg.train, nav_agents::TrainConfig::default(), "[train]");
    assert_eq!(
        cfg.experiment,
        nav_experiments::config::ExperimentConfig::default(),
        "[experiment]"
    );
}

/// The mall's default crowd is one person per the HCM's LOS A pedestrian space on its mean
/// walkable floor, the figure quoted in docs/metrics.md ("Crowd density").
#[test]
fn the_malls_default_crowd_is_level_of_service_a_on_its_walkable_floor() {
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/metrics.md"),
    )
    .unwrap();
    let quote = "Pedestrian Space > ";
    let at = doc
        .find(quote)
        .expect("docs/metrics.md quotes the LOS A space")
        + quote.len();
    let space: f64 = doc[at..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let spec = nav_sim::ScenarioSpec::load("mall").unwrap();
    let n = spec.split.test as usize;
    let area = nav_experiments::suite::mean_walkable_area(&spec, n, 0.25).unwrap();
    assert_eq!(
        spec.obstacles.pedestrians,
        (area / space).round() as usize,
        "{area} m² / {space} m² per person"
    );
    assert!(doc.contains(&format!("{area:.1} m²")), "{area:.1} m²");
    assert!(doc.contains(&format!("{area:.1} / {space} = {:.1}", area / space)));
    assert_eq!(
        spec.obstacles.pedestrian_model,
        nav_sim::PedestrianModel::SocialForce
    );
}
