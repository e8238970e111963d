//! `nav bench train`: env and gradient steps per second at the default settings, and checkpoint costs.

use super::*;

/// One measured training run: (env steps, gradient steps, wall seconds).
pub(super) fn train_run(
    cfg: &Config,
    episodes: u64,
    learn: bool,
    threads: usize,
) -> Result<(u64, u64, f64)> {
    let mut t = cfg.train.clone();
    t.episodes = episodes;
    t.eval_every = 0;
    t.checkpoint_every = episodes;
    // Gradient steps from the first full batch on (the default waits for 2,000 steps), or none.
    t.learning_starts = if learn {
        t.batch_size as u64
    } else {
        u64::MAX / 2
    };
    // Keep ε at its start value so every repetition explores alike.
    t.epsilon.decay_steps = u64::MAX / 2;
    let mut c = cfg.clone();
    c.train = t;
    let spec = c.run_spec()?;
    static RUN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = RUN.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("nav-bench-train-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let t0 = Instant::now();
    let s = pool.install(|| nav_agents::train(&spec, &dir, false, &mut nav_agents::Silent));
    let wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let s = s?;
    Ok((s.counters.env_steps, s.counters.grad_steps, wall))
}

/// The validation thresholds time to quality is reported at.
const THRESHOLDS: [f64; 2] = [0.90, 0.95];

/// Time to quality of `run` under every validation column it has (a DQN's `sr` and maybe
/// `sr_off`, `sr_crowd`; a soft actor-critic's `sr_off` alone), as JSON.
fn quality_json(run: &std::path::Path) -> Result<serde_json::Value> {
    let mut out = serde_json::Map::new();
    let mut missing = None;
    for col in ["sr", "sr_off", "sr_crowd"] {
        match nav_agents::time_to_quality(run, col, &THRESHOLDS) {
            Ok(q) => {
                out.insert(col.into(), serde_json::to_value(&q)?);
            }
            Err(e) if e.to_string().contains("no column") => {
                missing.get_or_insert(e);
            }
            Err(e) => return Err(e.into()),
        }
    }
    match missing {
        // Not one validation column: say what the file has.
        Some(e) if out.is_empty() => Err(e.into()),
        _ => Ok(serde_json::Value::Object(out)),
    }
}

fn print_quality(run: &std::path::Path, q: &serde_json::Value) {
    println!(
        "time to quality of {} (training wall time, validations before included):",
        run.display()
    );
    for (col, what) in [
        ("sr", "shield on"),
        ("sr_off", "network alone"),
        ("sr_crowd", "among people, shield on"),
    ] {
        let Some(v) = q.get(col) else { continue };
        let mut parts = Vec::new();
        for r in v["reached"].as_array().into_iter().flatten() {
            let th = r[0].as_f64().unwrap_or(0.0) * 100.0;
            parts.push(match r[1].as_object() {
                Some(o) => format!(
                    "{th:.0} % after {:.0} s (episode {}, {} env steps)",
                    o["wall_s"].as_f64().unwrap_or(f64::NAN),
                    o["episode"],
                    o["env_steps"]
                ),
                None => format!("{th:.0} % never"),
            });
        }
        let floor = match v["min_after_highest"].as_f64() {
            Some(m) => format!("; lowest validation after it {:.0} %", 100.0 * m),
            None => String::new(),
        };
        println!("  {what} ({col}): {}{floor}", parts.join(", "));
    }
}

pub(super) fn train(targs: &TrainBenchArgs, cfg: &Config) -> Result<()> {
    if let Some(run) = &targs.run {
        let q = quality_json(run)?;
        if targs.common.json {
            println!("{}", serde_json::to_string_pretty(&q)?);
        } else {
            print_quality(run, &q);
        }
        return Ok(());
    }
    let args = &targs.common;
    let (episodes, reps) = if args.quick { (2, 1) } else { (6, 3) };
    let all = rayon::current_num_threads();
    // (label, threads, with gradient steps, per repetition: env steps, gradient steps, wall s)
    type Row<'a> = (&'a str, usize, bool, Vec<(u64, u64, f64)>);
    let mut rows: Vec<Row> = vec![
        ("train, 1 thread", 1, true, Vec::new()),
        ("train, all threads", all, true, Vec::new()),
        ("acting only, 1 thread", 1, false, Vec::new()),
    ];
    for _ in 0..reps {
        for r in rows.iter_mut() {
            r.3.push(train_run(cfg, episodes, r.2, r.1)?);
        }
    }
    // Rates over the summed repetitions (every repetition runs the same episodes).
    let rate = |v: &[(u64, u64, f64)]| {
        let (e, g, w) = v.iter().fold((0u64, 0u64, 0.0f64), |a, x| {
            (a.0 + x.0, a.1 + x.1, a.2 + x.2)
        });
        (e as f64 / w, g as f64 / w, e, g)
    };
    let (e1, g1, steps, grads) = rate(&rows[0].3);
    let (ea, ga, _, _) = rate(&rows[1].3);
    let (e0, _, _, _) = rate(&rows[2].3);
    // Share of the 1-thread wall time spent outside acting and stepping the environment.
    let grad_share = 1.0 - e1 / e0;
    let (replay_mb, replay_write_ms, replay_read_ms, replay_n) = replay_checkpoint(args, cfg)?;
    let (state_mb, state_ms, policy_mb, policy_ms) = state_checkpoint(cfg)?;
    let quality = if targs.to_quality {
        let (dir, temporary) = match &targs.out {
            Some(d) => (d.clone(), false),
            None => (
                std::env::temp_dir().join(format!("nav-bench-quality-{}", std::process::id())),
                true,
            ),
        };
        let spec = cfg.run_spec()?;
        let t0 = Instant::now();
        let s = nav_agents::train(&spec, &dir, false, &mut nav_agents::Silent)?;
        let wall = t0.elapsed().as_secs_f64();
        let mut q = quality_json(&dir)?;
        q["run"] = serde_json::json!({
            "episodes": s.counters.episode,
            "env_steps": s.counters.env_steps,
            "grad_steps": s.counters.grad_steps,
            "wall_s": wall,
            "kernels_isa": s.kernels_isa,
        });
        if !targs.common.json {
            print_quality(&dir, &q);
        }
        if temporary {
            let _ = std::fs::remove_dir_all(&dir);
        }
        Some(q)
    } else {
        None
    };
    if args.json {
        let j = serde_json::json!({
            "time_to_quality": quality,
            "threads": all,
            "batch_size": cfg.train.batch_size,
            "train_every": cfg.train.train_every,
            "episodes_per_rep": episodes,
            "reps": reps,
            "env_steps": steps,
            "grad_steps": grads,
            "env_steps_per_s": ea,
            "grad_steps_per_s": ga,
            "env_steps_per_s_1thread": e1,
            "grad_steps_per_s_1thread": g1,
            "acting_env_steps_per_s_1thread": e0,
            "grad_share_of_wall_1thread": grad_share,
            "replay_checkpoint_transitions": replay_n,
            "replay_checkpoint_mb": replay_mb,
            "replay_checkpoint_write_ms": replay_write_ms,
            "replay_checkpoint_read_ms": replay_read_ms,
            "state_checkpoint_mb": state_mb,
            "state_checkpoint_write_ms": state_ms,
            "policy_checkpoint_mb": policy_mb,
            "policy_checkpoint_write_ms": policy_ms,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "training loop at batch {} every {} env steps, {episodes} episodes x {reps} (ε = 1)",
            cfg.train.batch_size, cfg.train.train_every
        );
        println!("  {all} threads: {ea:8.1} env steps/s  {ga:7.1} gradient steps/s");
        println!("  1 thread:  {e1:8.1} env steps/s  {g1:7.1} gradient steps/s");
        println!(
            "  acting and stepping only, 1 thread: {e0:8.1} env steps/s (gradient steps take {:.0} % of the 1-thread wall time)",
            100.0 * grad_share
        );
        println!(
            "  replay buffer in a checkpoint ({replay_n} transitions): {replay_mb:.0} MB, written in {replay_write_ms:.0} ms, read in {replay_read_ms:.0} ms"
        );
        println!(
            "  training state: {state_mb:.1} MB in {state_ms:.1} ms; policy checkpoint: {policy_mb:.1} MB in {policy_ms:.1} ms"
        );
    }
    Ok(())
}

/// Size and write time of the training state (online and target networks, Adam moments) and
/// of one policy checkpoint at the configured model: (state MB, ms, policy MB, ms), medians of 5.
pub(super) fn state_checkpoint(cfg: &Config) -> Result<(f64, f64, f64, f64)> {
    let agent = nav_agents::Agent::new(&cfg.model, &cfg.train, cfg.seed)?;
    let dir = std::env::temp_dir().join(format!("nav-bench-state-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let (sp, pp) = (
        dir.join("state.safetensors"),
        dir.join("policy.safetensors"),
    );
    let counters = nav_agents::Counters::default();
    let text = cfg.to_toml()?;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mut st, mut pt) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let t0 = Instant::now();
        nav_agents::state::save(&agent, &counters, &text, &sp)?;
        st.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        nav_cnn::checkpoint::save(&agent.online, &pp, &[("config", text.clone())])?;
        pt.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let mb = |p: &std::path::Path| -> Result<f64> { Ok(std::fs::metadata(p)?.len() as f64 / 1e6) };
    let out = (mb(&sp)?, median(st), mb(&pp)?, median(pt));
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}

/// Size and write/read time of the replay-buffer file a checkpoint writes, for a buffer filled
/// to `train.replay_capacity` (quick: a tenth) with one real observation. Returns (MB, write
/// ms, read ms, transitions).
pub(super) fn replay_checkpoint(args: &BenchArgs, cfg: &Config) -> Result<(f64, f64, f64, usize)> {
    let cap = if args.quick {
        (cfg.train.replay_capacity / 10).max(1)
    } else {
        cfg.train.replay_capacity
    };
    let spec = nav_sim::ScenarioSpec::load("warehouse")?;
    let mut env = nav_sim::NavEnv::new(cfg.sim.clone(), spec, cfg.lidar, cfg.local_map.clone())?;
    env.reset_task(400, None)?;
    let codec = nav_agents::ObsCodec::for_local_map(&cfg.local_map);
    let mut b = nav_agents::ReplayBuffer::new(codec.clone(), nav_sim::AUX_LEN, cap);
    b.begin_episode(env.obs_map(), env.obs_aux());
    for i in 0..cap {
        let end = i % 200 == 199;
        b.push(i % 15, 0.5, end, false, env.obs_map(), env.obs_aux());
        if end {
            b.begin_episode(env.obs_map(), env.obs_aux());
        }
    }
    let path = std::env::temp_dir().join(format!("nav-bench-replay-{}.bin", std::process::id()));
    let t0 = Instant::now();
    {
        use std::io::Write;
        let f = std::fs::File::create(&path)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        b.write_to(0, &mut w)?;
        w.flush()?;
    }
    let write_ms = t0.elapsed().as_secs_f64() * 1e3;
    let bytes = std::fs::metadata(&path)?.len() as f64;
    let t0 = Instant::now();
    let f = std::fs::File::open(&path)?;
    let read = nav_agents::ReplayBuffer::read_from(
        codec,
        nav_sim::AUX_LEN,
        cap,
        &mut std::io::BufReader::with_capacity(1 << 20, f),
    );
    let read_ms = t0.elapsed().as_secs_f64() * 1e3;
    let _ = std::fs::remove_file(&path);
    read.map_err(|e| anyhow::anyhow!("replay buffer read back: {e}"))?;
    Ok((bytes / 1e6, write_ms, read_ms, cap))
}
