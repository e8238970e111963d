//! Guards the contract that an episode is a pure function of (scenario, seed, actions): the same
//! inputs give bit-identical poses, velocities and rewards, whatever the rayon thread count.

use nav_sim::{Environment, NavEnv, ScenarioSpec, VecEnv};

use crate::{lidar, local_map, sim_cfg};

fn run(family: &str, seed: u64) -> u64 {
    let mut env = NavEnv::new(
        sim_cfg(),
        ScenarioSpec::load(family).unwrap(),
        lidar(),
        local_map(),
    )
    .unwrap();
    env.reset(seed).unwrap();
    // Every value's bits, in order, fingerprinted once at the end.
    let mut bits = String::new();
    let mut mix = |x: u64| bits.push_str(&format!("{x:016x}"));
    for k in 0..300u64 {
        let s = env.step(((k * 7 + seed) % 15) as usize);
        for v in [
            s.info.pose[0],
            s.info.pose[1],
            s.info.pose[2],
            s.info.v,
            s.info.omega,
            s.reward,
            s.info.d_obs,
        ] {
            mix(v.to_bits());
        }
        for r in &env.scan().ranges {
            mix(r.to_bits() as u64);
        }
        if s.terminated || s.truncated {
            env.reset(seed + 1000 + k).unwrap();
        }
    }
    nav_core::fnv1a(&bits)
}

#[test]
fn same_seed_same_bits() {
    for family in ["warehouse", "mall"] {
        assert_eq!(run(family, 11), run(family, 11), "{family}");
        assert_ne!(
            run(family, 11),
            run(family, 12),
            "{family}: different seeds should differ"
        );
    }
}

#[test]
fn vec_env_is_independent_of_thread_count() {
    let make = || {
        let envs = (0..4)
            .map(|i| {
                let mut e = NavEnv::new(
                    sim_cfg(),
                    ScenarioSpec::load("warehouse").unwrap(),
                    lidar(),
                    local_map(),
                )
                .unwrap();
                e.reset(100 + i).unwrap();
                e
            })
            .collect();
        VecEnv {
            envs,
            parallel_min: 1,
        }
    };
    let trace = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut v = make();
            let mut out = Vec::new();
            for k in 0..50 {
                let steps = v.step_all(&[k % 15, (k + 3) % 15, (k + 7) % 15, (k + 11) % 15]);
                for (i, s) in steps.iter().enumerate() {
                    out.push((s.reward.to_bits(), s.info.pose[0].to_bits()));
                    if s.terminated || s.truncated {
                        v.envs[i].reset(500 + k as u64).unwrap();
                    }
                }
            }
            out
        })
    };
    assert_eq!(trace(1), trace(2));
}
