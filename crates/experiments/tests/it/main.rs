//! Smoke-profile runs of every experiment: the outputs have the expected shape, the same
//! seed gives the same episodes, sharded runs merge to the unsharded result, and merge
//! refuses another protocol.
#![allow(clippy::unwrap_used)]

mod cache;
mod committed;
mod controllers;
mod defaults;
mod paper;

use std::path::{Path, PathBuf};

use nav_experiments::config::Config;
use nav_experiments::runner::{Ctx, UnitResult, merge};
use nav_experiments::suite::{Experiment, report, run};

fn smoke_config() -> Config {
    // The binary's loader: the embedded default with the smoke profile over it.
    nav_experiments::config::load_with_profile(Some("smoke"), None, &[]).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn ctx(out: &Path, runs: &Path, shard: (usize, usize)) -> Ctx {
    Ctx {
        cfg: smoke_config(),
        profile: "smoke".into(),
        out: out.into(),
        runs: runs.into(),
        shard,
        commit: "test".into(),
        train_only: false,
        logs: None,
        policy: None,
    }
}

/// The units' episodes without the timing fields (the only non-deterministic values).
fn episodes(out: &Path) -> Vec<String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("units"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let mut u: UnitResult = serde_json::from_slice(&std::fs::read(f).unwrap()).unwrap();
            u.decision_us.clear();
            for e in &mut u.episodes {
                e.pl_mean_ms = 0.0;
                e.pl_first_ms = 0.0;
            }
            serde_json::to_string(&u).unwrap()
        })
        .collect()
}

#[test]
fn compare_is_reproducible_resumable_and_shardable() {
    let runs = tmp("cmp-runs");
    let a = tmp("cmp-a");
    let table = run(&ctx(&a, &runs, (0, 1)), Experiment::Compare, None).unwrap();
    for row in [
        "| A* |",
        "| DWA |",
        "| Standard DQN |",
        "| CNN-DQN (proposed) |",
        "| Standard DQN (no shield) |",
        "| CNN-DQN (proposed, no shield) |",
    ] {
        assert!(table.contains(row), "{row} missing:\n{table}");
    }
    assert!(!table.contains("Incomplete"));
    // 6 rows (the four methods, the two learned ones also without the shield) x 4 episodes
    // in units of 2.
    assert_eq!(episodes(&a).len(), 12);
    for f in [
        "table.md",
        "results.json",
        "protocol.json",
        "experiment.json",
    ] {
        assert!(a.join(f).is_file(), "{f}");
    }
    // Same seed, fresh runs folder (so the policies are retrained): same episodes.
    let (runs2, b) = (tmp("cmp-runs2"), tmp("cmp-b"));
    run(&ctx(&b, &runs2, (0, 1)), Experiment::Compare, None).unwrap();
    assert_eq!(episodes(&a), episodes(&b));
    // Rerunning skips finished units; a deleted unit is recomputed identically.
    let first = std::fs::read_dir(a.join("units"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(&first).unwrap();
    run(&ctx(&a, &runs, (0, 1)), Experiment::Compare, None).unwrap();
    assert_eq!(episodes(&a), episodes(&b));
    // Two shards, merged, give the same units.
    let (s0, s1) = (tmp("cmp-s0"), tmp("cmp-s1"));
    let t0 = run(&ctx(&s0, &runs, (0, 2)), Experiment::Compare, None).unwrap();
    assert!(t0.contains("Incomplete: 6 of 12"), "{t0}");
    run(&ctx(&s1, &runs, (1, 2)), Experiment::Compare, None).unwrap();
    let m = tmp("cmp-merged");
    assert_eq!(merge(&m, &[s0, s1.clone()]).unwrap(), 12);
    assert_eq!(episodes(&m), episodes(&a));
    // Another protocol cannot be merged in.
    let mut other = ctx(&tmp("cmp-other"), &runs, (0, 1));
    other.cfg.sim.episode.goal_radius = 0.5;
    run(&other, Experiment::Compare, None).unwrap();
    let e = merge(&m, &[other.out.clone()]).unwrap_err();
    assert!(e.to_string().contains("protocol differs"), "{e}");
    assert!(e.to_string().contains("config_hash is \""), "{e}");
    // Nor written into the same folder.
    other.out = a.clone();
    let e = run(&other, Experiment::Compare, None).unwrap_err();
    assert!(e.to_string().contains("another protocol"), "{e}");
    assert!(e.to_string().contains("config_hash is \""), "{e}");
}

#[test]
fn every_other_experiment_runs_in_the_smoke_profile() {
    let runs = tmp("all-runs");
    let results = tmp("all-results");
    for (exp, rows) in [
        (
            Experiment::Ablation,
            vec![
                "Model A",
                "Model B",
                "Full framework",
                "3x3-only",
                "5x5-only",
                "| only this / only full | p (SR, McNemar) | Holm |",
            ],
        ),
        (
            Experiment::Generalize,
            vec!["Static office", "Dynamic factory", "Crowded mall"],
        ),
        (
            Experiment::Convergence,
            vec![
                "Standard DQN",
                "CNN-DQN",
                "KS test on the per-seed steady values",
                "reference reward",
            ],
        ),
        (
            Experiment::Interpret,
            vec![
                "| 0.0-0.1 |",
                "3x3 branch",
                "statement by statement",
                "5x5: consistently high",
            ],
        ),
    ] {
        let out = results.join(exp.name());
        let t = run(&ctx(&out, &runs, (0, 1)), exp, None).unwrap();
        for r in rows {
            assert!(t.contains(r), "{}: `{r}` missing:\n{t}", exp.name());
        }
    }
    // Table 2 tests every variant against the full framework, not the full one itself.
    let t2 = std::fs::read_to_string(results.join("ablation/table.md")).unwrap();
    let checked = ["| Model A", "| Model B", "| Full framework |"];
    let lines: Vec<&str> = t2
        .lines()
        .filter(|l| checked.iter().any(|c| l.starts_with(c)))
        .collect();
    assert_eq!(lines.len(), checked.len(), "{t2}");
    for line in lines {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(cells.len(), 14, "twelve columns: {line}");
        let tested = !line.starts_with("| Full");
        assert_eq!(cells[10].contains(" / "), tested, "{line}");
        assert_eq!(cells[11] != "–", tested, "{line}");
    }
    assert!(results.join("convergence/convergence.svg").is_file());
    assert!(results.join("convergence/success.svg").is_file());
    let fig = std::fs::read_to_string(results.join("convergence/convergence.svg")).unwrap();
    assert!(
        fig.contains("reference return"),
        "Figure 2's y-axis names the reference reward"
    );
    assert!(results.join("interpret/interpret.svg").is_file());
    let (md, html) = report(&results).unwrap();
    let md = std::fs::read_to_string(md).unwrap();
    assert!(md.contains("# ablation") && md.contains("# interpret"));
    assert!(std::fs::read_to_string(html).unwrap().contains("<svg"));
}

/// `nav convergence --logs`: the first run trains and keeps every log; with the runs gone
/// the figure is rebuilt from the logs alone, to the same numbers, training nothing; a
/// missing log is trained again, alone.
#[test]
fn convergence_rebuilds_from_kept_logs_and_trains_only_what_is_missing() {
    let (runs, logs, results) = (tmp("logs-runs"), tmp("logs-kept"), tmp("logs-results"));
    let with_logs = |out: &str| {
        let mut c = ctx(&results.join(out), &runs, (0, 1));
        c.logs = Some(logs.clone());
        c
    };
    let json = |out: &str| std::fs::read_to_string(results.join(out).join("results.json")).unwrap();
    run(&with_logs("a"), Experiment::Convergence, None).unwrap();
    let kept: Vec<PathBuf> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let seeds = smoke_config().experiment.convergence_seeds;
    assert_eq!(kept.len(), 2 * seeds, "a log per method and seed: {kept:?}");
    for k in &kept {
        for f in ["metrics.csv", "config.toml", "eval.csv", "invocations.csv"] {
            assert!(k.join(f).is_file(), "{f} kept in {}", k.display());
        }
    }
    std::fs::remove_dir_all(&runs).unwrap();
    run(&with_logs("b"), Experiment::Convergence, None).unwrap();
    assert!(!runs.exists(), "nothing was trained");
    assert_eq!(json("a"), json("b"));
    let gone = kept
        .iter()
        .find(|k| k.to_string_lossy().contains("cnn-dqn"))
        .unwrap();
    std::fs::remove_dir_all(gone).unwrap();
    run(&with_logs("c"), Experiment::Convergence, None).unwrap();
    let trained: Vec<_> = std::fs::read_dir(&runs).unwrap().collect();
    assert_eq!(trained.len(), 1, "only the missing run was trained");
    assert!(gone.join("metrics.csv").is_file(), "and its log kept again");
    assert_eq!(json("a"), json("c"));
    // Two logs missing, and one of the two runs cannot be trained (a file stands where its
    // folder goes): the call fails, but the other run's log is kept, and the next call
    // trains only the run that failed.
    std::fs::remove_dir_all(&runs).unwrap();
    std::fs::create_dir_all(&runs).unwrap();
    let blocked = kept
        .iter()
        .find(|k| k.to_string_lossy().contains("mlp-dqn"))
        .unwrap();
    for k in [gone, blocked] {
        std::fs::remove_dir_all(k).unwrap();
    }
    let in_the_way = runs.join(blocked.file_name().unwrap());
    std::fs::write(&in_the_way, "not a run folder").unwrap();
    assert!(run(&with_logs("d"), Experiment::Convergence, None).is_err());
    assert!(
        gone.join("metrics.csv").is_file(),
        "the run that ended kept its log"
    );
    assert!(!blocked.exists());
    std::fs::remove_file(&in_the_way).unwrap();
    std::fs::remove_dir_all(runs.join(gone.file_name().unwrap())).unwrap();
    run(&with_logs("e"), Experiment::Convergence, None).unwrap();
    let trained: Vec<_> = std::fs::read_dir(&runs).unwrap().collect();
    assert_eq!(
        trained.len(),
        1,
        "only the failed run was trained: {trained:?}"
    );
    assert_eq!(json("a"), json("e"));
}
