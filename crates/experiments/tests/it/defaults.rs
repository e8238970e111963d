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
    assert_eq!(cfg.train, nav_dqn::TrainConfig::default(), "[train]");
    assert_eq!(
        cfg.experiment,
        nav_experiments::config::ExperimentConfig::default(),
        "[experiment]"
    );
}
