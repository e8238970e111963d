//! Runs a uniformly random policy on test layouts of a scenario family and prints each
//! episode's event, length and reward terms.
//!
//! `cargo run --release -p nav-sim --example random_policy -- [FAMILY] [EPISODES]`
//! (FAMILY: warehouse, office, factory, mall or a family TOML file; default warehouse, 5).

use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::{Environment, NavEnv, ScenarioSpec, SimConfig, Subset};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let family = args.next().unwrap_or_else(|| "warehouse".into());
    let episodes: usize = args.next().map_or(Ok(5), |n| n.parse())?;
    let spec = ScenarioSpec::load(&family)?;
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(episodes).collect();
    let mut env = NavEnv::new(
        SimConfig::default(),
        spec,
        ScanGeometry::default(),
        LocalMapConfig::default(),
    )?;
    let mut x = 0x5eed_u64; // a small LCG: any random source will do
    for seed in seeds {
        env.reset(seed)?;
        let (mut steps, mut ret, mut dist, mut col, mut smooth) = (0, 0.0, 0.0, 0.0, 0.0);
        let event = loop {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let step = env.step((x >> 33) as usize % env.num_actions());
            steps += 1;
            ret += step.reward;
            (dist, col, smooth) = (
                dist + step.info.terms.dist,
                col + step.info.terms.col,
                smooth + step.info.terms.smooth,
            );
            if let Some(e) = step.info.event {
                break e;
            }
        };
        println!(
            "{family} seed {seed}: {event:?} after {steps} steps ({:.1} s); return {ret:.2} \
             (progress {dist:.2}, safety {col:.2}, smoothness {smooth:.2})",
            env.time()
        );
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
