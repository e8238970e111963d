//! The `stand` reference controller: it never moves, so its episodes end only when a moving
//! obstacle reaches it (a collision) or at the time limit, never in success.

use nav_experiments::eval::{Method, run_method};
use nav_sim::{Event, ScenarioSpec};

#[test]
fn the_stand_reference_never_moves_and_never_succeeds() {
    let mut cfg = super::smoke_config();
    cfg.sim.episode.timeout = 20.0;
    let spec = ScenarioSpec::load("mall").unwrap();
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
    // The crowded mall's pedestrians do walk into a standing robot (issue 12's diagnosis).
    assert!(recs.iter().any(|r| r.event == Event::Collision));
}
