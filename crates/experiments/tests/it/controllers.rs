//! Controllers through the evaluation runner: the `stand` reference never moves, so its
//! episodes end only when a moving obstacle reaches it (a collision) or at the time limit; MPPI
//! reaches the environment with continuous commands (or the action grid with `discrete`).

use nav_experiments::eval::{Method, run_method};
use nav_sim::{Event, ScenarioSpec};

#[test]
fn the_stand_reference_never_moves_and_never_succeeds() {
    let mut cfg = super::smoke_config();
    cfg.sim.episode.timeout = 20.0;
    // People who do not see the robot (the stress variant): they walk into a standing one.
    let spec = ScenarioSpec::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../sim/scenarios/variants/mall-unaware.toml"
    ))
    .unwrap();
    let recs = run_method(Method::Stand, None, &cfg, &spec, &[0, 1, 2, 3, 4, 5]).unwrap();
    assert_eq!(recs.len(), 6);
    for r in &recs {
        assert!(
            r.commands.iter().all(|&c| c == (0.0, 0.0)),
            "seed {}",
            r.seed
        );
        assert!(
            r.path_length < 1e-9,
            "seed {} drove {} m",
            r.seed,
            r.path_length
        );
        assert_ne!(r.event, Event::Success, "seed {}", r.seed);
    }
    // Unaware pedestrians do walk into a standing robot (issue 12's diagnosis).
    assert!(recs.iter().any(|r| r.event == Event::Collision));
}

#[test]
fn mppi_through_the_episode_runner_drives_continuous_commands() {
    let mut cfg = super::smoke_config();
    cfg.baselines.mppi.batch_size = 100;
    let spec = ScenarioSpec::load("office").unwrap();
    let recs = run_method(Method::Mppi, None, &cfg, &spec, &[0]).unwrap();
    let on_grid = |c: &(f64, f64)| (0..cfg.sim.num_actions()).any(|a| cfg.sim.action(a) == *c);
    let off = recs[0].commands.iter().filter(|c| !on_grid(c)).count();
    assert!(
        off > recs[0].commands.len() / 2,
        "{off} of {}",
        recs[0].commands.len()
    );
    // With `discrete` it keeps to the action grid.
    cfg.baselines.mppi.discrete = true;
    let recs = run_method(Method::Mppi, None, &cfg, &spec, &[0]).unwrap();
    assert!(recs[0].commands.iter().all(on_grid));
}
