//! One writer per folder, and runs killed at random moments that resume to the uninterrupted result.

use crate::*;

#[test]
fn a_run_folder_has_one_writer_and_a_killed_writer_leaves_no_lock() {
    // A first `nav train` (a longer smoke run) holds the folder; a second one, fresh or
    // --resume, is refused naming the first's PID; after a SIGKILL of the first, --resume
    // takes the folder over.
    let dir = tmp("lock-run");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let mut first = nav()
        .args([
            "-q",
            "--profile",
            "smoke",
            "--set",
            "train.episodes=400",
            "train",
        ])
        .args(["--out", d, "--threads", "1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the first checkpoint (state file) so that --resume has something to resume.
    let state = dir.join("checkpoints/state.safetensors");
    let t0 = std::time::Instant::now();
    while !state.exists() {
        assert!(t0.elapsed().as_secs() < 120, "no checkpoint after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let pid = first.id().to_string();
    for resume in [false, true] {
        let mut cmd = nav();
        if resume {
            cmd.args(["-q", "train", "--resume", d]);
        } else {
            cmd.args(["-q", "--profile", "smoke", "train", "--out", d]);
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("in use by process") && err.contains(&pid),
            "{err}"
        );
    }
    first.kill().unwrap();
    first.wait().unwrap();
    let o = nav()
        .args(["-q", "train", "--resume", d, "--set", "train.episodes=401"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // It starts training (past the lock) and is stopped again; a refusal would end at once.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let mut o = o;
    let ended = o.try_wait().unwrap();
    o.kill().ok();
    let o = o.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("in use by"), "{err}");
    assert!(ended.is_none(), "the resumed run ended at once: {err}");
}

/// How many SIGKILLs the crash tests deliver: `NAV_CRASH_KILLS`, default 10.
fn crash_kills() -> usize {
    std::env::var("NAV_CRASH_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10)
}

/// The next value of a xorshift64 stream (the crash tests' seeded kill moments).
fn xorshift(x: &mut u64) -> u64 {
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    *x
}

/// `metrics.csv` without its last (wall-time) column.
fn metrics_without_wall(dir: &std::path::Path) -> String {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
        .collect()
}

#[test]
fn training_killed_at_random_moments_resumes_to_the_uninterrupted_result() {
    // SIGKILL `nav train` at NAV_CRASH_KILLS (default 10) seeded random moments, resume after
    // each; every resume must succeed, every file left must parse, and the final metrics and
    // policy must equal an uninterrupted run's.
    let kills = crash_kills();
    let sets = [
        "--set",
        "train.episodes=60",
        "--set",
        "train.checkpoint_every=2",
    ];
    let whole = tmp("crash-whole");
    let _ = std::fs::remove_dir_all(&whole);
    let mut args = vec!["-q", "--profile", "smoke"];
    args.extend(sets);
    args.extend(["train", "--threads", "1", "--out", whole.to_str().unwrap()]);
    run_ok(&args);
    let dir = tmp("crash-killed");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let state = dir.join("checkpoints/state.safetensors");
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let (mut survived, mut done) = (0, false);
    while !done {
        let mut cmd = nav();
        if state.exists() {
            cmd.args(["-q", "train", "--threads", "1", "--resume", d]);
        } else {
            // Killed before the first checkpoint: nothing to resume, start again.
            let _ = std::fs::remove_dir_all(&dir);
            cmd.args(["-q", "--profile", "smoke"]).args(sets).args([
                "train",
                "--threads",
                "1",
                "--out",
                d,
            ]);
        }
        let mut child = cmd
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        if survived < kills {
            // A moment in 100-1,000 ms.
            std::thread::sleep(std::time::Duration::from_millis(
                100 + xorshift(&mut x) % 900,
            ));
        }
        if survived < kills && child.try_wait().unwrap().is_none() {
            child.kill().unwrap();
            child.wait().unwrap();
            survived += 1;
            // What a kill leaves must parse: checkpoints, CSVs.
            for e in std::fs::read_dir(dir.join("checkpoints"))
                .into_iter()
                .flatten()
            {
                let p = e.unwrap().path();
                if p.extension().is_some_and(|x| x == "safetensors")
                    && p.file_name().is_some_and(|n| n != "state.safetensors")
                {
                    nav_cnn::checkpoint::load(&p)
                        .unwrap_or_else(|e| panic!("{} after a kill: {e}", p.display()));
                }
            }
        } else {
            let o = child.wait_with_output().unwrap();
            assert!(
                o.status.success(),
                "resume failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            done = true;
        }
    }
    assert_eq!(survived, kills);
    assert_eq!(metrics_without_wall(&dir), metrics_without_wall(&whole));
    for f in ["eval.csv", "policy.safetensors", "best.safetensors"] {
        let (a, b) = (
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(dir.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs from the uninterrupted run's");
    }
}

/// Every finished unit of an experiment folder, wall-clock fields (latencies) removed.
fn units_without_latency(dir: &std::path::Path) -> Vec<(String, serde_json::Value)> {
    let mut out: Vec<(String, serde_json::Value)> = std::fs::read_dir(dir.join("units"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| {
            let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap())
                .unwrap_or_else(|e| {
                    panic!("{} does not parse: {e}", p.display());
                });
            v.as_object_mut().unwrap().remove("decision_us");
            for e in v["episodes"].as_array_mut().unwrap() {
                e.as_object_mut().unwrap().remove("pl_mean_ms");
                e.as_object_mut().unwrap().remove("pl_first_ms");
            }
            (p.file_name().unwrap().to_string_lossy().into_owned(), v)
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn compare_killed_at_random_moments_finishes_with_the_uninterrupted_result() {
    // `nav compare --profile smoke` (two trainings and four methods' units) killed at
    // NAV_CRASH_KILLS (default 10) seeded random moments and rerun after each: the final
    // units (latencies aside) equal an uninterrupted run's, and every file left parses.
    let kills = crash_kills();
    let run = |out: &std::path::Path, runs: &std::path::Path| {
        let mut c = nav();
        c.args([
            "-q",
            "--profile",
            "smoke",
            "compare",
            "--threads",
            "1",
            "--out",
        ])
        .arg(out)
        .arg("--runs")
        .arg(runs)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
        c
    };
    let (whole, whole_runs) = (tmp("cmp-whole"), tmp("cmp-whole-runs"));
    let (dir, runs) = (tmp("cmp-killed"), tmp("cmp-killed-runs"));
    for d in [&whole, &whole_runs, &dir, &runs] {
        let _ = std::fs::remove_dir_all(d);
    }
    let o = run(&whole, &whole_runs).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut survived = 0;
    loop {
        let mut child = run(&dir, &runs).spawn().unwrap();
        if survived < kills {
            std::thread::sleep(std::time::Duration::from_millis(
                100 + xorshift(&mut x) % 1900,
            ));
            if child.try_wait().unwrap().is_none() {
                child.kill().unwrap();
                child.wait().unwrap();
                survived += 1;
                if dir.join("units").is_dir() {
                    units_without_latency(&dir);
                }
                continue;
            }
        }
        let o = child.wait_with_output().unwrap();
        assert!(
            o.status.success(),
            "rerun after {survived} kills failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        if survived >= kills {
            break;
        }
        // Finished before this life's kill moment: start over with a fresh folder.
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&runs);
    }
    assert_eq!(units_without_latency(&dir), units_without_latency(&whole));
}
