//! `nav interpret`: the paper's Figure 3, branch activations against obstacle distance.

use super::*;

pub(super) fn interpret(ctx: &Ctx) -> Result<String> {
    let n = ctx.cfg.experiment.episodes;
    let seeds = test_seeds("warehouse", n)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "warehouse", "test", seeds.clone(), &ctx.commit),
    )?;
    if !matches!(
        ctx.cfg.model.layers.first(),
        Some(LayerSpec::MultiScale { .. })
    ) {
        return Err(ExpError::Unsupported {
            experiment: "interpret",
            reason: "needs a model whose first layer is multi_scale".into(),
        });
    }
    let dirs = ensure_all(&[proposed(&ctx.cfg)], &ctx.runs)?;
    let ck = nav_cnn::checkpoint::load(&dirs[0].join("best.safetensors"))?;
    // 0.1 m bins over 0-3 m, so the paper's thresholds (0.5, 0.6, 1.0, 1.5 m) are bin edges.
    let bins = 30usize;
    let width = 0.1;
    let spec = crate::runner::load_family("warehouse")?;
    use rayon::prelude::*;
    // Per unit of seeds, per bin: each visiting episode's mean activation of each branch, and
    // the control steps seen.
    type Bins = Vec<([Vec<f64>; 2], usize)>;
    let empty = || -> Bins { (0..bins).map(|_| ([Vec::new(), Vec::new()], 0)).collect() };
    let per: Vec<Result<Bins>> = seeds
        .par_chunks(ctx.cfg.experiment.chunk)
        .map(|chunk| {
            let mut env = NavEnv::new(
                ctx.cfg.sim.clone(),
                spec.clone(),
                ctx.cfg.lidar,
                ctx.cfg.local_map.clone(),
            )?;
            let mut pol = nav_agents::GreedyPolicy::new(ck.network.clone(), "dqn");
            let mut acc = empty();
            for &s in chunk {
                env.reset(s)?;
                pol.reset(&env)?;
                let mut d = env.world().map_or(0.0, |w| w.clearance());
                // This episode's sums per bin: (3x3, 5x5, steps).
                let mut ep = vec![(0.0f64, 0.0f64, 0usize); bins];
                loop {
                    let a = pol.act(&env);
                    let net = pol.network();
                    let mean = |b: usize| {
                        let x = net.branch_output(0, b, 0);
                        x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len().max(1) as f64
                    };
                    let k = (d / width).floor();
                    if k >= 0.0 && (k as usize) < bins {
                        let e = &mut ep[k as usize];
                        e.0 += mean(0);
                        e.1 += mean(1);
                        e.2 += 1;
                    }
                    let st = env.step(a);
                    d = st.info.d_obs;
                    if st.info.event.is_some() {
                        break;
                    }
                }
                for (slot, (s3, s5, n)) in acc.iter_mut().zip(ep) {
                    if n > 0 {
                        slot.0[0].push(s3 / n as f64);
                        slot.0[1].push(s5 / n as f64);
                        slot.1 += n;
                    }
                }
            }
            Ok(acc)
        })
        .collect();
    let mut acc = empty();
    for p in per {
        for (a, b) in acc.iter_mut().zip(p?) {
            a.0[0].extend(b.0[0].iter());
            a.0[1].extend(b.0[1].iter());
            a.1 += b.1;
        }
    }
    let mut t = header(
        ctx,
        Experiment::Interpret,
        "Mean activation (after ReLU) of the first layer's 3x3 and 5x5 branches, binned by the robot's clearance d_obs (0.1 m bins), greedy CNN-DQN on the warehouse test layouts. Each episode that reaches a bin contributes one value, its mean over its control steps there; the CIs are over those episodes (steps within an episode are correlated, episodes are not).",
    );
    t.push_str(
        "| d_obs (m) | episodes | steps | 3x3 branch | 5x5 branch |\n|---|---|---|---|---|\n",
    );
    let mut series = vec![
        Series {
            label: "3x3 branch".into(),
            points: vec![],
            band: vec![],
            color: 0,
            faint: false,
        },
        Series {
            label: "5x5 branch".into(),
            points: vec![],
            band: vec![],
            color: 1,
            faint: false,
        },
    ];
    let est: Vec<[Estimate; 2]> = acc
        .iter()
        .map(|a| [estimate(&a.0[0]), estimate(&a.0[1])])
        .collect();
    for (k, a) in acc.iter().enumerate() {
        let lo = k as f64 * width;
        let _ = writeln!(
            t,
            "| {lo:.1}-{:.1} | {} | {} | {:.4} | {:.4} |",
            lo + width,
            a.0[0].len(),
            a.1,
            est[k][0],
            est[k][1]
        );
        if a.0[0].len() >= 2 {
            let x = lo + width / 2.0;
            for b in 0..2 {
                series[b].points.push((x, est[k][b].mean));
                series[b].band.push(est[k][b].ci95);
            }
        }
    }
    let claims = figure3_claims(&acc, &est, width);
    t.push_str("\nThe paper's Figure 3, statement by statement (paper section 4.5), as tested here:\n\n| statement | test | measured | holds |\n|---|---|---|---|\n");
    for c in &claims {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} |",
            c.statement,
            c.test,
            c.measured,
            if c.holds { "yes" } else { "no" }
        );
    }
    t.push_str("\n![interpret](interpret.svg)\n");
    line_chart_svg(
        &ctx.out.join("interpret.svg"),
        "Branch activation vs clearance",
        "d_obs (m)",
        "mean activation",
        &series,
    )?;
    let json = serde_json::json!({
        "bin_width_m": width,
        "claims": claims.iter().map(|c| serde_json::json!({"statement": c.statement, "test": c.test, "measured": c.measured, "holds": c.holds})).collect::<Vec<_>>(),
    });
    finish(ctx, Experiment::Interpret, &t, &json)
}

/// One statement of the paper about Figure 3, its operational test, and the verdict.
struct Claim {
    statement: &'static str,
    test: String,
    measured: String,
    holds: bool,
}

/// Episode-weighted mean of branch `b` over the bins `[lo, hi)` metres (each visiting
/// episode's bin mean counts once), with the number of values.
fn pooled(acc: &[([Vec<f64>; 2], usize)], b: usize, lo: f64, hi: f64, width: f64) -> (f64, usize) {
    let mut v = Vec::new();
    for (k, a) in acc.iter().enumerate() {
        let x = (k as f64 + 0.5) * width;
        if x >= lo && x < hi {
            v.extend(a.0[b].iter());
        }
    }
    (v.iter().sum::<f64>() / v.len().max(1) as f64, v.len())
}

/// The three statements of the paper's section 4.5 on Figure 3, each tested on the binned
/// activations: the 3x3 peak in 0.6-1.0 m; a 5x5 plateau beyond 1.5 m; both near zero below
/// 0.5 m.
fn figure3_claims(acc: &[([Vec<f64>; 2], usize)], est: &[[Estimate; 2]], width: f64) -> Vec<Claim> {
    let with_data =
        |b: usize| -> Vec<usize> { (0..acc.len()).filter(|&k| acc[k].0[b].len() >= 2).collect() };
    let peak = |b: usize| {
        with_data(b)
            .into_iter()
            .max_by(|&i, &j| est[i][b].mean.total_cmp(&est[j][b].mean))
    };
    let Figure3Distances {
        peak: (lo, hi),
        plateau,
        cold,
    } = PAPER_FIGURE3_M;
    let mut out = Vec::new();
    // 1. The 3x3 peak.
    let p3 = peak(0);
    let peak_at = p3.map(|k| k as f64 * width);
    out.push(Claim {
        statement: PAPER_FIGURE3[0],
        test: format!("the 3x3 curve's highest bin (≥ 2 episodes) lies in {lo:.1}-{hi:.1} m"),
        measured: p3.map_or("no data".into(), |k| {
            format!(
                "peak {:.4} ± {:.4} at {:.1}-{:.1} m",
                est[k][0].mean,
                est[k][0].ci95,
                k as f64 * width,
                (k + 1) as f64 * width
            )
        }),
        holds: peak_at.is_some_and(|x| (lo - 1e-9..hi - 1e-9).contains(&x)),
    });
    // 2. The 5x5 plateau.
    let beyond: Vec<usize> = with_data(1)
        .into_iter()
        .filter(|&k| k as f64 * width >= plateau - 1e-9)
        .collect();
    let (far, n_far) = pooled(acc, 1, plateau, f64::INFINITY, width);
    let (mid, n_mid) = pooled(acc, 1, cold, plateau, width);
    let spread = beyond
        .iter()
        .map(|&k| ((est[k][1].mean - far) / far.abs().max(1e-12)).abs())
        .fold(0.0f64, f64::max);
    out.push(Claim {
        statement: PAPER_FIGURE3[1],
        test: format!(
            "the 5x5 mean beyond {plateau:.1} m exceeds its mean at {cold:.1}-{plateau:.1} m, and every bin beyond {plateau:.1} m is within 10 % of it"
        ),
        measured: format!(
            "beyond {plateau:.1} m {far:.4} ({n_far} values, bins within {:.0} %), {cold:.1}-{plateau:.1} m {mid:.4} ({n_mid})",
            100.0 * spread
        ),
        holds: n_far > 0 && n_mid > 0 && far > mid && spread <= 0.10,
    });
    // 3. The cold zone.
    let (near3, n3) = pooled(acc, 0, 0.0, cold, width);
    let (near5, _) = pooled(acc, 1, 0.0, cold, width);
    let top = |b: usize| peak(b).map_or(0.0, |k| est[k][b].mean);
    let (r3, r5) = (near3 / top(0).max(1e-12), near5 / top(1).max(1e-12));
    out.push(Claim {
        statement: PAPER_FIGURE3[2],
        test: format!("below {cold:.1} m each branch's mean is at most 10 % of its peak"),
        measured: if n3 == 0 {
            format!("no episode came within {cold:.1} m")
        } else {
            format!(
                "3x3 {near3:.4} ({:.0} % of its peak), 5x5 {near5:.4} ({:.0} %), {n3} values",
                100.0 * r3,
                100.0 * r5
            )
        },
        holds: n3 > 0 && r3 <= 0.10 && r5 <= 0.10,
    });
    out
}
