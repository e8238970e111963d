//! `nav bench`: speed figures measured against a baseline in the same run, in the same process,
//! alternating the two in every repetition so machine noise hits both (`shared/PITFALLS.md`).
//! Absolute times on a shared machine move by up to 1.4x between runs; ratios do not.

use nav_sim::Environment;
use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use nav_cnn::bench_fixtures::inputs;
use nav_cnn::qstep::{Batch, StepConfig, StepScratch, dqn_step};
use nav_cnn::{Adam, AdamConfig, LossKind, Network, Threads};
use nav_grid::bench_fixtures::{naive_bresenham_occupancy, random_grid, shelf_grid};
use nav_grid::{DistanceField, DistanceScratch, LocalMapBuilder, ObstacleCells, Pose2, cast_scan};

use crate::config::Config;

/// `nav bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Local map building (vs a naive Bresenham rasteriser) and the 512 x 512 distance transform.
    Grid(BenchArgs),
    /// The configured Q-network: batch-1 forward, per-op GFLOP/s, and the DQN train step at
    /// batch 128 on 1 and 2 threads. Compare with PyTorch / ONNX Runtime via
    /// `scripts/bench_torch.py` (same shapes, same machine).
    Cnn(BenchArgs),
    /// Environment steps per second (warehouse, lidar, local map) against the naive composition
    /// of rapier's step, its query-pipeline ray casts and a Bresenham rasteriser.
    Sim(BenchArgs),
    /// The training loop at the configured settings (`nav train` without validation or
    /// checkpoints): environment steps/s and gradient steps/s on 1 thread and on all threads
    /// of the pool, alternating, plus the acting-only rate (no gradient steps) of the same
    /// episodes, so the share of the gradient steps in the wall time is measured in-run.
    Train(BenchArgs),
    /// Grid A* on the Moving AI 512 x 512 maps against the `pathfinding` crate's A* on the same
    /// queries (needs `shared/data`).
    Astar(BenchArgs),
}

/// Options shared by the benchmarks.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Fewer repetitions (a smoke run; figures are noisier).
    #[arg(long)]
    pub quick: bool,
}

/// Sorted samples in microseconds.
pub struct Samples(Vec<f64>);

impl Samples {
    fn quantile(&self, q: f64) -> f64 {
        let i = ((self.0.len() - 1) as f64 * q).round() as usize;
        self.0[i]
    }
    /// Median, µs.
    pub fn median(&self) -> f64 {
        self.quantile(0.5)
    }
    /// 99th percentile, µs.
    pub fn p99(&self) -> f64 {
        self.quantile(0.99)
    }
}

/// Times `a` and `b` alternately, `reps` times each, after a warm-up; each sample is the mean
/// over `inner` calls (so sub-microsecond timer resolution does not matter).
pub fn interleaved(
    reps: usize,
    inner: usize,
    mut a: impl FnMut(),
    mut b: impl FnMut(),
) -> (Samples, Samples) {
    for _ in 0..inner.max(3) {
        a();
        b();
    }
    let (mut sa, mut sb) = (Vec::with_capacity(reps), Vec::with_capacity(reps));
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..inner {
            a();
        }
        sa.push(t.elapsed().as_secs_f64() * 1e6 / inner as f64);
        let t = Instant::now();
        for _ in 0..inner {
            b();
        }
        sb.push(t.elapsed().as_secs_f64() * 1e6 / inner as f64);
    }
    sa.sort_by(f64::total_cmp);
    sb.sort_by(f64::total_cmp);
    (Samples(sa), Samples(sb))
}

/// Runs a `nav bench` subcommand.
pub fn run(cmd: BenchCommand, cfg: &Config) -> Result<()> {
    match cmd {
        BenchCommand::Grid(args) => grid(&args, cfg),
        BenchCommand::Cnn(args) => cnn(&args, cfg),
        BenchCommand::Sim(args) => sim(&args, cfg),
        BenchCommand::Astar(args) => astar(&args),
        BenchCommand::Train(args) => train(&args, cfg),
    }
}

/// One measured training run: (env steps, gradient steps, wall seconds).
fn train_run(cfg: &Config, episodes: u64, learn: bool, threads: usize) -> Result<(u64, u64, f64)> {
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
    c.train = t.clone();
    let spec = nav_dqn::RunSpec {
        seed: cfg.seed,
        sim: cfg.sim.clone(),
        lidar: cfg.lidar,
        local_map: cfg.local_map.clone(),
        model: cfg.model.clone(),
        train: t,
        config_toml: c.to_toml()?,
    };
    static RUN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = RUN.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("nav-bench-train-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let t0 = Instant::now();
    let s = pool.install(|| nav_dqn::train(&spec, &dir, false, &mut nav_dqn::Silent));
    let wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let s = s?;
    Ok((s.counters.env_steps, s.counters.grad_steps, wall))
}

fn train(args: &BenchArgs, cfg: &Config) -> Result<()> {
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
    if args.json {
        let j = serde_json::json!({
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
fn state_checkpoint(cfg: &Config) -> Result<(f64, f64, f64, f64)> {
    let agent = nav_dqn::Agent::new(&cfg.model, &cfg.train, cfg.seed)?;
    let dir = std::env::temp_dir().join(format!("nav-bench-state-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let (sp, pp) = (
        dir.join("state.safetensors"),
        dir.join("policy.safetensors"),
    );
    let counters = nav_dqn::Counters::default();
    let text = cfg.to_toml()?;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mut st, mut pt) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let t0 = Instant::now();
        nav_dqn::state::save(&agent, &counters, &text, &sp)?;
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
fn replay_checkpoint(args: &BenchArgs, cfg: &Config) -> Result<(f64, f64, f64, usize)> {
    let cap = if args.quick {
        (cfg.train.replay_capacity / 10).max(1)
    } else {
        cfg.train.replay_capacity
    };
    let spec = nav_sim::ScenarioSpec::load("warehouse")?;
    let mut env = nav_sim::NavEnv::new(cfg.sim.clone(), spec, cfg.lidar, cfg.local_map.clone())?;
    env.reset_task(400, None)?;
    let codec = nav_dqn::ObsCodec::for_local_map(&cfg.local_map);
    let mut b = nav_dqn::ReplayBuffer::new(codec.clone(), nav_sim::AUX_LEN, cap);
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
    let read = nav_dqn::ReplayBuffer::read_from(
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

fn grid(args: &BenchArgs, cfg: &Config) -> Result<()> {
    let reps = if args.quick { 30 } else { 300 };
    let grid = shelf_grid();
    let pose = Pose2::new(12.3, 4.6, 0.4);
    let mut scan = cfg.lidar.empty_scan();
    cast_scan(&grid, pose, &cfg.lidar, ObstacleCells::Occupied, &mut scan);
    let mut builder = LocalMapBuilder::new(cfg.local_map.clone(), cfg.sim.robot.radius as f32)?;
    let mut out = vec![0.0f32; cfg.local_map.len()];
    let s = cfg.local_map.size;
    let mut plane = vec![0.0f32; s * s];
    let res = cfg.local_map.resolution;
    let (ours, naive) = interleaved(
        reps,
        20,
        || builder.build_into(black_box(&scan), black_box(pose), (20.0, 9.0), &mut out),
        || naive_bresenham_occupancy(black_box(&scan), &mut plane, s, res),
    );
    let map = random_grid(512, 512, 0.1, 7);
    let mut df = DistanceField::compute(&map, ObstacleCells::Occupied);
    let mut scratch = DistanceScratch::default();
    let mut dt = Vec::new();
    for _ in 0..reps.min(60) {
        let t = Instant::now();
        df.compute_into(black_box(&map), ObstacleCells::Occupied, &mut scratch);
        dt.push(t.elapsed().as_secs_f64() * 1e3);
    }
    dt.sort_by(f64::total_cmp);
    let dt = Samples(dt);
    let channels = cfg.local_map.channels.len();
    if args.json {
        let v = serde_json::json!({
            "local_map_us_median": ours.median(),
            "local_map_us_p99": ours.p99(),
            "naive_bresenham_occupancy_us_median": naive.median(),
            "local_map_speedup_vs_naive": naive.median() / ours.median(),
            "distance_transform_512_ms_median": dt.median(),
            "distance_transform_512_ms_p99": dt.p99(),
            "local_map": format!("{channels} x {s} x {s}, {} rays", cfg.lidar.rays),
        });
        println!("{v}");
    } else {
        println!("| kernel | median | p99 | budget |");
        println!("|---|---|---|---|");
        println!(
            "| local map {channels}x{s}x{s} from {} rays | {:.1} µs | {:.1} µs | 20 µs |",
            cfg.lidar.rays,
            ours.median(),
            ours.p99()
        );
        println!(
            "| baseline: Bresenham occupancy channel only | {:.1} µs | {:.1} µs | |",
            naive.median(),
            naive.p99()
        );
        println!(
            "| distance transform 512 x 512 | {:.2} ms | {:.2} ms | 5 ms |",
            dt.median(),
            dt.p99()
        );
        println!(
            "\nlocal map: {:.2}x faster than the naive single-channel rasteriser (same run)",
            naive.median() / ours.median()
        );
    }
    Ok(())
}

/// Fixed peak used for "fraction of peak": fp32 FMA throughput of one core of the reference
/// machine at its nominal 2.6 GHz (`shared/anchors.md`).
const PEAK_GFLOPS: f64 = 166.0;

fn train_step_ms(cfg: &Config, threads: Threads, reps: usize) -> Result<f64> {
    let batch = 128;
    let mut online = Network::new(&cfg.model, 1)?;
    let mut target = Network::new(&cfg.model, 2)?;
    online.set_threads(threads);
    target.set_threads(threads);
    let il = online.input_len();
    let aux = cfg.model.aux_inputs;
    let obs = inputs(batch * il, 3);
    let next = inputs(batch * il, 4);
    let oa = inputs(batch * aux, 5);
    let na = inputs(batch * aux, 6);
    let actions: Vec<usize> = (0..batch).map(|i| i % online.output_len()).collect();
    let rewards = inputs(batch, 7);
    let terminated: Vec<bool> = (0..batch).map(|i| i % 10 == 0).collect();
    let b = Batch {
        obs: &obs,
        obs_aux: &oa,
        next_obs: &next,
        next_aux: &na,
        actions: &actions,
        rewards: &rewards,
        terminated: &terminated,
    };
    let step = StepConfig {
        gamma: 0.99,
        loss: LossKind::Mse,
        grad_clip: None,
        double_dqn: false,
    };
    let adam_cfg = AdamConfig {
        lr: 1e-4,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.0,
    };
    let mut adam = Adam::new(adam_cfg, &online.param_sizes());
    let mut scratch = StepScratch::default();
    dqn_step(&mut online, &mut target, &mut adam, &b, &step, &mut scratch);
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t0 = Instant::now();
        black_box(dqn_step(
            &mut online,
            &mut target,
            &mut adam,
            &b,
            &step,
            &mut scratch,
        ));
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    Ok(Samples(t).median())
}

fn cnn(args: &BenchArgs, cfg: &Config) -> Result<()> {
    let mut net = Network::new(&cfg.model, 1)?;
    let x = inputs(net.input_len(), 9);
    let aux = inputs(cfg.model.aux_inputs, 10);
    let reps = if args.quick { 200 } else { 3000 };
    for _ in 0..20 {
        black_box(net.infer(&x, &aux, 1));
    }
    let mut fwd = Vec::with_capacity(reps);
    let labels = net.op_labels();
    let mut per_op = vec![Vec::with_capacity(reps); labels.len()];
    let mut times = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        black_box(net.infer(&x, &aux, 1));
        fwd.push(t0.elapsed().as_secs_f64() * 1e6);
        net.forward_timed(&x, &aux, 1, &mut times);
        for (k, d) in times.iter().enumerate() {
            per_op[k].push(d.as_secs_f64() * 1e6);
        }
    }
    fwd.sort_by(f64::total_cmp);
    let fwd = Samples(fwd);
    let ops: Vec<(String, f64, f64)> = labels
        .iter()
        .zip(per_op)
        .map(|((l, f), mut t)| {
            t.sort_by(f64::total_cmp);
            let med = Samples(t).median();
            (
                l.clone(),
                med,
                if med > 0.0 {
                    *f as f64 / (med * 1e3)
                } else {
                    0.0
                },
            )
        })
        .collect();
    // Baseline in the same run: the same network with its convolutions by im2col + one faer
    // GEMM per sample (the method of `shared/anchors.md`'s "naive" figure), interleaved with ours.
    let mut base = Network::new(&cfg.model, 1)?;
    base.set_conv_method(nav_cnn::ConvMethod::Im2col);
    let (ours_b, naive_b) = interleaved(
        if args.quick { 30 } else { 300 },
        5,
        || {
            black_box(net.infer(&x, &aux, 1));
        },
        || {
            black_box(base.infer(&x, &aux, 1));
        },
    );
    let isa = nav_cnn::simd::isa();
    let peak =
        nav_cnn::simd::measure_fma_peak(isa, if args.quick { 2_000_000 } else { 20_000_000 });
    let step_reps = if args.quick { 3 } else { 20 };
    let t1 = train_step_ms(cfg, Threads::Seq, step_reps)?;
    let t2 = train_step_ms(cfg, Threads::Rayon(2), step_reps)?;
    let total_gflops = net.flops_per_sample() as f64 / (fwd.median() * 1e3);
    if args.json {
        let v = serde_json::json!({
            "params": net.param_count(),
            "flops_per_sample": net.flops_per_sample(),
            "isa": isa.name(),
            "forward_b1_us_median": fwd.median(),
            "forward_b1_us_p99": fwd.p99(),
            "forward_b1_gflops": total_gflops,
            "forward_b1_interleaved_us_median": ours_b.median(),
            "forward_b1_im2col_baseline_us_median": naive_b.median(),
            "train_step_b128_ms_median": t1,
            "train_step_b128_ms_median_2t": t2,
            "fma_peak_gflops_measured": peak,
            "gflops": ops.iter().map(|(l, us, g)| serde_json::json!({"op": l, "us_median": us, "gflops": g, "fraction_of_peak": g / PEAK_GFLOPS, "fraction_of_measured_peak": g / peak})).collect::<Vec<_>>(),
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "model: {} parameters, {:.2} MFLOP per sample; kernels: {}; measured FMA peak on this core now: {peak:.0} GFLOP/s",
        net.param_count(),
        net.flops_per_sample() as f64 / 1e6,
        isa.name()
    );
    println!(
        "| op (batch 1, 1 thread) | median µs | GFLOP/s | of peak ({PEAK_GFLOPS} GFLOP/s) | of measured peak |"
    );
    println!("|---|---|---|---|---|");
    for (l, us, g) in &ops {
        println!(
            "| {l} | {us:.1} | {g:.1} | {:.0} % | {:.0} % |",
            100.0 * g / PEAK_GFLOPS,
            100.0 * g / peak
        );
    }
    println!(
        "| **whole forward** | {:.1} (p99 {:.1}) | {total_gflops:.1} | {:.0} % | {:.0} % |",
        fwd.median(),
        fwd.p99(),
        100.0 * total_gflops / PEAK_GFLOPS,
        100.0 * total_gflops / peak
    );
    println!(
        "\nBaseline in the same run (interleaved): convolutions by im2col + faer GEMM {:.1} µs, ours {:.1} µs, ratio {:.2}",
        naive_b.median(),
        ours_b.median(),
        ours_b.median() / naive_b.median()
    );
    println!(
        "\nDQN train step, batch 128 (target fwd + online fwd + backward + Adam): {t1:.1} ms on 1 thread, {t2:.1} ms on 2 threads"
    );
    println!(
        "Reference points on this machine (shared/anchors.md, or run scripts/bench_torch.py): ONNX Runtime b1 103-133 µs, PyTorch eager b1 418-511 µs; PyTorch train step 76-99 ms (1 thread), 51-55 ms (2 threads)."
    );
    Ok(())
}

fn sim(args: &BenchArgs, cfg: &Config) -> Result<()> {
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

fn naive_env_world(env: &mut nav_sim::NavEnv) -> Option<&mut nav_sim::World> {
    env.world_mut()
}

fn astar(args: &BenchArgs) -> Result<()> {
    use nav_baselines::{AstarConfig, movingai_planner};
    use nav_grid::{MovingAiMap, Scenario};
    let Some(dir) = nav_core::shared_data::shared_dir(env!("CARGO_MANIFEST_DIR"))
        .map(|d| d.join("data/movingai/grid2d"))
    else {
        return Err(crate::bad_input(
            "shared/data/movingai not found (set NAV_SHARED_DIR): the A* benchmark runs on the Moving AI 512 x 512 maps",
        ));
    };
    let per_map = if args.quick { 10 } else { 60 };
    let mut rows = Vec::new();
    for name in ["AR0011SR", "8room_000", "maze512-32-0", "random512-10-0"] {
        let map = MovingAiMap::load(dir.join(format!("{name}.map")))?;
        let scen = Scenario::load(dir.join(format!("{name}.map.scen")))?;
        // Queries spread evenly over the buckets (short to long).
        let step = (scen.problems.len() / per_map).max(1);
        let queries: Vec<_> = scen
            .problems
            .iter()
            .step_by(step)
            .take(per_map)
            .cloned()
            .collect();
        let mut ours = movingai_planner(
            &map,
            AstarConfig {
                diagonal: true,
                corner_cutting: false,
            },
        );
        let (w, h) = (map.width() as i64, map.height() as i64);
        let free = map.passable_mask();
        let is_free =
            |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && free[(y * w + x) as usize];
        // pathfinding needs Ord costs: micro-cells (√2 rounded to 1e-6), far finer than the
        // benchmark's tolerance, so both find paths of the same exact length.
        const D: u64 = 1_414_214;
        let their_expansions = std::cell::Cell::new(0usize);
        let theirs = |s: (usize, usize), g: (usize, usize)| {
            pathfinding::directed::astar::astar(
                &(s.0 as i64, s.1 as i64),
                |&(x, y)| {
                    their_expansions.set(their_expansions.get() + 1);
                    let mut v: Vec<((i64, i64), u64)> = Vec::with_capacity(8);
                    for (dx, dy) in [
                        (1i64, 0i64),
                        (-1, 0),
                        (0, 1),
                        (0, -1),
                        (1, 1),
                        (1, -1),
                        (-1, 1),
                        (-1, -1),
                    ] {
                        if !is_free(x + dx, y + dy) {
                            continue;
                        }
                        let diag = dx != 0 && dy != 0;
                        if diag && !(is_free(x + dx, y) && is_free(x, y + dy)) {
                            continue;
                        }
                        v.push(((x + dx, y + dy), if diag { D } else { 1_000_000 }));
                    }
                    v
                },
                |&(x, y)| {
                    let (dx, dy) = (
                        (x - g.0 as i64).unsigned_abs(),
                        (y - g.1 as i64).unsigned_abs(),
                    );
                    dx.max(dy) * 1_000_000 + dx.min(dy) * (D - 1_000_000)
                },
                |&(x, y)| (x as usize, y as usize) == g,
            )
        };
        let (mut to, mut tp, mut same) = (Vec::new(), Vec::new(), 0usize);
        let mut our_expansions = 0usize;
        for q in &queries {
            let t0 = Instant::now();
            let a = ours.plan(q.start, q.goal).ok();
            our_expansions += a.as_ref().map_or(0, |p| p.expanded);
            to.push(t0.elapsed().as_secs_f64() * 1e6);
            let t0 = Instant::now();
            let b = theirs(q.start, q.goal);
            tp.push(t0.elapsed().as_secs_f64() * 1e6);
            if let (Some(a), Some((path, _))) = (a, b) {
                let len: f64 = path
                    .windows(2)
                    .map(|p| {
                        if p[0].0 != p[1].0 && p[0].1 != p[1].1 {
                            std::f64::consts::SQRT_2
                        } else {
                            1.0
                        }
                    })
                    .sum();
                if (len - a.length).abs() <= 1e-6 * a.length.max(1.0) {
                    same += 1;
                }
            }
        }
        to.sort_by(f64::total_cmp);
        tp.sort_by(f64::total_cmp);
        let (mo, mp) = (Samples(to).median(), Samples(tp).median());
        tracing::debug!(
            "{name}: expansions ours {our_expansions}, pathfinding {}",
            their_expansions.get()
        );
        rows.push((name, queries.len(), mo, mp, same));
    }
    if args.json {
        let v: Vec<_> = rows
            .iter()
            .map(|(n, q, o, p, s)| serde_json::json!({"map": n, "queries": q, "ours_us_median": o, "pathfinding_us_median": p, "ratio": o / p, "identical_costs": s}))
            .collect();
        println!("{}", serde_json::json!({ "maps": v }));
    } else {
        println!(
            "| map (512 x 512) | queries | ours µs (median) | pathfinding µs (median) | ours / pathfinding | identical costs |"
        );
        println!("|---|---|---|---|---|---|");
        for (n, q, o, p, s) in &rows {
            println!("| {n} | {q} | {o:.0} | {p:.0} | {:.2} | {s} / {q} |", o / p);
        }
    }
    Ok(())
}
