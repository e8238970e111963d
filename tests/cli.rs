//! End-to-end tests of the `nav` binary: the commands a user types first, their output, and
//! their exit codes on bad input (2) — the error must name the file and the key.

// Test and benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::process::Command;

fn nav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nav"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nav-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn data(sub: &str) -> Option<PathBuf> {
    nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), &format!("data/{sub}"))
}

#[test]
fn help_lists_only_working_commands() {
    let out = nav().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for c in [
        "map",
        "config",
        "model",
        "bench",
        "scenario",
        "plan",
        "train",
        "eval",
        "render",
        "compare",
        "ablation",
        "generalize",
        "convergence",
        "interpret",
        "barn",
        "merge",
        "report",
    ] {
        assert!(text.contains(c), "{text}");
    }
}

#[test]
fn config_show_round_trips_through_config_file() {
    let out = nav().args(["config", "show"]).output().unwrap();
    assert!(out.status.success());
    let p = tmp("shown.toml");
    std::fs::write(&p, &out.stdout).unwrap();
    let again = nav()
        .arg("--config")
        .arg(&p)
        .args(["config", "show"])
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(out.stdout, again.stdout);
}

#[test]
fn bad_config_exits_2_naming_file_key_and_line() {
    let p = tmp("bad.toml");
    std::fs::write(&p, "[local_map]\nresolution = nan\n").unwrap();
    let out = nav()
        .arg("--config")
        .arg(&p)
        .args(["config", "check"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("bad.toml:2") && err.contains("local_map.resolution"),
        "{err}"
    );
    let out = nav()
        .args(["--set", "lidar.rays=-3", "config", "check"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn missing_or_malformed_map_exits_2() {
    let out = nav()
        .args(["map", "info", "/definitely/not/here.yaml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/definitely/not/here.yaml"));
    let p = tmp("short.map");
    std::fs::write(&p, "type octile\nheight 3\nwidth 2\nmap\n..\n").unwrap();
    let out = nav().arg("map").arg("info").arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("short.map") && err.contains("height says 3"),
        "{err}"
    );
}

#[test]
fn map_info_and_render_on_ros_and_moving_ai_maps() {
    let (Some(ros), Some(mai)) = (data("rosmaps"), data("movingai")) else {
        return;
    };
    let yaml = ros.join("turtlebot3_world/map.yaml");
    let out = nav()
        .args(["map", "info", "--json"])
        .arg(&yaml)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (
            v["width"].as_u64(),
            v["occupied"].as_u64(),
            v["free"].as_u64()
        ),
        (Some(384), Some(795), Some(7939))
    );
    let png = tmp("tb3.png");
    let out = nav()
        .args(["map", "render", "--distance"])
        .arg(&yaml)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (384, 384));
    let map = mai.join("grid2d/den520d.map");
    let out = nav().args(["map", "info"]).arg(&map).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("256 x 257 cells"));
    let png = tmp("den.png");
    let out = nav()
        .args(["map", "render", "--inflate", "2"])
        .arg(&map)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let local = tmp("local.png");
    let out = nav()
        .args(["map", "local", "--pose=-2,0,0.3", "--goal", "1,1"])
        .arg(&yaml)
        .arg("--out")
        .arg(&local)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn model_info_reports_reference_and_variants() {
    let out = nav().args(["model", "info", "--json"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["params"].as_u64(), Some(279_199));
    assert_eq!(v["flops_per_sample"].as_u64(), Some(6_295_296));
    let mlp = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/models/mlp.toml");
    let out = nav()
        .args(["model", "info", "--json"])
        .arg(&mlp)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["params"].as_u64(), Some(4_264_207));
    for variant in ["single_3x3", "single_5x5"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("configs/models/{variant}.toml"));
        let out = nav().args(["model", "info"]).arg(&p).output().unwrap();
        assert!(
            out.status.success(),
            "{variant}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let bad = tmp("badmodel.toml");
    std::fs::write(&bad, "[model]\ninput = [4, 64, 64]\naux_inputs = 0\ninit = \"kaiming\"\n[[model.layers]]\nkind = \"linear\"\nout = 3\n").unwrap();
    let out = nav().args(["model", "info"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("badmodel.toml") && err.contains("model.layers.0"),
        "{err}"
    );
}

#[test]
fn scenario_render_and_check_every_family() {
    for family in ["warehouse", "office", "factory", "mall"] {
        let png = tmp(&format!("{family}.png"));
        let out = nav()
            .args(["scenario", "render", family, "--seed", "4", "--out"])
            .arg(&png)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{family}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let img = image::open(&png).unwrap();
        assert_eq!(img.width(), 600, "{family}: 30 m at 20 px/m");
        let out = nav()
            .args(["scenario", "check", family, "-n", "10"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{family}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        assert!(String::from_utf8_lossy(&out.stdout).contains("10 / 10 seeds"));
    }
    let bad = tmp("castle.toml");
    std::fs::write(&bad, "family = \"castle\"\n").unwrap();
    let out = nav()
        .args(["scenario", "check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("castle.toml"));
}

#[test]
fn plan_matches_every_arena_query_and_rejects_a_foreign_scenario() {
    let Some(mai) = data("movingai") else { return };
    let out = nav()
        .args(["plan", "--map"])
        .arg(mai.join("grid2d/arena.map"))
        .arg("--scen")
        .arg(mai.join("grid2d/arena.map.scen"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("130 / 130 queries match"));
    let out = nav()
        .args(["plan", "--map"])
        .arg(mai.join("grid2d/arena.map"))
        .arg("--scen")
        .arg(mai.join("grid2d/den520d.map.scen"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not match map"));
}

fn run_ok(args: &[&str]) -> String {
    let out = nav().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "nav {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn run_bad(args: &[&str]) -> String {
    let out = nav().args(args).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "nav {args:?} should be bad input"
    );
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn train_eval_render_and_their_errors() {
    let dir = tmp("train-smoke");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let out = run_ok(&["-q", "--profile", "smoke", "train", "--out", d]);
    assert!(out.contains("episodes        6"), "{out}");
    for f in [
        "config.toml",
        "metrics.csv",
        "eval.csv",
        "curve.svg",
        "best.safetensors",
        "policy.safetensors",
        "checkpoints/state.safetensors",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let header = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(header.starts_with(
        "episode,layout,return,length,outcome,r_dist,r_col,r_smooth,r_terminal,epsilon,loss"
    ));
    // A second fresh run into the folder is refused; --resume extends it.
    let e = run_bad(&["-q", "--profile", "smoke", "train", "--out", d]);
    assert!(e.contains("--resume"), "{e}");
    let out = run_ok(&["-q", "train", "--resume", d, "--set", "train.episodes=7"]);
    assert!(out.contains("(1 this invocation)"), "{out}");

    let policy = dir.join("best.safetensors");
    let p = policy.to_str().unwrap();
    let ev = tmp("eval-smoke");
    let out = run_ok(&[
        "eval",
        "--policy",
        p,
        "-n",
        "3",
        "--out",
        ev.to_str().unwrap(),
    ]);
    assert!(
        out.contains("SR") && out.contains("MAVV") && out.contains("PL"),
        "{out}"
    );
    let csv = std::fs::read_to_string(ev.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(ev.join("protocol.json").is_file() && ev.join("summary.json").is_file());
    let svg = tmp("ep.svg");
    let out = run_ok(&[
        "render",
        "--policy",
        p,
        "--seed",
        "401",
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(out.contains("seed 401"), "{out}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<polyline"));
    let png = tmp("ep.png");
    run_ok(&[
        "render",
        "--method",
        "astar",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(image::open(&png).is_ok());

    // A corrupt checkpoint is an error naming the file, exit 2.
    let bad = tmp("corrupt.safetensors");
    let bytes = std::fs::read(&policy).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() / 3]).unwrap();
    let e = run_bad(&["eval", "--policy", bad.to_str().unwrap(), "-n", "1"]);
    assert!(e.contains("corrupt.safetensors"), "{e}");
    // A checkpoint of another model (MLP) against this environment: mismatched shapes are
    // caught when the policy meets the environment.
    let mlp_run = tmp("train-mlp");
    let _ = std::fs::remove_dir_all(&mlp_run);
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/models/mlp.toml");
    run_ok(&[
        "-q",
        "--profile",
        "smoke",
        "--config",
        models,
        "--set",
        "train.episodes=1",
        "--set",
        "train.eval_every=0",
        "train",
        "--out",
        mlp_run.to_str().unwrap(),
    ]);
    let e = run_bad(&[
        "--set",
        "local_map.size=32",
        "--set",
        "model.input=[4, 32, 32]",
        "eval",
        "--policy",
        mlp_run.join("best.safetensors").to_str().unwrap(),
        "-n",
        "1",
    ]);
    // The observation check names the key before any shape check runs.
    assert!(
        e.contains("local_map") && e.contains("own configuration"),
        "{e}"
    );
    // A corrupt training state: --resume fails cleanly.
    std::fs::write(
        dir.join("checkpoints/state.safetensors"),
        b"not a checkpoint",
    )
    .unwrap();
    let e = run_bad(&["-q", "train", "--resume", d, "--set", "train.episodes=9"]);
    assert!(e.contains("state.safetensors"), "{e}");
    // --dqn without a policy, a render to an unknown extension.
    let e = run_bad(&["eval", "-n", "1"]);
    assert!(e.contains("--policy"), "{e}");
    let e = run_bad(&[
        "render",
        "--method",
        "dwa",
        "--out",
        tmp("x.gif").to_str().unwrap(),
    ]);
    assert!(e.contains(".svg or .png"), "{e}");
}

#[test]
fn baselines_evaluate_with_the_same_metrics() {
    for m in ["astar", "dwa", "random", "stand"] {
        let out = run_ok(&[
            "eval",
            "--method",
            m,
            "-n",
            "2",
            "--out",
            tmp(&format!("eval-{m}")).to_str().unwrap(),
        ]);
        assert!(out.starts_with(&format!("{m}: n = 2")), "{out}");
    }
}

#[test]
fn a_real_ros_map_is_an_evaluation_scenario() {
    let Some(map) = data("rosmaps/aws_small_warehouse/map.yaml") else {
        return;
    };
    let out = run_ok(&[
        "eval",
        "--method",
        "astar",
        "--scenarios",
        map.to_str().unwrap(),
        "-n",
        "2",
        "--out",
        tmp("eval-rosmap").to_str().unwrap(),
    ]);
    assert!(out.starts_with("astar: n = 2"), "{out}");
}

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

#[test]
fn barn_worlds_evaluate_with_the_challenge_score_and_run_as_an_experiment() {
    let Some(barn) = data("barn") else {
        return;
    };
    let ev = tmp("barn-eval");
    let out = nav()
        .env("NAV_BARN_DATA", &barn)
        .args([
            "eval",
            "--method",
            "dwa",
            "--scenarios",
            "barn",
            "-n",
            "3",
            "--out",
        ])
        .arg(&ev)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("BARN") && text.contains("barn-2024"),
        "{text}"
    );
    let csv = std::fs::read_to_string(ev.join("episodes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    for r in rows {
        let score: f64 = r.rsplit(',').next().unwrap().parse().unwrap();
        assert!((0.0..=0.5).contains(&score), "{r}");
    }
    // The experiment, smoke-sized: 4 worlds, both robots, every method.
    let (res, runs) = (tmp("barn-exp"), tmp("barn-runs"));
    let out = nav()
        .env("NAV_BARN_DATA", &barn)
        .args([
            "-q",
            "--profile",
            "smoke",
            "barn",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&res)
        .arg("--runs")
        .arg(&runs)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = std::fs::read_to_string(res.join("table.md")).unwrap();
    for row in [
        "| our robot (r = 0.25 m) | A* |",
        "| our robot (r = 0.25 m) | MPPI |",
        "Jackal-sized (r = 0.267 m) | CNN-DQN",
        "barn-2024",
        "Success by difficulty quintile",
    ] {
        assert!(table.contains(row), "`{row}` missing:\n{table}");
    }
    let per_world = std::fs::read_to_string(res.join("difficulty.csv")).unwrap();
    assert_eq!(per_world.lines().count(), 5, "{per_world}");
    assert!(res.join("barn.svg").is_file());
    // Without the data the family says where it looked and how to point it elsewhere.
    let out = nav()
        .env("NAV_BARN_DATA", "/nonexistent/barn")
        .args([
            "eval",
            "--method",
            "dwa",
            "--scenarios",
            "barn",
            "-n",
            "1",
            "--out",
        ])
        .arg(tmp("barn-missing"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("NAV_BARN_DATA"));
}
