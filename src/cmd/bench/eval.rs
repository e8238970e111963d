//! `nav bench eval`: greedy validation episodes, the sequential evaluator (one forward per
//! episode and step) against the lockstep one (one forward per step for all running episodes),
//! on the same episodes, alternating; the records are checked equal.

use super::*;

pub(super) fn eval(args: &BenchArgs, cfg: &Config) -> Result<()> {
    let (n, reps) = if args.quick { (4, 1) } else { (16, 3) };
    let family = nav_sim::ScenarioSpec::load(&cfg.train.scenarios)?;
    let units: Vec<(u64, Option<u64>)> = family
        .split
        .seeds(nav_sim::Subset::Val)
        .take(n)
        .map(|s| (s, None))
        .collect();
    let make_env = || {
        nav_sim::NavEnv::new(
            cfg.sim.clone(),
            family.clone(),
            cfg.lidar,
            cfg.local_map.clone(),
        )
    };
    // An untrained network of the configured model: its episodes mostly run to the timeout,
    // the longest validation passes of a training.
    let agent = nav_agents::Agent::new(&cfg.model, &cfg.train, cfg.seed)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let strip = |mut v: Vec<nav_sim::EpisodeRecord>| {
        for r in &mut v {
            r.decision_ms.clear();
        }
        v
    };
    let (mut seq, mut lock) = (Vec::new(), Vec::new());
    let mut steps = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        let a =
            pool.install(|| nav_agents::evaluate_greedy_tasks(&agent.online, &make_env, &units))?;
        seq.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let b = pool.install(|| {
            nav_agents::evaluate_greedy_lockstep(
                &agent.online,
                &make_env,
                &units,
                nav_agents::LOCKSTEP_WIDTH,
            )
        })?;
        lock.push(t0.elapsed().as_secs_f64());
        steps = a.iter().map(|r| r.steps).sum::<usize>();
        anyhow::ensure!(
            strip(a) == strip(b),
            "the lockstep evaluator's episodes differ from the sequential ones"
        );
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (s, l) = (median(seq), median(lock));
    if args.json {
        let j = serde_json::json!({
            "episodes": n,
            "env_steps": steps,
            "reps": reps,
            "lockstep_width": nav_agents::LOCKSTEP_WIDTH,
            "sequential_s": s,
            "lockstep_s": l,
            "lockstep_over_sequential": l / s,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "greedy validation, {n} episodes ({steps} env steps), untrained network, 1 thread, median of {reps}"
        );
        println!("  sequential: {s:8.2} s");
        println!(
            "  lockstep ({} at a time): {l:8.2} s  ({:.2}x the sequential time; same records)",
            nav_agents::LOCKSTEP_WIDTH,
            l / s
        );
    }
    Ok(())
}
