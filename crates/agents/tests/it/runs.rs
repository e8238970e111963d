//! Whole training runs (smoke profile): determinism, resume, bad state files.

use nav_agents::{AgentError, Silent, train};

use crate::common::{spec, tmp};

/// `metrics.csv` without its wall-time column (the only non-deterministic one).
fn metrics(dir: &std::path::Path) -> String {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

fn run_with_threads(threads: usize, dir: &std::path::Path) {
    let s = spec("smoke", "");
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| train(&s, dir, false, &mut Silent))
        .unwrap();
}

#[test]
fn same_seed_same_metrics_with_one_and_two_threads() {
    let (a, b, c) = (tmp("det-1t"), tmp("det-2t"), tmp("det-2t-again"));
    run_with_threads(1, &a);
    run_with_threads(2, &b);
    run_with_threads(2, &c);
    let ma = metrics(&a);
    assert_eq!(ma.lines().count(), 7, "header and six episodes:\n{ma}");
    assert!(
        ma.lines().skip(1).any(|l| !l.ends_with(",0")),
        "some gradient steps ran"
    );
    assert_eq!(ma, metrics(&b), "1 vs 2 threads");
    assert_eq!(ma, metrics(&c), "two runs, 2 threads");
    assert_eq!(
        std::fs::read_to_string(a.join("eval.csv")).unwrap(),
        std::fs::read_to_string(b.join("eval.csv")).unwrap()
    );
    let weights = |d: &std::path::Path| {
        let c = nav_cnn::checkpoint::load(&d.join("policy.safetensors")).unwrap();
        let mut w: Vec<u32> = Vec::new();
        c.network
            .visit_params(|_, _, _, v| w.extend(v.iter().map(|x| x.to_bits())));
        w
    };
    assert!(weights(&a) == weights(&b), "final weights bit-identical");
    // Another seed gives another run.
    let d = tmp("det-seed7");
    let mut s = spec("smoke", "");
    s.seed = 7;
    train(&s, &d, false, &mut Silent).unwrap();
    assert_ne!(ma, metrics(&d));
}

/// Resumes the smoke run in `dir` up to `episodes` episodes.
fn resume_to(dir: &std::path::Path, episodes: u64) -> nav_agents::Result<nav_agents::TrainSummary> {
    let s = spec("smoke", &format!("[train]\nepisodes = {episodes}\n"));
    train(&s, dir, true, &mut Silent)
}

/// A fresh smoke run of `episodes` episodes in `tmp(name)`.
fn smoke_run(name: &str, episodes: u64) -> std::path::PathBuf {
    let dir = tmp(name);
    let s = spec("smoke", &format!("[train]\nepisodes = {episodes}\n"));
    train(&s, &dir, false, &mut Silent).unwrap();
    dir
}

#[test]
fn resume_continues_and_rejects_bad_state() {
    let dir = tmp("resume");
    let mut s = spec("smoke", "[train]\nepisodes = 4\n");
    train(&s, &dir, false, &mut Silent).unwrap();
    // A second fresh run into the same folder is refused.
    let e = train(&s, &dir, false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("--resume"), "{e}");
    // Extending the run: episodes 4 and 5 are appended, 0..4 kept.
    let before = metrics(&dir);
    let extended = spec("smoke", "[train]\nepisodes = 6\n");
    let sum = train(&extended, &dir, true, &mut Silent).unwrap();
    assert_eq!(sum.episodes_run, 2);
    let after = metrics(&dir);
    assert_eq!(after.lines().count(), 7);
    assert!(after.starts_with(&before));
    // The state's header alone says how far the run got.
    let stored =
        nav_agents::state::stored_counters(&dir.join("checkpoints/state.safetensors")).unwrap();
    assert_eq!(
        (stored.episode, stored.env_steps),
        (6, sum.counters.env_steps)
    );
    let e = nav_agents::state::stored_counters(&dir.join("metrics.csv")).unwrap_err();
    assert!(e.to_string().contains("metrics.csv"), "{e}");
    // Each call is recorded with the kernels' level (the bits depend on it); the refused
    // fresh run above is not.
    let calls = std::fs::read_to_string(dir.join("invocations.csv")).unwrap();
    let rows: Vec<Vec<&str>> = calls.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0].join(","), nav_agents::train::INVOCATIONS_HEADER);
    assert_eq!(rows.len(), 3, "{calls}");
    let isa = nav_cnn::simd::isa().name();
    for (row, from) in rows[1..].iter().zip(["0", "4"]) {
        assert_eq!((row[2], row[4]), (isa, from), "{calls}");
        assert!(row[0].parse::<u64>().unwrap() > 1_700_000_000, "{calls}");
    }
    assert_eq!(sum.kernels_isa, isa);
    // Another configuration cannot resume this run.
    s.train.gamma = 0.9;
    s.config_toml = s.config_toml.replace("gamma = 0.99", "gamma = 0.9");
    let e = train(&s, &dir, true, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("another configuration"), "{e}");
    assert!(e.to_string().contains("`train.gamma` differs"), "{e}");
    // What training does not depend on may change: the comparison is of values, not text.
    let mut other = spec("smoke", "[train]\nepisodes = 6\n");
    other.config_toml = format!("note = \"not a training key\"\n{}", other.config_toml);
    assert_eq!(
        train(&other, &dir, true, &mut Silent).unwrap().episodes_run,
        0
    );
    // A truncated state file is an error naming it, not a panic.
    let state = dir.join("checkpoints/state.safetensors");
    let bytes = std::fs::read(&state).unwrap();
    std::fs::write(&state, &bytes[..bytes.len() / 2]).unwrap();
    let e = train(&extended, &dir, true, &mut Silent).unwrap_err();
    assert!(matches!(e, AgentError::State { .. }), "{e:?}");
    assert!(e.to_string().contains("state.safetensors"), "{e}");
    // A nav-cnn policy checkpoint is not a training state.
    std::fs::copy(dir.join("policy.safetensors"), &state).unwrap();
    let e = train(&extended, &dir, true, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("expected `nav-dqn-state/1`"), "{e}");
    // Resuming a folder without a run.
    let e = train(&extended, &tmp("resume-empty"), true, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("nothing to resume"), "{e}");
}

#[test]
fn bad_training_settings_name_the_key() {
    let mut s = spec("smoke", "");
    s.train.gamma = f64::NAN;
    let e = train(&s, &tmp("bad-gamma"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.gamma"), "{e}");
    let mut s = spec("smoke", "");
    s.train.batch_size = 0;
    let e = train(&s, &tmp("bad-batch"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.batch_size"), "{e}");
    let mut s = spec("smoke", "");
    s.train.shield_margin_weight = f64::NAN;
    let e = train(&s, &tmp("bad-margin"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.shield_margin_weight"), "{e}");
    let mut s = spec("smoke", "");
    s.train.shield_margin = -1.0;
    let e = train(&s, &tmp("bad-margin-2"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.shield_margin"), "{e}");
}

#[test]
fn divergence_stops_training_and_keeps_the_good_files() {
    // Rewards of ~1e29 per step: the first MSE TD loss overflows to infinity. Gradient steps
    // start after 200 env steps (episode 2 or later), so checkpoints of every episode before
    // exist and must survive intact.
    let dir = tmp("diverge");
    let s = spec(
        "smoke",
        "[sim.reward]\nlambda_dist = 1e30\n[train]\nloss = \"mse\"\nlearning_starts = 200\ncheckpoint_every = 1\neval_every = 1\n",
    );
    let e = train(&s, &dir, false, &mut Silent).unwrap_err();
    let AgentError::Diverged {
        episode,
        grad_step,
        what,
        ..
    } = &e
    else {
        panic!("expected a divergence, got {e:?}");
    };
    assert_eq!(*grad_step, 1, "{e}");
    assert_eq!(*what, "TD loss", "{e}");
    assert!(*episode >= 1, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("episode {episode}")) && msg.contains("gradient step 1"),
        "{msg}"
    );
    // Every finished episode has its row and its checkpoint; all load.
    let rows = metrics(&dir).lines().count() - 1;
    assert_eq!(rows as u64, *episode);
    for ep in 1..=*episode {
        let p = dir.join(format!("checkpoints/ep{ep:05}.safetensors"));
        nav_cnn::checkpoint::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    for f in ["best.safetensors", "policy.safetensors"] {
        nav_cnn::checkpoint::load(&dir.join(f)).unwrap();
    }
    assert!(
        !dir.join(format!("checkpoints/ep{:05}.safetensors", episode + 1))
            .exists(),
        "nothing is written after the divergence"
    );
}

#[test]
fn interrupted_and_resumed_run_equals_the_uninterrupted_one() {
    // 8 smoke episodes in one go, against 6 + resume to 8 (a stop at a checkpoint boundary,
    // checkpoint_every = 2, that is also a validation episode, eval_every = 3, as in the
    // uninterrupted run: a run's last episode always validates). Every metrics row (wall
    // time aside), every validation row and the final policy file's bytes must be equal.
    let whole = smoke_run("resume-exact-whole", 8);
    let parts = smoke_run("resume-exact-parts", 6);
    assert!(parts.join("checkpoints/replay-ep00006.bin").is_file());
    assert!(
        !parts.join("checkpoints/replay-ep00004.bin").exists(),
        "older buffers are removed"
    );
    resume_to(&parts, 8).unwrap();
    assert_eq!(metrics(&whole), metrics(&parts));
    let read = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read(&whole, "eval.csv"), read(&parts, "eval.csv"));
    for f in [
        "policy.safetensors",
        "best.safetensors",
        "checkpoints/ep00008.safetensors",
    ] {
        assert!(read(&whole, f) == read(&parts, f), "{f} differs");
    }
    // Without the saved buffer the resumed run is a different run (the check above can fail).
    std::fs::remove_dir_all(&parts).unwrap();
    let parts = smoke_run("resume-exact-parts", 6);
    std::fs::remove_file(parts.join("checkpoints/replay-ep00006.bin")).unwrap();
    resume_to(&parts, 8).unwrap();
    assert_ne!(metrics(&whole), metrics(&parts));
}

#[test]
fn full_disk_is_an_error_naming_the_file_and_keeps_the_last_good_state() {
    // /dev/full answers every write with ENOSPC: the temporary file of the next checkpoint
    // is made a link to it, so the write fails as on a full disk.
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full on this system");
        return;
    }
    let dir = smoke_run("full-disk", 4);
    let state = dir.join("checkpoints/state.safetensors");
    let before = std::fs::read(&state).unwrap();
    let tmp_ck = dir.join("checkpoints/ep00006.safetensors.tmp");
    std::os::unix::fs::symlink("/dev/full", &tmp_ck).unwrap();
    let e = nav_core::error_chain(&resume_to(&dir, 8).unwrap_err());
    assert!(e.contains("ep00006.safetensors.tmp"), "{e}");
    assert!(e.to_lowercase().contains("space"), "{e}");
    assert_eq!(
        std::fs::read(&state).unwrap(),
        before,
        "the last good state is kept"
    );
    assert!(!tmp_ck.exists(), "the partial temporary file is removed");
    assert!(!dir.join("checkpoints/ep00006.safetensors").exists());
    // And the run resumes from that state once the disk has room again.
    resume_to(&dir, 8).unwrap();
}

#[test]
fn read_only_run_folder_is_an_error_naming_the_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = smoke_run("read-only", 4);
    let ck = dir.join("checkpoints");
    std::fs::set_permissions(&ck, std::fs::Permissions::from_mode(0o555)).unwrap();
    let probe = ck.join("probe");
    if std::fs::write(&probe, b"x").is_ok() {
        // Root (as in CI containers) writes through the permission bits.
        let _ = std::fs::remove_file(&probe);
        std::fs::set_permissions(&ck, std::fs::Permissions::from_mode(0o755)).unwrap();
        eprintln!("skipped: this user can write into a read-only folder (root)");
        return;
    }
    let state = ck.join("state.safetensors");
    let before = std::fs::read(&state).unwrap();
    let e = nav_core::error_chain(&resume_to(&dir, 8).unwrap_err());
    std::fs::set_permissions(&ck, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert!(e.contains("checkpoints"), "{e}");
    assert_eq!(std::fs::read(&state).unwrap(), before);
}

#[test]
fn same_run_writes_the_same_bytes() {
    // Every file of two runs of one configuration is byte-identical, but for the wall-clock
    // fields: metrics.csv's last column, the state's `counters.wall_s` (compared with it
    // removed), invocations.csv's start times and the lock file's PID.
    let (a, b) = (tmp("bytes-a"), tmp("bytes-b"));
    let s = spec("smoke", "");
    train(&s, &a, false, &mut Silent).unwrap();
    train(&s, &b, false, &mut Silent).unwrap();
    let mut files = Vec::new();
    let mut stack = vec![a.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                files.push(p.strip_prefix(&a).unwrap().to_path_buf());
            }
        }
    }
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for f in &files {
        let name = f.to_string_lossy();
        let (x, y) = (a.join(f), b.join(f));
        match name.as_ref() {
            ".lock" => continue,
            "metrics.csv" => assert_eq!(metrics(&a), metrics(&b)),
            "invocations.csv" => {
                // Its start-time column is wall clock; the rest must agree.
                let calls = |p: &std::path::Path| -> Vec<String> {
                    std::fs::read_to_string(p)
                        .unwrap()
                        .lines()
                        .skip(1)
                        .map(|l| l.split_once(',').unwrap().1.to_string())
                        .collect()
                };
                assert_eq!(calls(&x), calls(&y));
                assert_eq!(calls(&x).len(), 1);
            }
            "checkpoints/state.safetensors" => {
                let strip = |p: &std::path::Path| {
                    let bytes = std::fs::read(p).unwrap();
                    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
                    let mut h: serde_json::Value =
                        serde_json::from_slice(&bytes[8..8 + n]).unwrap();
                    let c = h["__metadata__"]["counters"].as_str().unwrap().to_string();
                    let mut c: serde_json::Value = serde_json::from_str(&c).unwrap();
                    c.as_object_mut().unwrap().remove("wall_s");
                    h["__metadata__"]["counters"] = serde_json::Value::String(c.to_string());
                    (h.to_string(), bytes[8 + n..].to_vec())
                };
                assert!(strip(&x) == strip(&y), "{name} differs beyond wall_s");
            }
            _ => assert!(
                std::fs::read(&x).unwrap() == std::fs::read(&y).unwrap(),
                "{name} differs between two runs of one configuration"
            ),
        }
    }
}

#[test]
fn a_shield_margin_run_stores_the_verdicts_and_needs_the_shield() {
    // With the loss on, the replay buffer saved at the last checkpoint holds the filter's
    // verdicts (some transitions with rejected actions), and the run differs from the
    // default one; with sim.shield off the key is refused by name.
    let mut s = spec("smoke", "");
    s.train.episodes = 4;
    s.train.shield_margin_weight = 1.0;
    let dir = tmp("margin-run");
    train(&s, &dir, false, &mut Silent).unwrap();
    let codec = nav_agents::ObsCodec::for_local_map(&s.local_map);
    let mut f = std::fs::File::open(dir.join("checkpoints/replay-ep00004.bin")).unwrap();
    let (buf, _) = nav_agents::ReplayBuffer::read_from(
        codec,
        nav_sim::AUX_LEN,
        s.train.replay_capacity,
        &mut f,
    )
    .unwrap();
    let mut b = nav_agents::SampledBatch::default();
    let labelled = (0..buf.len())
        .filter(|&k| {
            buf.get(k, &mut b);
            b.unsafe_actions[0] != 0
        })
        .count();
    assert!(labelled > 0, "no verdicts among {} transitions", buf.len());
    let mut plain = s.clone();
    plain.train.shield_margin_weight = 0.0;
    let other = tmp("margin-run-plain");
    train(&plain, &other, false, &mut Silent).unwrap();
    assert_ne!(metrics(&dir), metrics(&other));
    let mut off = s.clone();
    off.sim.shield.horizon = 0.0;
    let e = train(&off, &tmp("margin-no-shield"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.shield_margin_weight"), "{e}");
}

#[test]
fn a_crowd_validation_run_writes_its_columns_and_its_rule_needs_them() {
    // With train.crowd_validation the eval.csv rows carry the crowd pass's rates, the training
    // itself is the same run (metrics.csv equal), and the rule that reads them is refused by
    // name without them.
    let mut s = spec("smoke", "");
    s.train.episodes = 4;
    s.train.eval_every = 2;
    s.train.crowd_validation = 40;
    s.train.best_by = nav_agents::BestBy::UnshieldedAndCrowd;
    let dir = tmp("crowd-val-run");
    train(&s, &dir, false, &mut Silent).unwrap();
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let mut lines = eval.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .ends_with(",sr_off,cr_off,timeout_off,sr_crowd,cr_crowd,timeout_crowd"),
        "{eval}"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{eval}");
    for r in &rows {
        assert_eq!(r.len(), 14, "{eval}");
        let rates: Vec<f64> = r[11..].iter().map(|x| x.parse().unwrap()).collect();
        assert!((rates.iter().sum::<f64>() - 1.0).abs() < 1e-3, "{eval}");
    }
    let mut plain = s.clone();
    plain.train.crowd_validation = 0;
    plain.train.best_by = nav_agents::BestBy::Unshielded;
    let other = tmp("crowd-val-plain");
    train(&plain, &other, false, &mut Silent).unwrap();
    assert_eq!(
        metrics(&dir),
        metrics(&other),
        "the pass must not touch training"
    );
    let mut bad = plain.clone();
    bad.train.best_by = nav_agents::BestBy::UnshieldedAndCrowd;
    let e = train(&bad, &tmp("crowd-val-bad"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.best_by"), "{e}");
    let mut bad = s.clone();
    bad.train.crowd_validation = 501;
    let e = train(&bad, &tmp("crowd-val-many"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.crowd_validation"), "{e}");
}

#[test]
fn a_crowd_training_run_keeps_its_layouts_and_changes_its_episodes() {
    // train.crowd_training draws the people from a stream of its own: the layouts (drawn from
    // the episode stream) are the plain run's, the episodes are not; a bad range is refused.
    let mut s = spec("smoke", "");
    s.train.episodes = 4;
    let plain = tmp("crowd-train-plain");
    train(&s, &plain, false, &mut Silent).unwrap();
    s.train.crowd_training = [30, 60];
    let dir = tmp("crowd-train-run");
    train(&s, &dir, false, &mut Silent).unwrap();
    let column = |d: &std::path::Path, i: usize| -> Vec<String> {
        metrics(d)
            .lines()
            .map(|l| l.split(',').nth(i).unwrap().to_string())
            .collect()
    };
    assert_eq!(column(&dir, 1), column(&plain, 1), "layouts");
    assert_ne!(metrics(&dir), metrics(&plain));
    s.train.crowd_training = [60, 30];
    let e = train(&s, &tmp("crowd-train-bad"), false, &mut Silent).unwrap_err();
    assert!(e.to_string().contains("train.crowd_training"), "{e}");
}

/// A soft actor-critic smoke run of `episodes` episodes in `dir` (fresh, or resumed).
fn sac_run(dir: &std::path::Path, episodes: u64, resume: bool) -> nav_agents::Result<()> {
    let s = spec(
        "smoke",
        &format!(
            "[train]\nagent = \"sac\"\nshield_margin_weight = 0.0\nn_step = 1\nepisodes = {episodes}\n"
        ),
    );
    let cfg = nav_agents::SacConfig::of_run(&s.train);
    nav_agents::train_sac(&s, &cfg, dir, resume, &mut Silent).map(|_| ())
}

#[test]
fn an_interrupted_soft_actor_critic_run_resumes_to_the_uninterrupted_one() {
    // As the DQN's test above: 8 episodes in one go against 6 + resume to 8, with gradient
    // steps before the stop (so the networks, optimisers, temperature and buffer all matter).
    let whole = tmp("sac-resume-whole");
    sac_run(&whole, 8, false).unwrap();
    let parts = tmp("sac-resume-parts");
    sac_run(&parts, 6, false).unwrap();
    let grad_steps = |d: &std::path::Path| -> u64 {
        let m = metrics(d);
        let last = m.lines().last().unwrap().to_string();
        last.split(',').nth(9).unwrap().parse().unwrap()
    };
    assert!(grad_steps(&parts) > 0, "no gradient step before the stop");
    assert!(parts.join("checkpoints/state.safetensors").is_file());
    assert!(parts.join("checkpoints/replay-ep00006.bin").is_file());
    // A fresh run cannot start in it, and a DQN cannot resume it.
    let e = sac_run(&parts, 8, false).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    let e = resume_to(&parts, 8).unwrap_err();
    assert!(format!("{e}").contains("nav-sac-state/1"), "{e}");
    sac_run(&parts, 8, true).unwrap();
    // (The state files differ in their wall time and their train.episodes, not their tensors.)
    assert_eq!(metrics(&whole), metrics(&parts));
    let read = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read(&whole, "eval.csv"), read(&parts, "eval.csv"));
    for f in [
        "policy.safetensors",
        "best.safetensors",
        "checkpoints/ep00008.safetensors",
    ] {
        assert!(read(&whole, f) == read(&parts, f), "{f} differs");
    }
    // Without the saved buffer the resumed run departs (the check above can fail).
    let parts = tmp("sac-resume-parts");
    sac_run(&parts, 6, false).unwrap();
    std::fs::remove_file(parts.join("checkpoints/replay-ep00006.bin")).unwrap();
    sac_run(&parts, 8, true).unwrap();
    assert_ne!(metrics(&whole), metrics(&parts));
}
