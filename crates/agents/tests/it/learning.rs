//! The learning regression test: a seeded run on a small task must go from failing to
//! succeeding. Any change that breaks learning (a sign error in the TD target, a reward that
//! no longer pays the goal, an observation that stops showing it, a broken replay) fails here
//! in well under a minute instead of in a 20-minute `nav train`.
//!
//! The task: an empty 7 x 7 m room, goal 3-4 m away, no moving obstacles
//! (`tests/data/open_room.toml`). The agent is the default configuration's (observation,
//! guidance, reward, algorithm) with a smaller window (32 x 32 cells), a smaller multi-scale
//! CNN and a shorter schedule, so that it runs in seconds in a release build.

use nav_agents::{Agent, Silent, evaluate_greedy, train};
use nav_sim::{Event, NavEnv, ScenarioSpec, Subset};

use crate::common::{OPEN_ROOM, spec, tmp};

/// The learning settings of the DQN on the open room (beside [`OPEN_ROOM`]).
const TRAIN: &str = r#"
[train]
episodes = 150
replay_capacity = 20000
batch_size = 32
learning_starts = 500
train_every = 2
target_update = 250
eval_every = 50
eval_episodes = 50
checkpoint_every = 50

[train.adam]
lr = 1e-3

[train.epsilon]
schedule = "linear"
start = 1.0
end = 0.05
decay_steps = 6000
"#;

fn success_rate(recs: &[nav_sim::EpisodeRecord]) -> f64 {
    recs.iter().filter(|r| r.event == Event::Success).count() as f64 / recs.len() as f64
}

#[test]
fn agent_learns_to_reach_a_goal_in_an_open_room() {
    let room = format!("{}/tests/data/open_room.toml", env!("CARGO_MANIFEST_DIR"));
    let mut s = spec("", &format!("{OPEN_ROOM}{TRAIN}"));
    s.train.scenarios = room.clone();
    let family = ScenarioSpec::load(&room).unwrap();
    let val: Vec<u64> = family.split.seeds(Subset::Val).collect();
    let make_env = || NavEnv::new(s.sim.clone(), family.clone(), s.lidar, s.local_map.clone());

    // Before training: the freshly initialised network does not find the goal.
    let fresh = Agent::new(&s.model, &s.train, 1).unwrap();
    let before = success_rate(&evaluate_greedy(&fresh.online, &make_env, &val).unwrap());
    assert!(before <= 0.2, "untrained success rate {before}");

    let dir = tmp("learning-open-room");
    let t0 = std::time::Instant::now();
    train(&s, &dir, false, &mut Silent).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let best = nav_cnn::checkpoint::load(&dir.join("best.safetensors")).unwrap();
    let after = success_rate(&evaluate_greedy(&best.network, &make_env, &val).unwrap());
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert!(
        after >= 0.9,
        "greedy success after training {after} (before {before}, {wall:.0} s)\n{eval}"
    );
}
