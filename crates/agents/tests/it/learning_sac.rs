//! The soft actor-critic's learning regression test: the DQN's task (an empty 7 x 7 m room,
//! goal 3-4 m away, `tests/data/open_room.toml`) with continuous (v, ω) commands. A fresh
//! actor does not find the goal; after a short seeded training (100 episodes, batch 32, lr 2e-3:
//! half the gradient work of batch 64, so it runs in under a minute) its mean action
//! must. A sign error in an actor or critic gradient, a broken temperature or continuous
//! actions lost in the replay fail here instead of in a long `nav train`.

use nav_agents::{SacConfig, SacPolicy, Silent, train_sac};
use nav_sim::{Event, NavEnv, ScenarioSpec, Subset};

use crate::common::{OPEN_ROOM, spec, tmp};

/// The learning settings of the soft actor-critic on the open room (beside [`OPEN_ROOM`]).
const TRAIN: &str = r#"
[train]
episodes = 100
replay_capacity = 20000
batch_size = 32
learning_starts = 1000
train_every = 2
n_step = 1
eval_every = 50
eval_episodes = 50
checkpoint_every = 50
shield_margin_weight = 0.0
"#;

fn success_rate(recs: &[nav_sim::EpisodeRecord]) -> f64 {
    recs.iter().filter(|r| r.event == Event::Success).count() as f64 / recs.len() as f64
}

#[test]
fn soft_actor_critic_learns_to_reach_a_goal_in_an_open_room() {
    let room = format!("{}/tests/data/open_room.toml", env!("CARGO_MANIFEST_DIR"));
    let mut s = spec("", &format!("{OPEN_ROOM}{TRAIN}"));
    s.train.scenarios = room.clone();
    let family = ScenarioSpec::load(&room).unwrap();
    let val: Vec<u64> = family.split.seeds(Subset::Val).collect();
    // The network on its own: no shield between its commands and the robot.
    let mut sim = s.sim.clone();
    sim.shield.horizon = 0.0;
    let make_env = || NavEnv::new(sim.clone(), family.clone(), s.lidar, s.local_map.clone());
    let scale = nav_agents::ActionScale::for_robot(&s.sim);
    let mut cfg = SacConfig::default();
    cfg.adam.lr = 2e-3;

    let fresh = nav_agents::Sac::new(&s.model, nav_sim::AUX_LEN, cfg, 1).unwrap();
    let policy = || Ok(SacPolicy::new(fresh.actor.clone(), scale));
    let before = success_rate(&nav_sim::run_episodes(&make_env, &policy, &val).unwrap());
    assert!(before <= 0.2, "untrained success rate {before}");

    let dir = tmp("learning-open-room-sac");
    let t0 = std::time::Instant::now();
    train_sac(&s, &cfg, &dir, false, &mut Silent).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let best = nav_cnn::checkpoint::load(&dir.join("best.safetensors")).unwrap();
    let policy = || Ok(SacPolicy::new(best.network.clone(), scale));
    let after = success_rate(&nav_sim::run_episodes(&make_env, &policy, &val).unwrap());
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    eprintln!("SAC open room: {before} -> {after} in {wall:.1} s\n{eval}");
    assert!(
        after >= 0.9,
        "mean-action success after training {after} (before {before}, {wall:.0} s)\n{eval}"
    );
}
