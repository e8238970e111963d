//! `nav convergence`: the paper's Figure 2, learning curves over seeds.

use super::*;

/// One training episode of a run's `metrics.csv`: its return under the reference reward and
/// whether it succeeded.
struct Logged {
    reference: f64,
    success: bool,
}

/// A run's training episodes with each return recomputed under `reward`'s composite weights
/// from the logged terms (`r_dist`, `r_col`, `r_smooth`, `r_terminal`, and the length for the
/// time cost): both methods of Figure 2 on one scale, whatever reward each trained on.
fn logged(dir: &Path, reward: &nav_sim::RewardConfig) -> Result<Vec<Logged>> {
    let f = dir.join("metrics.csv");
    let text = std::fs::read_to_string(&f).map_err(io(&f))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .ok_or_else(|| ExpError::Format {
                path: f.clone(),
                reason: format!("no `{name}` column"),
            })
    };
    let (c_len, c_out) = (col("length")?, col("outcome")?);
    let (c_d, c_c, c_s, c_t) = (
        col("r_dist")?,
        col("r_col")?,
        col("r_smooth")?,
        col("r_terminal")?,
    );
    let mut out = Vec::new();
    let mut any_smooth = false;
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        let num = |k: usize| -> Result<f64> {
            cells
                .get(k)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| ExpError::Format {
                    path: f.clone(),
                    reason: format!("bad row `{l}`"),
                })
        };
        let (d, c, sm, t, len) = (num(c_d)?, num(c_c)?, num(c_s)?, num(c_t)?, num(c_len)?);
        any_smooth |= sm != 0.0;
        out.push(Logged {
            reference: reward.lambda_dist * d
                + reward.lambda_col * c
                + reward.lambda_smooth * sm
                + t
                - reward.time_cost * len,
            success: cells.get(c_out) == Some(&"success"),
        });
    }
    if !out.is_empty() && !any_smooth {
        return Err(ExpError::Format {
            path: f,
            reason: "every R_smooth is 0: the log predates the measuring of every reward term in every mode (2026-12-15); delete the run folder to retrain it".into(),
        });
    }
    Ok(out)
}

/// Per seed, one value per training episode.
type PerSeed = Vec<Vec<f64>>;

/// Mean and 95% CI across seeds per episode, smoothed over `w` episodes: a figure's series.
fn curve(label: &str, runs: &[Vec<f64>], w: usize, color: usize) -> Series {
    let len = runs.iter().map(Vec::len).min().unwrap_or(0);
    let (mut ys, mut band) = (Vec::new(), Vec::new());
    for e in 0..len {
        let est = estimate(&runs.iter().map(|r| r[e]).collect::<Vec<_>>());
        ys.push(est.mean);
        band.push(est.ci95);
    }
    let ma = crate::plot::moving_average(&ys, w);
    Series {
        label: label.into(),
        points: ma
            .iter()
            .enumerate()
            .map(|(e, m)| ((e + 1) as f64, *m))
            .collect(),
        band: crate::plot::moving_average(&band, w),
        color,
        faint: false,
    }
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
    let dirs = match &ctx.logs {
        Some(logs) => crate::runner::logs_or_train(&vs, &ctx.runs, logs)?,
        None => ensure_all(&vs, &ctx.runs)?,
    };
    let reward = &ctx.cfg.sim.reward;
    // Per method: per seed, the reference returns and the success indicators.
    let mut runs: Vec<(String, PerSeed, PerSeed)> = vec![
        ("Standard DQN".into(), vec![], vec![]),
        ("CNN-DQN".into(), vec![], vec![]),
    ];
    for (i, d) in dirs.iter().enumerate() {
        let eps = logged(d, reward)?;
        runs[i % 2]
            .1
            .push(eps.iter().map(|e| e.reference).collect());
        runs[i % 2]
            .2
            .push(eps.iter().map(|e| f64::from(u8::from(e.success))).collect());
    }
    let episodes = ctx.cfg.train.episodes as usize;
    let steady = (episodes / 6).clamp(1, 200);
    let w = (episodes / 60).clamp(1, 20);
    let reference = format!(
        "{} R_dist + {} R_col + {} R_smooth + success bonus{}",
        reward.lambda_dist,
        reward.lambda_col,
        reward.lambda_smooth,
        if reward.time_cost > 0.0 {
            " − time cost"
        } else {
            ""
        }
    );
    let mut t = header(
        ctx,
        Experiment::Convergence,
        &format!(
            "Training episodes of both methods, {seeds} seeds each, every return recomputed under one reference reward, the proposed method's composite one ({reference}), from the reward terms each run logs (the standard DQN trains on the plain reward; its own returns are on another scale). Band: 95% CI across seeds; curves smoothed over {w} episodes. Steady state: the mean of the last {steady} episodes of each seed; the KS test compares those per-seed values (one per seed, not the correlated episodes pooled)."
        ),
    );
    t.push_str("| Method | seeds | steady reference return (mean ± CI over seeds) | steady training success (%) | final 10 episodes, reference return |\n|---|---|---|---|---|\n");
    let mut per_seed = Vec::new();
    let (mut ret_series, mut sr_series) = (Vec::new(), Vec::new());
    for (k, (label, rets, succ)) in runs.iter().enumerate() {
        let tail = |r: &Vec<f64>, n: usize| {
            let v = &r[r.len().saturating_sub(n)..];
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let steady_ret: Vec<f64> = rets.iter().map(|r| tail(r, steady)).collect();
        let steady_sr: Vec<f64> = succ.iter().map(|r| 100.0 * tail(r, steady)).collect();
        let last10: Vec<f64> = rets.iter().map(|r| tail(r, 10)).collect();
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {:.1} | {:.2} |",
            rets.len(),
            estimate(&steady_ret),
            estimate(&steady_sr),
            estimate(&last10)
        );
        ret_series.push(curve(label, rets, w, k));
        sr_series.push(curve(
            label,
            &succ
                .iter()
                .map(|r| r.iter().map(|x| 100.0 * x).collect())
                .collect::<Vec<_>>(),
            w,
            k,
        ));
        per_seed.push((steady_ret, steady_sr));
    }
    let (d, p) = ks_two_sample(&per_seed[1].0, &per_seed[0].0);
    let (d_sr, p_sr) = ks_two_sample(&per_seed[1].1, &per_seed[0].1);
    let _ = writeln!(
        t,
        "\nKS test on the per-seed steady values, CNN-DQN vs standard DQN ({seeds} vs {seeds}; exact p, the smallest {seeds} seeds each can give is {}): reference return D = {d:.3}, p = {}; training success D = {d_sr:.3}, p = {}.",
        pval(ks_exact_p(seeds, seeds, 1.0).unwrap_or(f64::NAN)),
        pval(p),
        pval(p_sr)
    );
    let _ = write!(
        t,
        "\n{PAPER_FIGURE2}\n\n![convergence](convergence.svg)\n\n![training success](success.svg)\n"
    );
    line_chart_svg(
        &ctx.out.join("convergence.svg"),
        &format!("Return under the reference reward ({reference}), mean and 95% CI over seeds"),
        "episode",
        "reference return",
        &ret_series,
    )?;
    line_chart_svg(
        &ctx.out.join("success.svg"),
        "Training success rate (%), mean and 95% CI over seeds",
        "episode",
        "success (%)",
        &sr_series,
    )?;
    let json = serde_json::json!({
        "reference_reward": reference,
        "ks_d": d, "ks_p": p, "ks_success_d": d_sr, "ks_success_p": p_sr,
        "seeds": seeds, "episodes": episodes,
        "steady_reference_return": {"standard": per_seed[0].0, "proposed": per_seed[1].0},
        "steady_success_pct": {"standard": per_seed[0].1, "proposed": per_seed[1].1},
    });
    finish(ctx, Experiment::Convergence, &t, &json)
}
