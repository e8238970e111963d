//! The unit cache: a finished unit is reused while everything its episodes depend on is
//! unchanged, and run again when the scenario file, the configuration or the policy changes
//! (a family file edited in place used to leave its stale units in the tables).

use std::path::Path;

use nav_experiments::eval::Method;
use nav_experiments::runner::{UnitResult, chunked, run_units};
use nav_sim::Event;

const MALL: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../sim/scenarios/mall.toml"
));

fn unit_file(out: &Path) -> std::path::PathBuf {
    let files: Vec<_> = std::fs::read_dir(out.join("units"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

fn read(path: &Path) -> UnitResult {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_cached_unit_is_rerun_when_its_family_file_or_configuration_changes() {
    let dir = super::tmp("cache");
    let out = dir.join("out");
    std::fs::create_dir_all(&dir).unwrap();
    let family = dir.join("mall.toml");
    std::fs::write(&family, MALL).unwrap();
    let mut cfg = super::smoke_config();
    cfg.sim.episode.timeout = 5.0;
    let ctx = super::ctx(&out, &dir.join("runs"), (0, 1));
    let units = |cfg: &nav_experiments::config::Config| {
        chunked(
            "stand",
            "mall",
            Method::Stand,
            None,
            cfg,
            family.to_str().unwrap(),
            &[3],
            1,
        )
    };

    let first = run_units(&ctx, &units(&cfg)).unwrap();
    assert_eq!(first.len(), 1);
    let path = unit_file(&out);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(read(&path).inputs.len(), 16);

    // Unchanged inputs: reused as they are (a rerun would store other latencies).
    let again = run_units(&ctx, &units(&cfg)).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    assert_eq!(again[0].inputs, first[0].inputs);

    // The family file edited in place (no pedestrians): run again, on the new file. A robot
    // that stands in an empty hall can only time out.
    std::fs::write(&family, MALL.replace("pedestrians = 88", "pedestrians = 0")).unwrap();
    let edited = run_units(&ctx, &units(&cfg)).unwrap();
    assert_ne!(edited[0].inputs, first[0].inputs);
    assert_eq!(read(&path).inputs, edited[0].inputs);
    assert_eq!(edited[0].episodes[0].outcome, Event::Timeout);

    // A configuration key the episodes read (the simulator's time limit): run again.
    cfg.sim.episode.timeout = 4.0;
    let longer = run_units(&ctx, &units(&cfg)).unwrap();
    assert_ne!(longer[0].inputs, edited[0].inputs);
    assert!(longer[0].episodes[0].time <= 4.0 + 1e-9);

    // A unit file from before fingerprints (no `inputs`): run again, not trusted.
    let mut old: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    old.as_object_mut().unwrap().remove("inputs");
    std::fs::write(&path, serde_json::to_vec(&old).unwrap()).unwrap();
    let rerun = run_units(&ctx, &units(&cfg)).unwrap();
    assert_eq!(rerun[0].inputs, longer[0].inputs);
    assert_eq!(read(&path).inputs, longer[0].inputs);
}
