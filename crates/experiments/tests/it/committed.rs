//! The committed results that come from kept logs are what those logs give today.

use std::path::{Path, PathBuf};

use nav_experiments::runner::Ctx;
use nav_experiments::suite::{Experiment, run};

use crate::tmp;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// Figure 2 of the default protocol (`docs/results/2026-12-15-protocol-default/convergence/`)
/// is rebuilt from the training logs kept in `docs/results/2026-12-18-convergence-logs/`,
/// training nothing: the same `results.json`, byte for byte, and the same `table.md` but for the
/// commit it names, at the committed seed count.
/// Fails (instead of training for an hour) when a log it needs is not kept, for example
/// because the default configuration changed and with it the runs' folder names.
#[test]
fn committed_figure_2_is_what_the_kept_logs_give() {
    rebuilt_from_kept_logs(
        "docs/results/2026-12-15-protocol-default/convergence",
        "docs/results/2026-12-18-convergence-logs",
        None,
    );
}

/// The same for the paper profile's Figure 2 (`docs/results/2026-12-21-protocol-paper/`),
/// at the seeds kept so far (its `results.json` says how many).
#[test]
fn committed_paper_profile_figure_2_is_what_the_kept_logs_give() {
    rebuilt_from_kept_logs(
        "docs/results/2026-12-21-protocol-paper/convergence",
        "docs/results/2026-12-21-protocol-paper/convergence-logs",
        Some("paper"),
    );
}

/// `docs/reproduction.md` is what `nav reproduction` makes of the committed result folders.
#[test]
fn the_reproduction_page_is_what_the_committed_results_give() {
    let page = nav_experiments::suite::reproduction_page(
        &repo(),
        &nav_experiments::suite::Sources::default(),
    )
    .unwrap();
    let committed = std::fs::read_to_string(repo().join("docs/reproduction.md")).unwrap();
    assert!(
        committed == page,
        "docs/reproduction.md differs from the committed results: run `nav reproduction`"
    );
}

/// The README's headline table is what `nav reproduction` reads from the committed results.
#[test]
fn the_readme_headline_table_is_what_the_committed_results_give() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let table = nav_experiments::suite::headline_table(&repo()).unwrap();
    let expected = nav_experiments::suite::with_headline(&readme, &table).unwrap();
    assert!(
        readme == expected,
        "README.md's headline table differs from the committed results: run `nav reproduction`"
    );
}

/// The keys whose default changed on 2026-12-24 (both revisions), at their earlier values.
const PRE_2026_12_24_DEFAULT: &[&str] = &[
    "train.unshielded_validation=false",
    "train.best_by=shielded",
    "train.random_tasks=false",
    "train.shield_margin_weight=0",
    "sim.reward.time_cost=0",
];

fn rebuilt_from_kept_logs(results: &str, kept: &str, profile: Option<&str>) {
    let committed = repo().join(results);
    let want = std::fs::read_to_string(committed.join("results.json")).unwrap();
    let seeds = serde_json::from_str::<serde_json::Value>(&want).unwrap()["seeds"]
        .as_u64()
        .expect("results.json: seeds");
    let work = tmp(&format!(
        "committed-figure-2-{}",
        profile.unwrap_or("default")
    ));
    let logs = work.join("logs");
    copy_dir(&repo().join(kept), &logs);
    // A file where the run folders would go: any training fails at once.
    let runs = work.join("runs-must-not-be-used");
    std::fs::write(&runs, "").unwrap();
    let mut sets = vec![format!("experiment.convergence_seeds={seeds}")];
    if profile.is_none() {
        // The default's Figure 2 stays as committed until a rerun is cheap (issue 36): it was
        // trained before 2026-12-24, under the configuration of then, which these keys restore
        // (and among unaware warehouse workers, a scenario property outside the run's name).
        sets.extend(PRE_2026_12_24_DEFAULT.iter().map(|s| s.to_string()));
    }
    let cfg = nav_experiments::config::load_with_profile(profile, None, &sets).unwrap();
    let ctx = Ctx {
        cfg,
        profile: profile.unwrap_or("default").into(),
        out: work.join("out"),
        runs,
        shard: (0, 1),
        commit: "test".into(),
        train_only: false,
        logs: Some(logs),
        policy: None,
    };
    if let Err(e) = run(&ctx, Experiment::Convergence, None) {
        panic!(
            "Figure 2 ({results}) could not be rebuilt from the logs in {kept} without \
             training ({e:#}): is a log missing, or did the configuration change the run \
             folders' names?"
        );
    }
    let got = std::fs::read_to_string(work.join("out/results.json")).unwrap();
    assert_eq!(
        got, want,
        "{results}/results.json rebuilt from the kept logs, byte for byte"
    );
}
