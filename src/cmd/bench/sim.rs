//! `nav bench sim`: environment steps per second against the naive composition.

use super::*;

pub(super) fn sim(args: &BenchArgs, cfg: &Config) -> Result<()> {
    use nav_sim::{Environment, NavEnv, ScenarioSpec};
    let spec = ScenarioSpec::load("warehouse")?;
    let mut env = NavEnv::new(
        cfg.sim.clone(),
        spec.clone(),
        cfg.lidar,
        cfg.local_map.clone(),
    )?;
    let mut naive_env = NavEnv::new(cfg.sim.clone(), spec, cfg.lidar, cfg.local_map.clone())?;
    // Generate (and cache) the 20 layouts the timed loop cycles over, outside the timing.
    for seed in (0..20).rev() {
        env.reset(seed)?;
    }
    naive_env.reset(1)?;
    let mut rng = 12345u64;
    let mut next_action = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng >> 33) % 15) as usize
    };
    let mut episode = 1u64;
    let mut naive_scan = cfg.lidar.empty_scan();
    let s = cfg.local_map.size;
    let mut plane = vec![0.0f32; s * s];
    let res = cfg.local_map.resolution;
    let reps = if args.quick { 20 } else { 100 };
    let inner = 50;
    let mut env_step = || {
        let a = next_action();
        let st = env.step(a);
        if st.terminated || st.truncated {
            // Cycle over 20 layouts, as training cycles over its 350 (scenarios are cached).
            episode += 1;
            let _ = env.reset(episode % 20);
        }
    };
    // The naive composition: rapier's physics step, 360 query-pipeline ray casts and a
    // Bresenham rasteriser, on the same world (anchors.md: 80-125 µs here).
    let mut naive_step = || {
        if let Some(w) = naive_env_world(&mut naive_env) {
            w.physics_step_only();
            w.scan_rapier(&mut naive_scan);
            naive_bresenham_occupancy(&naive_scan, &mut plane, s, res);
        }
    };
    let (ours, naive) = interleaved(reps, inner, &mut env_step, &mut naive_step);
    // Breakdown of our step on a fresh world.
    let sc = nav_sim::Scenario::generate(
        &nav_sim::ScenarioSpec::load("warehouse")?,
        2,
        cfg.sim.robot.radius,
    )?;
    let mut world = nav_sim::World::new(&sc, &cfg.sim.robot, 2)?;
    let mut scan = cfg.lidar.empty_scan();
    let mut builder = LocalMapBuilder::new(cfg.local_map.clone(), cfg.sim.robot.radius as f32)?;
    let mut out = vec![0.0f32; cfg.local_map.len()];
    let mut k = 0u64;
    let (physics, _) = interleaved(
        reps,
        inner,
        || {
            k += 1;
            world.step(
                0.3,
                if k % 40 < 20 { 0.5 } else { -0.5 },
                cfg.sim.episode.dt,
            );
        },
        || {},
    );
    let (lidar, _) = interleaved(
        reps,
        inner,
        || black_box(&mut world).scan(&mut scan, 0.0),
        || {},
    );
    let pose = {
        let p = world.robot.pose;
        Pose2::new(p[0], p[1], p[2])
    };
    let (local, _) = interleaved(
        reps,
        inner,
        || builder.build_into(&scan, pose, (sc.goal[0], sc.goal[1]), &mut out),
        || {},
    );
    let steps_per_s = 1e6 / ours.median();
    let naive_steps_per_s = 1e6 / naive.median();
    if args.json {
        let v = serde_json::json!({
            "steps_per_s": steps_per_s,
            "naive_steps_per_s": naive_steps_per_s,
            "speedup_vs_naive": steps_per_s / naive_steps_per_s,
            "step_us_median": ours.median(),
            "step_us_p99": ours.p99(),
            "naive_step_us_median": naive.median(),
            "physics_us": physics.median(),
            "lidar_us": lidar.median(),
            "local_map_us": local.median(),
        });
        println!("{v}");
    } else {
        println!("| one env step (warehouse, 360 rays, 4x64x64 map) | median µs | steps/s/core |");
        println!("|---|---|---|");
        println!(
            "| ours: world step + lidar + local map + reward | {:.1} | {:.0} |",
            ours.median(),
            steps_per_s
        );
        println!(
            "| naive: rapier step + 360 pipeline rays + Bresenham | {:.1} | {:.0} |",
            naive.median(),
            naive_steps_per_s
        );
        println!(
            "\nbreakdown of ours: physics + movers {:.1} µs, lidar {:.1} µs, local map {:.1} µs",
            physics.median(),
            lidar.median(),
            local.median()
        );
        println!(
            "speedup vs the naive composition in the same run: {:.2}x (target 2x)",
            steps_per_s / naive_steps_per_s
        );
    }
    Ok(())
}

pub(super) fn naive_env_world(env: &mut nav_sim::NavEnv) -> Option<&mut nav_sim::World> {
    env.world_mut()
}
