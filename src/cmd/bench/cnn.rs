//! `nav bench cnn`: the network's forward and train step against im2col and the FLOP floor.

use super::*;

/// Fixed peak used for "fraction of peak": fp32 FMA throughput of one core of the reference
/// machine at its nominal 2.6 GHz (`shared/anchors.md`).
const PEAK_GFLOPS: f64 = 166.0;

pub(super) fn train_step_ms(cfg: &Config, threads: Threads, reps: usize) -> Result<f64> {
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

pub(super) fn cnn(args: &BenchArgs, cfg: &Config) -> Result<()> {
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
    // The best of five short rounds: on a shared core a round that loses its time slice
    // reads low, and the peak is what the core can do, not what one round got.
    let peak = (0..5)
        .map(|_| nav_cnn::simd::measure_fma_peak(isa, if args.quick { 400_000 } else { 4_000_000 }))
        .fold(0.0f64, f64::max);
    let step_reps = if args.quick { 3 } else { 20 };
    let t1 = train_step_ms(cfg, Threads::Seq, step_reps)?;
    let t2 = train_step_ms(cfg, Threads::Rayon(2), step_reps)?;
    let (adam_plain, adam_ours) = adam_stuck_ms(isa, if args.quick { 3 } else { 15 })?;
    let adam_path = nav_cnn::AdamPath::chosen(isa);
    let (probe_plain, probe_resting) = nav_cnn::AdamPath::probe(isa);
    let (grads_separate, grads_fused) = grad_passes_ms(if args.quick { 3 } else { 15 })?;
    let (step_copies, step_one) = mlp_step_ms(cfg, if args.quick { 3 } else { 15 })?;
    let bandwidth = triad_gbs(if args.quick { 2 } else { 7 });
    let floor = MlpFloor::new(cfg, peak, bandwidth)?;
    let sac_reps = if args.quick { 3 } else { 15 };
    let (dqn_step, sac_step) = sac_update_ms(cfg, 1, sac_reps)?;
    let (dqn_step2, sac_step2) = sac_update_ms(cfg, 2, sac_reps)?;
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
            "adam_mlp_stuck_ms_plain_f32": adam_plain,
            "adam_mlp_stuck_ms": adam_ours,
            "adam_path_chosen": format!("{adam_path:?}"),
            "adam_probe_us_plain": probe_plain * 1e6,
            "adam_probe_us_resting": probe_resting * 1e6,
            "mlp_grad_passes_ms_separate": grads_separate,
            "mlp_grad_passes_ms_fused": grads_fused,
            "mlp_train_step_1t_ms_replica_copies": step_copies,
            "mlp_train_step_1t_ms": step_one,
            "triad_bandwidth_gbs_measured": bandwidth,
            "mlp_step_gflop": floor.gflop,
            "mlp_step_mbytes": floor.mbytes,
            "mlp_step_floor_ms": floor.ms(),
            "mlp_step_over_floor": step_one / floor.ms(),
            "dqn_agent_step_1t_ms": dqn_step,
            "sac_update_1t_ms": sac_step,
            "dqn_agent_step_2t_ms": dqn_step2,
            "sac_update_2t_ms": sac_step2,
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
        "Adam on the standard DQN's {ADAM_PARAMS} parameters, half of its first moments resting on subnormals in runs (as in training), at {}: the plain f32 loop {adam_plain:.1} ms, with resting blocks taken apart {adam_ours:.1} ms (interleaved), ratio {:.2}; the same bits. Path that `update` takes on this CPU: {adam_path:?} (its probe, 16,384 parameters, half of them resting: plain {:.1} µs, resting {:.1} µs)",
        isa.name(),
        adam_ours / adam_plain,
        probe_plain * 1e6,
        probe_resting * 1e6
    );
    println!(
        "Gradient passes of a standard-DQN step (2 shards of 16: backward, shard sum, norm, clipping): separate passes {grads_separate:.1} ms, fused {grads_fused:.1} ms (interleaved), ratio {:.2}; the same bits",
        grads_fused / grads_separate
    );
    println!(
        "Standard-DQN training step on one thread (batch 32 in 2 shards, Double DQN, clipping, Adam): shards on replicas with copied parameters {step_copies:.1} ms, every shard on the primaries {step_one:.1} ms (interleaved), ratio {:.2}; the same bits",
        step_one / step_copies
    );
    println!(
        "Standard-DQN step floor (batch {}): {:.2} GFLOP at the measured FMA peak = {:.1} ms; {:.0} MB at the measured triad bandwidth ({bandwidth:.1} GB/s) = {:.1} ms; floor (the larger) {:.1} ms. The step takes {step_one:.1} ms: {:.2}x the floor ({:.2}x the sum of both)",
        floor.batch,
        floor.gflop,
        floor.compute_ms(),
        floor.mbytes,
        floor.memory_ms(),
        floor.ms(),
        step_one / floor.ms(),
        step_one / (floor.compute_ms() + floor.memory_ms())
    );
    println!(
        "Default model, batch {}, one thread (interleaved): the DQN agent's training step {dqn_step:.1} ms, a soft actor-critic update {sac_step:.1} ms, ratio {:.2}; two threads: {dqn_step2:.1} ms and {sac_step2:.1} ms, ratio {:.2}",
        cfg.train.batch_size,
        sac_step / dqn_step,
        sac_step2 / dqn_step2
    );
    println!(
        "Reference points on this machine (shared/anchors.md, or run scripts/bench_torch.py): ONNX Runtime b1 103-133 µs, PyTorch eager b1 418-511 µs; PyTorch train step 76-99 ms (1 thread), 51-55 ms (2 threads)."
    );
    Ok(())
}

/// Median milliseconds of the gradient passes of one standard-DQN training step (2 shards of
/// 16 samples, as `nav train` runs it): the separate passes the step made until 2026-12-18
/// (`zero_grad` + `backward` per shard, the replica's gradients added tensor by tensor,
/// `grad_norm`, then `clip_grad_norm`, which takes the norm again) against the fused ones
/// (`backward_fresh` per shard, `sum_grads_norm`, `clip_grads`), interleaved. Both include
/// the backward GEMMs; fails unless both give the same bits.
fn grad_passes_ms(reps: usize) -> Result<(f64, f64)> {
    let model = nav_experiments::suite::shipped_model("mlp")?;
    let shard = 16;
    let make = || -> Result<Vec<Network>> {
        (0..2)
            .map(|_| Ok(Network::new(&model, 1)?))
            .collect::<Result<Vec<_>>>()
    };
    let (mut sep, mut fused) = (make()?, make()?);
    let il = sep[0].input_len();
    let xs: Vec<Vec<f32>> = (0..2).map(|k| inputs(shard * il, 20 + k)).collect();
    let douts: Vec<Vec<f32>> = (0..2).map(|k| inputs(shard * 15, 30 + k)).collect();
    for nets in [&mut sep, &mut fused] {
        for (net, x) in nets.iter_mut().zip(&xs) {
            net.forward(x, &[], shard);
        }
    }
    let clip = 1e-3;
    let (mut t0, mut t1) = (Vec::new(), Vec::new());
    let (mut n0, mut n1) = (0.0f32, 0.0f32);
    for _ in 0..reps {
        let s = Instant::now();
        for (net, d) in sep.iter_mut().zip(&douts) {
            net.zero_grad();
            net.backward(d);
        }
        let (p, rep) = sep.split_at_mut(1);
        let mut g: Vec<&[f32]> = Vec::new();
        rep[0].visit_grads(|x| g.push(x));
        p[0].visit_params_mut(|k, _, d| d.iter_mut().zip(g[k]).for_each(|(d, s)| *d += s));
        n0 = p[0].grad_norm();
        p[0].clip_grad_norm(clip);
        t0.push(s.elapsed().as_secs_f64() * 1e3);
        let s = Instant::now();
        for (net, d) in fused.iter_mut().zip(&douts) {
            net.backward_fresh(d);
        }
        let (q, qrep) = fused.split_at_mut(1);
        n1 = q[0].sum_grads_norm(&[&qrep[0]]);
        q[0].clip_grads(n1, clip);
        t1.push(s.elapsed().as_secs_f64() * 1e3);
    }
    let bits = |n: &Network| {
        let mut v = Vec::new();
        n.visit_grads(|g| v.extend(g.iter().map(|x| x.to_bits())));
        v
    };
    anyhow::ensure!(
        n0.to_bits() == n1.to_bits() && bits(&sep[0]) == bits(&fused[0]),
        "the fused gradient passes gave other bits than the separate ones"
    );
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    Ok((median(t0), median(t1)))
}

/// Median milliseconds of one standard-DQN `Agent::train_step` (the default training
/// settings: batch 32 in 2 shards) in a one-thread pool, with the shards on replicas whose
/// parameters are copied from the primaries every step (as until 2026-12-18) against every
/// shard on the primaries, interleaved, on the same random batch. Fails unless both agents
/// end with the same bits.
fn mlp_step_ms(cfg: &Config, reps: usize) -> Result<(f64, f64)> {
    let model = nav_experiments::suite::shipped_model("mlp")?;
    let train = cfg.train.clone();
    let n = train.batch_size;
    let mut copies = nav_agents::Agent::new(&model, &train, 1)?;
    copies.set_one_thread_path(false);
    let mut one = nav_agents::Agent::new(&model, &train, 1)?;
    let il = one.online.input_len();
    let aux = one.online.config().aux_inputs;
    let na = one.online.output_len();
    let batch = nav_agents::SampledBatch {
        obs: inputs(n * il, 40),
        obs_aux: inputs(n * aux, 41),
        next_obs: inputs(n * il, 42),
        next_aux: inputs(n * aux, 43),
        actions: (0..n).map(|i| i % na).collect(),
        commands: vec![0.0; 2 * n],
        rewards: inputs(n, 44),
        terminated: (0..n).map(|i| i % 10 == 0).collect(),
        truncated: vec![false; n],
        unsafe_actions: vec![0; n],
        discount: (0..n)
            .map(|i| if i % 10 == 0 { 0.0 } else { 0.97 })
            .collect(),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (mut t0, mut t1) = (Vec::new(), Vec::new());
    pool.install(|| -> Result<()> {
        for k in 0..=reps as u64 {
            for (agent, t) in [(&mut copies, &mut t0), (&mut one, &mut t1)] {
                let s = Instant::now();
                black_box(
                    agent
                        .train_step(&batch, k + 1)
                        .map_err(|d| anyhow::anyhow!("{} diverged: {}", d.what, d.value))?,
                );
                if k > 0 {
                    t.push(s.elapsed().as_secs_f64() * 1e3);
                }
            }
        }
        Ok(())
    })?;
    let bits = |a: &nav_agents::Agent| {
        let mut v: Vec<u32> = Vec::new();
        for net in [&a.online, &a.target] {
            net.visit_params(|_, _, _, w| v.extend(w.iter().map(|x| x.to_bits())));
        }
        v
    };
    anyhow::ensure!(
        bits(&copies) == bits(&one),
        "the one-thread training step gave other bits than the step on replicas"
    );
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    Ok((median(t0), median(t1)))
}

/// Median milliseconds of one DQN `Agent::train_step` and one soft actor-critic update on the
/// default model and batch size, in a pool of `threads` threads, interleaved, on the same
/// random batch: what a SAC gradient step costs against the DQN's (the actor, two critics on
/// the batch's actions and on the actor's, two targets and the actor on the next
/// observations). On two threads the DQN splits its batch into `train.grad_shards` shards and
/// the SAC runs its twin critics' passes side by side.
fn sac_update_ms(cfg: &Config, threads: usize, reps: usize) -> Result<(f64, f64)> {
    let train = cfg.train.clone();
    let n = train.batch_size;
    let mut dqn = nav_agents::Agent::new(&cfg.model, &train, 1)?;
    let sac_cfg = nav_agents::SacConfig::of_run(&train);
    let mut sac = nav_agents::Sac::new(&cfg.model, nav_sim::AUX_LEN, sac_cfg, 1)?;
    let il = dqn.online.input_len();
    let aux = dqn.online.config().aux_inputs;
    let na = dqn.online.output_len();
    let batch = nav_agents::SampledBatch {
        obs: inputs(n * il, 50).iter().map(|v| v.abs()).collect(),
        obs_aux: inputs(n * aux, 51),
        next_obs: inputs(n * il, 52).iter().map(|v| v.abs()).collect(),
        next_aux: inputs(n * aux, 53),
        actions: (0..n).map(|i| i % na).collect(),
        commands: inputs(2 * n, 54),
        rewards: inputs(n, 55),
        terminated: (0..n).map(|i| i % 10 == 0).collect(),
        truncated: vec![false; n],
        unsafe_actions: vec![0; n],
        discount: (0..n)
            .map(|i| if i % 10 == 0 { 0.0 } else { 0.99 })
            .collect(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let (mut t0, mut t1) = (Vec::new(), Vec::new());
    pool.install(|| -> Result<()> {
        for k in 0..=reps as u64 {
            let s = Instant::now();
            black_box(
                dqn.train_step(&batch, k + 1)
                    .map_err(|d| anyhow::anyhow!("{} diverged: {}", d.what, d.value))?,
            );
            let d = s.elapsed().as_secs_f64() * 1e3;
            let s = Instant::now();
            black_box(
                sac.update(&batch.as_sac_batch(), k + 1)
                    .map_err(|d| anyhow::anyhow!("{} diverged: {}", d.what, d.value))?,
            );
            if k > 0 {
                t0.push(d);
                t1.push(s.elapsed().as_secs_f64() * 1e3);
            }
        }
        Ok(())
    })?;
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    Ok((median(t0), median(t1)))
}

/// What one standard-DQN training step cannot do without (issue 40's floor), on one core.
/// Work: with B the batch and F the forward FLOPs a sample (2 per weight), the online forward
/// on the batch, the weight-gradient pass (as many multiply-adds as the forward; the first
/// layer needs no input gradient), and the Double-DQN passes over the next observations
/// (online and target): 4·B·F. Traffic: Adam reads parameter, gradient and both moments and
/// writes three of them (28 bytes a parameter); the passes sweep the online weights once (the
/// two online forwards can share a sweep), the target weights once, and write the gradient
/// once (12 bytes): 40 bytes a parameter, nothing assumed to stay in cache (the first layer
/// alone is 16.8 MB). The floor is the larger of the two times, at the FMA peak and the triad
/// bandwidth measured in the same run; the sum of both is the floor with no overlap.
struct MlpFloor {
    batch: usize,
    gflop: f64,
    mbytes: f64,
    peak_gflops: f64,
    bandwidth_gbs: f64,
}

impl MlpFloor {
    fn new(cfg: &Config, peak_gflops: f64, bandwidth_gbs: f64) -> Result<Self> {
        let model = nav_experiments::suite::shipped_model("mlp")?;
        let net = Network::new(&model, 1)?;
        let batch = cfg.train.batch_size;
        Ok(Self {
            batch,
            gflop: 4.0 * batch as f64 * net.flops_per_sample() as f64 / 1e9,
            mbytes: 40.0 * net.param_count() as f64 / 1e6,
            peak_gflops,
            bandwidth_gbs,
        })
    }
    fn compute_ms(&self) -> f64 {
        self.gflop / self.peak_gflops * 1e3
    }
    fn memory_ms(&self) -> f64 {
        self.mbytes / self.bandwidth_gbs
    }
    fn ms(&self) -> f64 {
        self.compute_ms().max(self.memory_ms())
    }
}

/// This core's memory bandwidth in GB/s: STREAM's triad (`a = b + s·c`) over three 64 MiB
/// arrays (far beyond the caches), 24 bytes an element (two reads, one write; the write's
/// allocation read is not counted, as STREAM does not), the best of `reps` rounds.
fn triad_gbs(reps: usize) -> f64 {
    const N: usize = 16 << 20;
    let b = vec![1.0f32; N];
    let c = vec![2.0f32; N];
    let mut a = vec![0.0f32; N];
    let s = black_box(0.5f32);
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        for ((a, b), c) in a.iter_mut().zip(&b).zip(&c) {
            *a = b + s * c;
        }
        black_box(&mut a);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (24 * N) as f64 / best / 1e9
}

/// The standard DQN's parameter count (`configs/models/mlp.toml`).
const ADAM_PARAMS: usize = 4_264_207;

/// Median milliseconds of one Adam step over [`ADAM_PARAMS`] parameters at `isa`, through the
/// plain `f32` loop and through the resting path ([`nav_cnn::AdamPath`]), interleaved, in the state training reaches: the
/// parameters of always-empty inputs get zero gradients, and their first moments rest on a
/// subnormal (4·2⁻¹⁴⁹, a fixed point of ×0.9) while their second moments are still normal
/// (×0.999 a step takes ~70 000 steps to get there). At episode 550 of the standard DQN's
/// seed-42 run, 46.6 % of the first layer's first moments rested, filling 42.7 % of its
/// 16-value blocks; no second moment was subnormal. Here: alternate runs of 4096 rest.
fn adam_stuck_ms(isa: nav_cnn::simd::Isa, reps: usize) -> Result<(f64, f64)> {
    let n = ADAM_PARAMS;
    let resting = |i: usize| (i / 4096).is_multiple_of(2);
    let cfg = AdamConfig {
        lr: 2.5e-4,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.0,
    };
    let setup = || {
        let mut adam = Adam::new(cfg, &[n]);
        for (i, (m, v)) in adam.m[0].iter_mut().zip(adam.v[0].iter_mut()).enumerate() {
            *m = if resting(i) { f32::from_bits(4) } else { 1e-3 };
            *v = 1e-8;
        }
        adam.step = 5_000;
        let p = inputs(n, 8);
        (adam, p)
    };
    let g: Vec<f32> = inputs(n, 9)
        .into_iter()
        .enumerate()
        .map(|(i, x)| if resting(i) { 0.0 } else { 1e-3 * x })
        .collect();
    let (mut a0, mut p0) = setup();
    let (mut a1, mut p1) = setup();
    let (mut t0, mut t1) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        for (adam, p, t, plain) in [
            (&mut a0, &mut p0, &mut t0, true),
            (&mut a1, &mut p1, &mut t1, false),
        ] {
            let s = Instant::now();
            adam.begin_step();
            let path = if plain {
                nav_cnn::AdamPath::Plain
            } else {
                nav_cnn::AdamPath::Resting
            };
            adam.update_path_with(isa, path, 0, p, &g);
            t.push(s.elapsed().as_secs_f64() * 1e3);
        }
    }
    anyhow::ensure!(
        p0.iter().zip(&p1).all(|(a, b)| a.to_bits() == b.to_bits()),
        "Adam's plain f32 loop and its update at {} gave different parameters",
        isa.name()
    );
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    Ok((median(t0), median(t1)))
}
