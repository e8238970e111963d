//! Prints the first steps of an A* navigator episode (debugging aid).
#![allow(clippy::unwrap_used)]
use nav_sim::{Environment, NavEnv, Policy, ScenarioSpec};

fn main() {
    let text = std::fs::read_to_string("configs/default.toml").unwrap();
    #[derive(serde::Deserialize)]
    struct F {
        sim: nav_sim::SimConfig,
        lidar: nav_grid::ScanGeometry,
        local_map: nav_grid::LocalMapConfig,
        baselines: nav_baselines::BaselinesConfig,
    }
    let f: F = toml::from_str(&text).unwrap();
    let seed: u64 = std::env::args().nth(1).map_or(400, |s| s.parse().unwrap());
    let mut env = NavEnv::new(
        f.sim.clone(),
        ScenarioSpec::load("warehouse").unwrap(),
        f.lidar,
        f.local_map,
    )
    .unwrap();
    env.reset(seed).unwrap();
    let mut p = nav_baselines::AstarNavigator::new(f.baselines.astar, f.sim.clone());
    p.reset(&env).unwrap();
    println!("path {:?}", p.path());
    for i in 0..120 {
        let a = p.act(&env);
        let st = env.step(a);
        if i % 5 == 0 {
            println!(
                "{i} a={a} cmd={:?} pose={:.2?} dobs={:.2} replans={}",
                st.info.command,
                st.info.pose,
                st.info.d_obs,
                p.replans()
            );
        }
        if st.info.event.is_some() {
            println!("{:?}", st.info.event);
            break;
        }
    }
}
