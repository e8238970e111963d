//! `nav convergence`: the paper's Figure 2, learning curves over seeds.

use super::*;

pub(super) fn returns(dir: &Path) -> Result<Vec<f64>> {
    let f = dir.join("metrics.csv");
    let text = std::fs::read_to_string(&f).map_err(io(&f))?;
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(2)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| ExpError::Format {
                    path: f.clone(),
                    reason: format!("bad row `{l}`"),
                })
        })
        .collect()
}

pub(super) fn convergence(ctx: &Ctx) -> Result<String> {
    let seeds = ctx.cfg.experiment.convergence_seeds;
    let mut vs = Vec::new();
    for k in 0..seeds {
        let mut c = ctx.cfg.clone();
        c.seed = ctx.cfg.seed + k as u64;
        let mut s = standard(&c)?;
        s.name = format!("{}-seed{}", s.name, c.seed);
        let mut p = proposed(&c);
        p.name = format!("{}-seed{}", p.name, c.seed);
        vs.push(s);
        vs.push(p);
    }
    write_protocol(
        ctx,
        &Protocol::new(
            &ctx.cfg,
            &ctx.cfg.train.scenarios,
            "train",
            (0..seeds as u64).map(|k| ctx.cfg.seed + k).collect(),
            &ctx.commit,
        ),
    )?;
    let dirs = ensure_all(&vs, &ctx.runs)?;
    let mut curves: Vec<(String, Vec<Vec<f64>>)> =
        vec![("Standard DQN".into(), vec![]), ("CNN-DQN".into(), vec![])];
    for (i, d) in dirs.iter().enumerate() {
        curves[i % 2].1.push(returns(d)?);
    }
    let episodes = ctx.cfg.train.episodes as usize;
    let steady = (episodes / 6).clamp(1, 200);
    let mut series = Vec::new();
    let mut t = header(
        ctx,
        Experiment::Convergence,
        &format!(
            "Episodic return over {episodes} training episodes, {seeds} seeds per method; band: 95% CI across seeds. KS: two-sample Kolmogorov-Smirnov test on the returns of the last {steady} episodes, pooled over seeds."
        ),
    );
    t.push_str(
        "| Method | seeds | mean return, last episodes | final 10 episodes |\n|---|---|---|---|\n",
    );
    let mut tails = Vec::new();
    for (k, (label, runs)) in curves.iter().enumerate() {
        let len = runs.iter().map(Vec::len).min().unwrap_or(0);
        let mut pts = Vec::new();
        let mut band = Vec::new();
        for e in 0..len {
            let xs: Vec<f64> = runs.iter().map(|r| r[e]).collect();
            let est = estimate(&xs);
            pts.push(((e + 1) as f64, est.mean));
            band.push(est.ci95);
        }
        // Smooth over 10 episodes for the figure (the band likewise).
        let w = (len / 60).clamp(1, 20);
        let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        let ma = crate::plot::moving_average(&ys, w);
        let mb = crate::plot::moving_average(&band, w);
        series.push(Series {
            label: label.clone(),
            points: pts.iter().zip(&ma).map(|(p, m)| (p.0, *m)).collect(),
            band: mb,
            color: k,
            faint: false,
        });
        let tail: Vec<f64> = runs
            .iter()
            .flat_map(|r| r[len.saturating_sub(steady)..len].to_vec())
            .collect();
        let last10: Vec<f64> = runs
            .iter()
            .flat_map(|r| r[len.saturating_sub(10)..len].to_vec())
            .collect();
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {:.2} |",
            runs.len(),
            estimate(&tail),
            estimate(&last10)
        );
        tails.push(tail);
    }
    let (d, p) = ks_two_sample(&tails[1], &tails[0]);
    let _ = writeln!(
        t,
        "\nKS test, CNN-DQN vs standard DQN steady-state returns: D = {d:.3}, p = {}.",
        pval(p)
    );
    t.push_str("\nThe paper: CNN-DQN plateaus near episode 800 with a dip around 300; the standard DQN fluctuates; KS p < 0.01.\n\n![convergence](convergence.svg)\n");
    line_chart_svg(
        &ctx.out.join("convergence.svg"),
        "Episodic return (mean, 95% CI over seeds)",
        "episode",
        "return",
        &series,
    )?;
    let json = serde_json::json!({"ks_d": d, "ks_p": p, "seeds": seeds, "episodes": episodes});
    finish(ctx, Experiment::Convergence, &t, &json)
}
