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
