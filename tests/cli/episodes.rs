//! Training, evaluation, rendering and the experiments end to end, on the families, real maps and BARN.

use crate::*;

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
    assert!(e.contains(".svg, .png or .html"), "{e}");
    let e = run_bad(&[
        "render",
        "--method",
        "dwa",
        "--html",
        "--out",
        tmp("x.svg").to_str().unwrap(),
    ]);
    assert!(e.contains("--html") && e.contains(".html"), "{e}");
}

/// The episode viewer's page carries the whole episode: one frame per step plus the start, the
/// network's Q-values and executed action at each decision, and each frame's local map as a
/// PNG of the channels side by side.
#[test]
fn render_html_holds_the_episode_the_policy_saw() {
    use base64::Engine as _;
    let policy = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/cnn-dqn.safetensors");
    let page = tmp("viewer.html");
    let out = run_ok(&[
        "render",
        "--policy",
        policy,
        "--seed",
        "401",
        "--html",
        "--out",
        page.to_str().unwrap(),
    ]);
    let steps: usize = out
        .split(" steps")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no step count in {out}"));
    let html = std::fs::read_to_string(&page).unwrap();
    let start = html
        .find(r#"<script id="episode" type="application/json">"#)
        .unwrap();
    let body = &html[start..];
    let json = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    let ep: serde_json::Value = serde_json::from_str(&json.replace("<\\/", "</")).unwrap();
    let frames = ep["frames"].as_array().unwrap();
    assert_eq!(frames.len(), steps + 1, "{out}");
    let n_actions = ep["actions"].as_array().unwrap().len();
    assert_eq!(n_actions, 15);
    for f in &frames[..steps] {
        assert_eq!(f["q"].as_array().unwrap().len(), n_actions);
        assert!(f["action"].as_u64().unwrap() < n_actions as u64);
        assert!(f["reward"].is_number());
    }
    let last = &frames[steps];
    assert!(last["q"].is_null() && last["action"].is_null());
    let outcome = last["event"].as_str().unwrap();
    assert!(
        out.contains(&format!(": {outcome} after")),
        "{out} vs {outcome}"
    );
    assert!(frames[1]["d_obs"].as_f64().unwrap() > 0.0 && frames[0]["d_obs"].is_null());
    // The robot channel (the last) shows the footprint at the window's centre.
    let url = frames[0]["map"].as_str().unwrap();
    let png = base64::engine::general_purpose::STANDARD
        .decode(url.strip_prefix("data:image/png;base64,").unwrap())
        .unwrap();
    let img = image::load_from_memory(&png).unwrap().to_luma8();
    assert_eq!((img.width(), img.height()), (4 * 64, 64));
    assert_eq!(img.get_pixel(3 * 64 + 32, 32).0[0], 255);
    assert_eq!(img.get_pixel(3 * 64 + 2, 2).0[0], 0);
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
fn barn_worlds_evaluate_with_the_challenge_score_and_run_as_an_experiment() {
    let Some(barn) = data("barn") else {
        return;
    };
    let ev = tmp("barn-eval");
    let text = succeed(
        nav()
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
            .arg(&ev),
    );
    assert!(
        text.contains("BARN") && text.contains("barn-2024"),
        "{text}"
    );
    let csv = std::fs::read_to_string(ev.join("episodes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "barn_score_2024")
        .expect("episodes.csv has the BARN score column");
    for r in rows {
        let score: f64 = r.split(',').nth(col).unwrap().parse().unwrap();
        assert!((0.0..=0.5).contains(&score), "{r}");
    }
    // The experiment, smoke-sized: 4 worlds, both robots, every method.
    let (res, runs) = (tmp("barn-exp"), tmp("barn-runs"));
    succeed(
        nav()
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
            .arg(&runs),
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
    assert!(per_world.starts_with("world,") && per_world.contains(",success_cnn_dqn,"));
    // A soft actor-critic's actor in the same folder: the baselines' units are reused, and
    // every file written names the learned rows after its agent.
    succeed(
        nav()
            .env("NAV_BARN_DATA", &barn)
            .args(["-q", "--profile", "smoke", "barn", "--policy"])
            .arg("policies/sac.safetensors")
            .arg("--out")
            .arg(&res)
            .arg("--runs")
            .arg(&runs),
    );
    for f in ["table.md", "results.json", "barn.svg", "difficulty.csv"] {
        let body = std::fs::read_to_string(res.join(f)).unwrap();
        assert!(
            (body.contains("CNN-SAC") || body.contains("cnn_sac")) && !body.contains("CNN-DQN"),
            "{f}:\n{body}"
        );
    }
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

/// `nav crowd`, one episode per point: seven densities under both pedestrian models, six
/// methods each, the people counts from the walkable floor, and the two figures per model.
#[test]
fn the_crowd_sweep_runs_every_method_at_every_density_under_both_models() {
    let sweep = |policy: &str, out: &std::path::Path| {
        run_ok(&[
            "--profile",
            "smoke",
            "--set",
            "experiment.episodes=1",
            "crowd",
            "--policy",
            policy,
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = tmp("crowd");
    let text = sweep("policies/cnn-dqn.safetensors", &out);
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("| social force |") || l.starts_with("| unaware |"))
        .collect();
    assert_eq!(
        rows.len(),
        2 * nav_experiments::suite::DENSITIES.len(),
        "{text}"
    );
    // 0.5 people per m² of the mall's ~490 m² of floor: about 245 people.
    assert!(rows.iter().any(|r| r.contains("| 0.50 | 24")), "{text}");
    let spec =
        nav_sim::ScenarioSpec::load(out.join("scenarios/mall-unaware-0.toml").to_str().unwrap())
            .unwrap();
    assert_eq!(spec.obstacles.pedestrians, 0);
    assert_eq!(
        spec.obstacles.pedestrian_model,
        nav_sim::PedestrianModel::Unaware
    );
    for f in [
        "crowd-sr-social_force.svg",
        "crowd-at-fault-unaware.svg",
        "table.md",
        "results.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(!text.contains("CNN-SAC"), "{text}");
    // A soft actor-critic's actor names its rows, results and legends after its agent.
    let sac = tmp("crowd-sac");
    let text = sweep("policies/sac.safetensors", &sac);
    assert!(text.contains("| CNN-SAC | CNN-SAC (no shield) |"), "{text}");
    for f in ["table.md", "results.json", "crowd-sr-social_force.svg"] {
        let body = std::fs::read_to_string(sac.join(f)).unwrap();
        assert!(
            body.contains("CNN-SAC") && !body.contains("CNN-DQN"),
            "{f}:\n{body}"
        );
    }
    // --policy belongs to the experiments of one policy against the baselines.
    let bad = nav()
        .args(["--profile", "smoke", "compare", "--policy", "x.safetensors"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn a_soft_actor_critic_trains_and_evaluates_from_the_command_line() {
    let dir = tmp("train-smoke-sac");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    // `--profile sac` on top of the smoke run's sizes: the overlay names the same keys.
    let sets = [
        "--set",
        "train.agent=sac",
        "--set",
        "train.shield_margin_weight=0",
    ];
    let mut args = vec!["-q", "--profile", "smoke"];
    args.extend(sets);
    args.extend(["train", "--out", d]);
    let out = run_ok(&args);
    assert!(out.contains("episodes        6"), "{out}");
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(
        metrics.starts_with("episode,layout,return,length,outcome,alpha,critic_loss,actor_loss"),
        "{metrics}"
    );
    assert_eq!(metrics.lines().count(), 7, "{metrics}");
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("agent = \"sac\""), "{config}");
    // `--resume` continues it as a soft actor-critic (the configuration comes from the
    // folder's config.toml).
    let out = run_ok(&["-q", "train", "--resume", d, "--set", "train.episodes=7"]);
    assert!(
        out.contains("episodes        7 (1 this invocation)"),
        "{out}"
    );
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 8, "{metrics}");
    // The margin loss ranks discrete actions: refused by name with SAC.
    let e = run_bad(&[
        "-q",
        "--profile",
        "smoke",
        "--set",
        "train.agent=sac",
        "train",
        "--out",
        tmp("train-smoke-sac-margin").to_str().unwrap(),
    ]);
    assert!(e.contains("train.shield_margin_weight"), "{e}");
    // `nav eval` runs the actor's mean action as continuous commands.
    let ev = tmp("eval-smoke-sac");
    let policy = dir.join("best.safetensors");
    let text = run_ok(&[
        "eval",
        "--policy",
        policy.to_str().unwrap(),
        "-n",
        "3",
        "--commands",
        "--out",
        ev.to_str().unwrap(),
    ]);
    // Its summary is headed by the agent it is, not the `--method` that runs learned policies.
    assert!(text.starts_with("sac: n = 3"), "{text}");
    let commands = std::fs::read_to_string(ev.join("commands.csv")).unwrap();
    let discrete = [-1.0, -0.5, 0.0, 0.5, 1.0];
    let continuous = commands.lines().skip(1).any(|l| {
        let w: f64 = l.rsplit(',').next().unwrap().parse().unwrap();
        !discrete.contains(&w)
    });
    assert!(
        continuous,
        "every ω is one of the discrete actions:\n{commands}"
    );
    // The viewer renders it (no Q bars).
    let html = tmp("sac-episode.html");
    run_ok(&[
        "render",
        "--policy",
        policy.to_str().unwrap(),
        "--seed",
        "401",
        "--html",
        "--out",
        html.to_str().unwrap(),
    ]);
    // Its frames carry the action distribution the viewer draws instead of Q bars.
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        page.contains("\"dist\":{\"mean\":["),
        "no action distribution in the page"
    );
    assert!(
        page.contains("\"limits\":[0.8,1.0]"),
        "no robot limits in the page"
    );
    // The ONNX export is the actor's mean action as a command (tests/onnx.rs runs it), under
    // the robot limits it was trained for only.
    let onnx = tmp("sac.onnx");
    let out = run_ok(&[
        "export",
        "--policy",
        policy.to_str().unwrap(),
        "--out",
        onnx.to_str().unwrap(),
    ]);
    assert!(out.contains("output command [2]"), "{out}");
    assert!(onnx.is_file());
    let e = run_bad(&[
        "--set",
        "sim.robot.v_max=1.2",
        "export",
        "--policy",
        policy.to_str().unwrap(),
        "--out",
        tmp("sac-fast.onnx").to_str().unwrap(),
    ]);
    assert!(e.contains("sim.robot.v_max"), "{e}");
}

/// The committed crowd policy is what `--profile crowd` trains at seed 47: its embedded
/// configuration is the profile's in every table but `[baselines]` (the classic planners' keys,
/// which no training reads and which have grown since: `min_inflation_margin`), and it runs in
/// the mall.
#[test]
fn the_committed_crowd_policy_is_the_crowd_profiles_and_runs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/policies/cnn-dqn-crowd.safetensors"
    );
    let ck = nav_cnn::checkpoint::load(std::path::Path::new(path)).unwrap();
    let shown = run_ok(&["--profile", "crowd", "--set", "seed=47", "config", "show"]);
    let without_baselines = |text: &str| {
        let mut t: toml::Table = toml::from_str(text).unwrap();
        assert!(t.remove("baselines").is_some(), "no [baselines] in\n{text}");
        t
    };
    let stored = ck
        .metadata
        .get("config")
        .expect("the policy embeds its configuration");
    assert_eq!(without_baselines(stored), without_baselines(&shown));
    let out = tmp("crowd-policy-mall");
    let text = run_ok(&[
        "-q",
        "eval",
        "--policy",
        path,
        "--scenarios",
        "mall",
        "-n",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("n = 2"), "{text}");
}
