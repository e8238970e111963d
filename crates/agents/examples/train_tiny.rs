//! Trains a tiny CNN-DQN (a few short episodes with a small replay buffer) into a temporary
//! folder, then runs its best policy greedily on two warehouse test layouts. A template for
//! your own training loop; the real one is `nav train` (20 minutes on two cores).
//!
//! `cargo run --release -p nav-agents --example train_tiny -- [EPISODES]` (default 6)

use nav_agents::{RunSpec, Silent, TrainConfig, evaluate_greedy, train};
use nav_cnn::ModelConfig;
use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::{NavEnv, ScenarioSpec, SimConfig, Subset};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let episodes: u64 = std::env::args().nth(1).map_or(Ok(6), |n| n.parse())?;
    let mut sim = SimConfig::default();
    sim.episode.timeout = 10.0; // short episodes: this is a demonstration
    let train_cfg = TrainConfig {
        episodes,
        replay_capacity: 4000,
        learning_starts: 100,
        eval_every: episodes.max(1),
        eval_episodes: 4,
        checkpoint_every: episodes.max(1),
        save_replay: false,
        ..TrainConfig::default()
    };
    let spec = RunSpec {
        seed: 42,
        sim: sim.clone(),
        lidar: ScanGeometry::default(),
        local_map: LocalMapConfig::default(),
        model: ModelConfig::paper(),
        train: train_cfg.clone(),
        // Stored in the run folder; `--resume` refuses a folder trained under other settings.
        config_toml: format!("{train_cfg:?}\n{sim:?}\n"),
    };
    let out = std::env::temp_dir().join(format!("nav-agents-example-{}", std::process::id()));
    let summary = train(&spec, &out, false, &mut Silent)?;
    println!(
        "{} episodes, {} environment steps in {:.1} s into {}",
        summary.episodes_run,
        summary.env_steps_run,
        summary.wall_s,
        out.display()
    );
    let ck = nav_cnn::checkpoint::load(&out.join("best.safetensors"))?;
    let family = ScenarioSpec::load("warehouse")?;
    let seeds: Vec<u64> = family.split.seeds(Subset::Test).take(2).collect();
    let make_env = || {
        NavEnv::new(
            sim.clone(),
            family.clone(),
            ScanGeometry::default(),
            LocalMapConfig::default(),
        )
    };
    for rec in evaluate_greedy(&ck.network, &make_env, &seeds)? {
        println!(
            "greedy on test layout {}: {:?} after {} steps",
            rec.seed, rec.event, rec.steps
        );
    }
    std::fs::remove_dir_all(&out)?;
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
