//! The first commands a user types: help, config, map, model, scenario, plan, and their exit codes on bad input.

use crate::*;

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
        "export",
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

#[test]
fn export_writes_an_onnx_file_and_a_bad_checkpoint_exits_2() {
    let out = tmp("q.onnx");
    let ok = nav()
        .args([
            "export",
            "--policy",
            "policies/cnn-dqn.safetensors",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let text = String::from_utf8_lossy(&ok.stdout);
    assert!(
        text.contains("opset 17") && text.contains("state [5]"),
        "{text}"
    );
    // A protobuf ModelProto starts with field 1 (ir_version, varint): key byte 0x08.
    assert_eq!(std::fs::read(&out).unwrap()[0], 0x08);
    let bad = tmp("not-a-checkpoint.safetensors");
    std::fs::write(&bad, b"garbage").unwrap();
    let e = nav()
        .args(["export", "--policy"])
        .arg(&bad)
        .args(["--out"])
        .arg(tmp("never.onnx"))
        .output()
        .unwrap();
    assert_eq!(e.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&e.stderr);
    assert!(msg.contains("not-a-checkpoint.safetensors"), "{msg}");
}

#[test]
fn bench_train_reports_time_to_quality_of_a_run_and_refuses_a_folder_without_one() {
    let out = crate::tmp("quality-run");
    let _ = std::fs::remove_dir_all(&out);
    let o = out.to_str().unwrap();
    crate::run_ok(&["-q", "--profile", "smoke", "train", "--out", o]);
    let json = crate::run_ok(&["-q", "bench", "train", "--run", o, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let reached = v["sr"]["reached"].as_array().unwrap();
    assert_eq!(reached.len(), 2);
    assert_eq!(reached[0][0].as_f64(), Some(0.9));
    assert!(v["sr"]["validations"].as_u64().unwrap() >= 1, "{json}");
    let err = crate::run_bad(&["-q", "bench", "train", "--run", "/nonexistent-run"]);
    assert!(err.contains("nonexistent-run"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
    // A soft actor-critic's kept log: its one validation column, the network alone (its
    // eval.csv: 91 % after episode 500 is the first at 90 %, no 95 % before 1100).
    let json = crate::run_ok(&[
        "-q",
        "bench",
        "train",
        "--run",
        "docs/results/2026-12-25-sac-logs/seed-43",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v.get("sr").is_none(), "{json}");
    let reached = v["sr_off"]["reached"].as_array().unwrap();
    assert_eq!(reached[0][1]["episode"].as_u64(), Some(500), "{json}");
    assert_eq!(reached[1][1]["episode"].as_u64(), Some(1100), "{json}");
}

/// `nav bench cnn` states the standard DQN's step floor from the shipped MLP (its file's
/// comment: 4,264,207 parameters, 8.53 MFLOP a sample) and the Adam path its probe chose.
#[test]
fn bench_cnn_reports_the_standard_dqn_floor_and_adam_path() {
    let json = crate::run_ok(&["-q", "bench", "cnn", "--quick", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mlp = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/models/mlp.toml"),
    )
    .unwrap();
    assert!(
        mlp.contains("4,264,207 parameters, 8.53 MFLOP per sample"),
        "{mlp}"
    );
    // 40 bytes a parameter; 4 passes' worth of the forward at batch 32.
    let mbytes = v["mlp_step_mbytes"].as_f64().unwrap();
    assert!((mbytes - 40.0 * 4_264_207.0 / 1e6).abs() < 1e-9, "{json}");
    let gflop = v["mlp_step_gflop"].as_f64().unwrap();
    assert!((gflop - 4.0 * 32.0 * 8.53e6 / 1e9).abs() < 0.01, "{json}");
    for k in [
        "triad_bandwidth_gbs_measured",
        "mlp_step_floor_ms",
        "mlp_step_over_floor",
    ] {
        let x = v[k].as_f64().unwrap();
        assert!(x.is_finite() && x > 0.0, "{k}: {json}");
    }
    let path = v["adam_path_chosen"].as_str().unwrap();
    assert!(path == "Plain" || path == "Resting", "{json}");
}
