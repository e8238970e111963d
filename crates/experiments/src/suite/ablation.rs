//! `nav ablation`: the paper's Table 2, the model variants and the departures from the paper.

use super::*;

/// The row every other variant is tested against.
const FULL: &str = "Full framework";

pub(super) fn ablation(ctx: &Ctx) -> Result<String> {
    let n = ctx.cfg.experiment.episodes;
    let seeds = test_seeds("warehouse", n)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "warehouse", "test", seeds.clone(), &ctx.commit),
    )?;
    let mut b = ctx.cfg.clone();
    b.sim.reward.lambda_smooth = 0.0;
    let mut vs = vec![
        with_model(&ctx.cfg, "mlp-dqn", "mlp")?,
        Variant {
            name: "cnn-dqn-nosmooth".into(),
            cfg: b,
        },
        proposed(&ctx.cfg),
        with_model(&ctx.cfg, "cnn3x3-dqn", "single_3x3")?,
        with_model(&ctx.cfg, "cnn5x5-dqn", "single_5x5")?,
    ];
    let mut labels = vec![
        "Model A (MLP, composite reward)",
        "Model B (CNN, no R_smooth)",
        FULL,
        "3x3-only CNN",
        "5x5-only CNN",
    ];
    // One row per departure from the paper the configuration makes (docs/results/
    // docs/results/training.md): the same run without it.
    let g = &ctx.cfg.sim.guidance;
    if g.needs_field() {
        let mut c = ctx.cfg.clone();
        c.sim.guidance.mode = nav_sim::GuidanceMode::None;
        c.sim.guidance.progress = nav_sim::ProgressMeasure::Euclidean;
        vs.push(Variant {
            name: "cnn-dqn-noguidance".into(),
            cfg: c,
        });
        labels.push("No static-map guidance (paper's goal inputs and R_dist)");
    }
    if ctx.cfg.train.random_tasks {
        let mut c = ctx.cfg.clone();
        c.train.random_tasks = false;
        vs.push(Variant {
            name: "cnn-dqn-fixedtasks".into(),
            cfg: c,
        });
        labels.push("One fixed task per training layout");
    }
    let dirs = ensure_all(&vs, &ctx.runs)?;
    let mut units = Vec::new();
    for ((label, d), v) in labels.iter().zip(&dirs).zip(&vs) {
        units.extend(chunked(
            label,
            "warehouse",
            Method::Dqn,
            Some(d.join("best.safetensors")),
            &v.cfg,
            "warehouse",
            &seeds,
            ctx.cfg.experiment.chunk,
        ));
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Ablation,
        "Each variant trained with the same protocol and evaluated on the same warehouse test layouts. p: per-episode success against the full framework on the same layouts, paired t-test (the paper's) and exact McNemar test with Holm's correction over the variants compared.",
    );
    t.push_str("| Model | SR (%) | PL (ms) | MAVV ((rad/s)²) | mean abs(Δω) (rad/s) | CR (%) | CR at fault (%) | SR − full (pp) | p (SR, t) | only this / only full | p (SR, McNemar) | Holm |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let paired = paired_success(&res, &labels, FULL, "warehouse");
    let mut json = serde_json::Map::new();
    for (&label, p) in labels.iter().zip(&paired) {
        let (_, s) = summary_of(&res, label, "warehouse");
        let _ = writeln!(
            t,
            "| {label} | {} | {:.3} | {:.3} | {:.3} | {} | {} |{}",
            pct(s.sr),
            s.pl_ms,
            s.mavv,
            s.mean_abs_domega,
            pct(s.cr),
            pct(s.cr_at_fault),
            p.cells()
        );
        json.insert(
            label.into(),
            serde_json::json!({
                "summary": s,
                "p_sr_vs_full": p.t_p,
                "mcnemar_vs_full": p.mcnemar.map(|(a, b, p)| serde_json::json!({"only_this": a, "only_full": b, "p": p})),
                "mcnemar_holm_p": p.holm_p,
            }),
        );
    }
    t.push_str(&format!("\n{PAPER_TABLE2}\n"));
    t.push_str(&incomplete(res.len(), units.len()));
    finish(
        ctx,
        Experiment::Ablation,
        &t,
        &serde_json::Value::Object(json),
    )
}
