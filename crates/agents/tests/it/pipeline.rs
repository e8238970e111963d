//! The transition pipeline: environment -> replay buffer -> TD target.

use nav_agents::{Agent, ObsCodec, ReplayBuffer, RunSpec, SampledBatch};
use nav_sim::{AUX_LEN, Environment, NavEnv, ScenarioSpec};

use crate::common::spec;

fn env(timeout: f64) -> NavEnv {
    let mut s = spec("smoke", "");
    s.sim.episode.timeout = timeout;
    NavEnv::new(
        s.sim,
        ScenarioSpec::load("warehouse").unwrap(),
        s.lidar,
        s.local_map,
    )
    .unwrap()
}

/// A timeout is stored as truncated, not terminated, and its TD target bootstraps from the
/// next observation; a collision's does not. This is the bug several RL libraries shipped.
#[test]
fn timeout_bootstraps_collision_does_not() {
    let s = spec("smoke", "");
    let mut e = env(1.0);
    let codec = ObsCodec::for_local_map(&s.local_map);
    let mut buf = ReplayBuffer::new(codec, AUX_LEN, 100);
    e.reset(3).unwrap();
    buf.begin_episode(e.obs_map(), e.obs_aux());
    // Stand still (v = 0, ω = 0 is action 2) until the 1 s limit truncates the episode.
    let last = loop {
        let st = e.step(2);
        buf.push(
            2,
            st.reward as f32,
            st.terminated,
            st.truncated,
            e.obs_map(),
            e.obs_aux(),
        );
        if st.terminated || st.truncated {
            break st;
        }
    };
    assert!(last.truncated && !last.terminated, "{last:?}");
    let mut b = SampledBatch::default();
    buf.get_n(buf.len() - 1, 1, 0.99, &mut b);
    assert!(b.truncated[0] && !b.terminated[0]);
    assert_eq!(
        b.discount[0], 0.99,
        "the agent's TD target bootstraps a timeout"
    );

    let mut agent = Agent::new(&s.model, &s.train, 1).unwrap();
    let q_next = agent.target.forward(&b.next_obs, &b.next_aux, 1).to_vec();
    let mut y = [0.0f32];
    nav_cnn::td_targets(
        &b.rewards,
        &q_next,
        &b.terminated,
        0.99,
        q_next.len(),
        &mut y,
    );
    let max = q_next.iter().copied().fold(f32::MIN, f32::max);
    assert_eq!(y[0], b.rewards[0] + 0.99 * max, "a timeout must bootstrap");

    // Drive at full speed into whatever is ahead until the episode terminates.
    let mut e = env(60.0);
    e.reset(3).unwrap();
    buf.begin_episode(e.obs_map(), e.obs_aux());
    let last = loop {
        let st = e.step(12);
        buf.push(
            12,
            st.reward as f32,
            st.terminated,
            st.truncated,
            e.obs_map(),
            e.obs_aux(),
        );
        if st.terminated || st.truncated {
            break st;
        }
    };
    assert!(last.terminated && !last.truncated, "{last:?}");
    buf.get_n(buf.len() - 1, 3, 0.99, &mut b);
    assert!(b.terminated[0]);
    assert_eq!(
        b.discount[0], 0.0,
        "the agent's TD target does not bootstrap a collision"
    );
    let q_next = agent.target.forward(&b.next_obs, &b.next_aux, 1).to_vec();
    nav_cnn::td_targets(
        &b.rewards,
        &q_next,
        &b.terminated,
        0.99,
        q_next.len(),
        &mut y,
    );
    assert_eq!(y[0], b.rewards[0], "a terminal state must not bootstrap");
}

/// Real observations survive the compact storage: occupancy, previous occupancy and robot
/// exactly, the goal channel within half a quantisation step.
#[test]
fn replay_stores_real_observations_compactly() {
    let s = spec("smoke", "");
    let codec = ObsCodec::for_local_map(&s.local_map);
    assert_eq!(codec.bytes(), 1024 + 512 + 4096 + 512);
    let mut e = env(60.0);
    let mut buf = ReplayBuffer::new(codec.clone(), AUX_LEN, 64);
    e.reset(7).unwrap();
    buf.begin_episode(e.obs_map(), e.obs_aux());
    let mut kept = Vec::new();
    for i in 0..40 {
        let a = [7, 6, 8, 7, 2][i % 5];
        let st = e.step(a);
        kept.push((e.obs_map().to_vec(), e.obs_aux().to_vec()));
        buf.push(
            a,
            st.reward as f32,
            st.terminated,
            st.truncated,
            e.obs_map(),
            e.obs_aux(),
        );
        if st.terminated || st.truncated {
            break;
        }
    }
    let mut b = SampledBatch::default();
    let plane = 64 * 64;
    for (k, (map, aux)) in kept.iter().enumerate() {
        buf.get(k, &mut b);
        assert_eq!(&b.next_aux, aux);
        assert_eq!(
            b.next_obs[..2 * plane],
            map[..2 * plane],
            "occupancy channels exact"
        );
        assert_eq!(
            b.next_obs[3 * plane..],
            map[3 * plane..],
            "robot channel exact"
        );
        for (x, y) in b.next_obs[2 * plane..3 * plane]
            .iter()
            .zip(&map[2 * plane..3 * plane])
        {
            assert!((x - y).abs() <= 0.5 / 255.0 + 1e-6);
        }
    }
}

/// The paper-sized buffer fits the 1 GiB budget.
#[test]
fn hundred_thousand_transitions_fit_one_gib() {
    let s = spec("paper", "");
    let buf = ReplayBuffer::new(ObsCodec::for_local_map(&s.local_map), AUX_LEN, 100_000);
    let bytes = buf.memory_bytes();
    assert!(bytes < 1 << 30, "{bytes} bytes");
    assert!(
        bytes > 600_000_000,
        "{bytes} bytes: is every frame accounted for?"
    );
}

/// A batch of `batch` transitions sampled from 60 steps of the smoke environment.
fn smoke_batch(s: &RunSpec, batch: usize) -> SampledBatch {
    let codec = ObsCodec::for_local_map(&s.local_map);
    let mut buf = ReplayBuffer::new(codec, AUX_LEN, 200);
    let mut e = env(60.0);
    e.reset(5).unwrap();
    buf.begin_episode(e.obs_map(), e.obs_aux());
    for i in 0..60 {
        let a = (i * 7) % 15;
        let st = e.step(a);
        buf.push(
            a,
            st.reward as f32,
            st.terminated,
            st.truncated,
            e.obs_map(),
            e.obs_aux(),
        );
        if st.terminated || st.truncated {
            e.reset(6 + i as u64).unwrap();
            buf.begin_episode(e.obs_map(), e.obs_aux());
        }
    }
    let mut b = SampledBatch::default();
    use rand::SeedableRng;
    buf.sample(
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        batch,
        1,
        0.99,
        &mut b,
    );
    b
}

/// Splitting the batch into shards computes the same step as the whole batch.
#[test]
fn sharded_step_equals_whole_batch() {
    let s = spec("smoke", "[train]\nbatch_size = 12\n");
    let b = smoke_batch(&s, 12);
    // Several steps across hard target updates (every 3 steps) and with Polyak averaging
    // (target_update = 0): a shard replica whose target copy went stale would diverge.
    for target_update in [3u64, 0] {
        let mut runs: Vec<(Vec<f32>, Vec<f32>)> = Vec::new();
        for shards in [1usize, 2] {
            let mut t = s.train.clone();
            t.grad_shards = shards;
            t.adam.lr = 1e-2;
            t.target_update = target_update;
            t.tau = 0.3;
            let mut agent = Agent::new(&s.model, &t, 9).unwrap();
            let losses: Vec<f32> = (1..=8).map(|k| agent.train_step(&b, k).unwrap()).collect();
            let mut w = Vec::new();
            agent
                .target
                .visit_params(|_, _, _, v| w.extend_from_slice(v));
            runs.push((losses, w));
        }
        for (k, (a, b)) in runs[0].0.iter().zip(&runs[1].0).enumerate() {
            assert!(
                (a - b).abs() <= 1e-4 * a.abs().max(1.0),
                "target_update {target_update}, step {}: loss {a} vs {b} with 2 shards",
                k + 1
            );
        }
        let max = runs[0]
            .1
            .iter()
            .zip(&runs[1].1)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            max < 1e-4,
            "target_update {target_update}: target differs by {max}"
        );
    }
    let mut params = Vec::new();
    let mut losses = Vec::new();
    for shards in [1usize, 2, 3] {
        let mut t = s.train.clone();
        t.grad_shards = shards;
        t.adam.lr = 1e-2;
        let mut agent = Agent::new(&s.model, &t, 9).unwrap();
        losses.push(agent.train_step(&b, 1).unwrap());
        let mut w = Vec::new();
        agent
            .online
            .visit_params(|_, _, _, v| w.extend_from_slice(v));
        params.push(w);
    }
    for k in 1..3 {
        assert!(
            (losses[k] - losses[0]).abs() <= 1e-5 * losses[0].abs().max(1.0),
            "{losses:?}"
        );
        let max = params[0]
            .iter()
            .zip(&params[k])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            max < 1e-5,
            "shards {}: max parameter difference {max}",
            k + 1
        );
    }
}

/// A step on one thread (every shard on the primary networks, gradients swapped into the
/// replicas) gives the same bits as the shards in parallel, also when the thread count
/// changes between steps (the replicas' parameters, not copied on one thread, are refreshed
/// before a parallel step), across hard and soft target updates.
#[test]
fn one_thread_and_parallel_steps_give_the_same_bits() {
    let s = spec("smoke", "[train]\nbatch_size = 11\n");
    let b = smoke_batch(&s, 11);
    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    let bits = |agent: &Agent| {
        let mut w: Vec<u32> = Vec::new();
        for net in [&agent.online, &agent.target] {
            net.visit_params(|_, _, _, v| w.extend(v.iter().map(|x| x.to_bits())));
        }
        w
    };
    for (shards, target_update) in [(2usize, 3u64), (3, 3), (3, 0)] {
        let mut t = s.train.clone();
        t.grad_shards = shards;
        t.adam.lr = 1e-2;
        t.target_update = target_update;
        t.tau = 0.3;
        // Thread counts per step: all one, all two, and changing.
        let schedules: [&[usize]; 3] = [&[1; 8], &[2; 8], &[1, 1, 2, 1, 2, 2, 1, 2]];
        let runs: Vec<(Vec<u32>, Vec<u32>)> = schedules
            .iter()
            .map(|sched| {
                let mut agent = Agent::new(&s.model, &t, 9).unwrap();
                let mut losses = Vec::new();
                for (k, &threads) in sched.iter().enumerate() {
                    let pool = &pools[threads - 1];
                    let loss = pool.install(|| agent.train_step(&b, k as u64 + 1)).unwrap();
                    losses.push(loss.to_bits());
                }
                (losses, bits(&agent))
            })
            .collect();
        for (r, name) in runs[1..].iter().zip(["two threads", "changing"]) {
            assert_eq!(runs[0].0, r.0, "{shards} shards, {name}: losses");
            assert!(
                runs[0].1 == r.1,
                "{shards} shards, {name}: parameters differ"
            );
        }
    }
}

/// The shield-margin loss (`train.shield_margin_weight`) ranks the actions the batch's
/// verdicts reject below the best accepted one; without it nothing does.
#[test]
fn shield_margin_loss_ranks_rejected_actions_below_accepted_ones() {
    let s = spec("smoke", "[train]\nbatch_size = 12\n");
    let mut b = smoke_batch(&s, 12);
    // Every driving action (v > 0: indices 5..15) rejected, whatever the state.
    let rejected: u64 = 0x7FE0;
    b.unsafe_actions = vec![rejected; 12];
    let violation = |weight: f64| {
        let mut t = s.train.clone();
        t.adam.lr = 1e-2;
        t.shield_margin_weight = weight;
        t.shield_margin = 1.0;
        let mut agent = Agent::new(&s.model, &t, 9).unwrap();
        for k in 1..=60 {
            agent.train_step(&b, k).unwrap();
        }
        let na = agent.online.output_len();
        let q = agent.online.infer(&b.obs, &b.obs_aux, 12).to_vec();
        let mut dq = vec![0.0; q.len()];
        nav_cnn::margin_loss(&q, &b.unsafe_actions, na, 1.0, 1.0, &mut dq)
    };
    let (off, on) = (violation(0.0), violation(1.0));
    assert!(on < 0.05, "with the loss: mean violation {on}");
    assert!(off > 10.0 * on, "without: {off}, with: {on}");
}
