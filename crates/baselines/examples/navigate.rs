//! Drives the A* navigator and DWA on test layouts of a scenario family and prints each
//! episode's outcome.
//!
//! `cargo run --release -p nav-baselines --example navigate -- [FAMILY] [EPISODES]`
//! (default: office, 3).

use nav_baselines::{AstarNavConfig, AstarNavigator, Dwa, DwaConfig};
use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::{NavEnv, Policy, ScenarioSpec, SimConfig, Subset, run_episode};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let family = args.next().unwrap_or_else(|| "office".into());
    let episodes: usize = args.next().map_or(Ok(3), |n| n.parse())?;
    let spec = ScenarioSpec::load(&family)?;
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(episodes).collect();
    let sim = SimConfig::default();
    let mut env = NavEnv::new(
        sim.clone(),
        spec,
        ScanGeometry::default(),
        LocalMapConfig::default(),
    )?;
    let mut planners: Vec<Box<dyn Policy>> = vec![
        Box::new(AstarNavigator::new(AstarNavConfig::default(), sim.clone())),
        Box::new(Dwa::new(DwaConfig::default(), sim)),
    ];
    for p in &mut planners {
        for &seed in &seeds {
            let rec = run_episode(&mut env, p.as_mut(), seed)?;
            println!(
                "{} on {family} seed {seed}: {:?} in {:.1} s, {:.1} m driven (shortest {:.1} m)",
                p.name(),
                rec.event,
                rec.time,
                rec.path_length,
                rec.shortest_path
            );
        }
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
