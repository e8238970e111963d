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
    let bins = 12usize;
    let width = 3.0 / bins as f64;
    // Per unit of seeds: (bin -> activations) for each branch.
    let spec = crate::runner::load_family("warehouse")?;
    use rayon::prelude::*;
    let per: Vec<Result<Vec<[Vec<f64>; 2]>>> = seeds
        .par_chunks(ctx.cfg.experiment.chunk)
        .map(|chunk| {
            let mut env = NavEnv::new(
                ctx.cfg.sim.clone(),
                spec.clone(),
                ctx.cfg.lidar,
                ctx.cfg.local_map.clone(),
            )?;
            let mut pol = nav_dqn::GreedyPolicy::new(ck.network.clone(), "dqn");
            let mut acc: Vec<[Vec<f64>; 2]> = (0..bins).map(|_| [Vec::new(), Vec::new()]).collect();
            for &s in chunk {
                env.reset(s)?;
                pol.reset(&env)?;
                let mut d = env.world().map_or(0.0, |w| w.clearance());
                loop {
                    let a = pol.act(&env);
                    let net = pol.network();
                    let mean = |b: usize| {
                        let x = net.branch_output(0, b, 0);
                        x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len().max(1) as f64
                    };
                    let k = (d / width).floor();
                    if k >= 0.0 && (k as usize) < bins {
                        acc[k as usize][0].push(mean(0));
                        acc[k as usize][1].push(mean(1));
                    }
                    let st = env.step(a);
                    d = st.info.d_obs;
                    if st.info.event.is_some() {
                        break;
                    }
                }
            }
            Ok(acc)
        })
        .collect();
    let mut acc: Vec<[Vec<f64>; 2]> = (0..bins).map(|_| [Vec::new(), Vec::new()]).collect();
    for p in per {
        for (a, b) in acc.iter_mut().zip(p?) {
            a[0].extend(b[0].iter());
            a[1].extend(b[1].iter());
        }
    }
    let mut t = header(
        ctx,
        Experiment::Interpret,
        "Mean activation (after ReLU) of the first layer's 3x3 and 5x5 branches per control step, binned by the robot's clearance d_obs, greedy CNN-DQN on the warehouse test layouts. Here the CIs are over control steps, which are correlated within an episode: read them as lower bounds of the uncertainty.",
    );
    t.push_str("| d_obs (m) | steps | 3x3 branch | 5x5 branch |\n|---|---|---|---|\n");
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
    for (k, a) in acc.iter().enumerate() {
        let (e3, e5) = (estimate(&a[0]), estimate(&a[1]));
        let lo = k as f64 * width;
        let _ = writeln!(
            t,
            "| {lo:.2}-{:.2} | {} | {:.4} | {:.4} |",
            lo + width,
            a[0].len(),
            e3,
            e5
        );
        if a[0].len() >= 2 {
            let x = lo + width / 2.0;
            series[0].points.push((x, e3.mean));
            series[0].band.push(e3.ci95);
            series[1].points.push((x, e5.mean));
            series[1].band.push(e5.ci95);
        }
    }
    t.push_str("\nThe paper (Figure 3): the 3x3 branch responds most near obstacles (fine boundaries), the 5x5 branch more evenly with distance (context).\n\n![interpret](interpret.svg)\n");
    line_chart_svg(
        &ctx.out.join("interpret.svg"),
        "Branch activation vs clearance",
        "d_obs (m)",
        "mean activation",
        &series,
    )?;
    finish(
        ctx,
        Experiment::Interpret,
        &t,
        &serde_json::json!({"bins": bins}),
    )
}
