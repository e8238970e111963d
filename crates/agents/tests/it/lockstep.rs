//! Lockstep validation gives the episodes of the sequential evaluator: every field of every
//! record but the decision times, for the CNN and an MLP with a wide first layer, whatever the
//! width and the thread count.

use nav_agents::{Agent, evaluate_greedy_lockstep, evaluate_greedy_tasks};
use nav_sim::{EpisodeRecord, NavEnv, ScenarioSpec, Subset};

use crate::common::spec;

const MLP: &str = r#"
[model]
input = [4, 64, 64]
layers = [
  { kind = "flatten" },
  { kind = "linear", out = 256 },
  { kind = "relu" },
  { kind = "linear", out = 15 },
]
"#;

fn without_times(mut recs: Vec<EpisodeRecord>) -> Vec<EpisodeRecord> {
    for r in &mut recs {
        r.decision_ms.clear();
    }
    recs
}

#[test]
fn lockstep_episodes_equal_the_sequential_ones() {
    for (name, overlay) in [("cnn", ""), ("mlp", MLP)] {
        let s = spec("smoke", overlay);
        // Unaware workers end some episodes early (collisions), so the slots restart at
        // different steps.
        let family = ScenarioSpec::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../sim/scenarios/variants/warehouse-unaware.toml"
        ))
        .unwrap();
        let units: Vec<(u64, Option<u64>)> = family
            .split
            .seeds(Subset::Val)
            .take(7)
            .map(|v| (v, None))
            .collect();
        let make_env = || NavEnv::new(s.sim.clone(), family.clone(), s.lidar, s.local_map.clone());
        let agent = Agent::new(&s.model, &s.train, 3).unwrap();
        let pool = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let want = without_times(
            pool(1)
                .install(|| evaluate_greedy_tasks(&agent.online, &make_env, &units))
                .unwrap(),
        );
        // Not vacuous: the CNN's episodes end at different steps, so slots restart at
        // different times (the untrained MLP's all time out).
        let lengths: Vec<usize> = want.iter().map(|r| r.steps).collect();
        assert!(
            name == "mlp" || lengths.iter().any(|&l| l != lengths[0]),
            "{name}: every episode ran {} steps",
            lengths[0]
        );
        for (threads, width) in [(1, 1), (1, 3), (1, 16), (2, 2), (2, 16)] {
            let got = pool(threads)
                .install(|| evaluate_greedy_lockstep(&agent.online, &make_env, &units, width))
                .unwrap();
            assert!(got.iter().all(|r| r.decision_ms.len() == r.steps));
            assert_eq!(
                without_times(got),
                want,
                "{name}: {threads} threads, width {width}"
            );
        }
    }
}
