//! `nav compare`: the paper's Table 1, every method on the warehouse test layouts.

use super::*;

pub(super) fn compare(ctx: &Ctx) -> Result<String> {
    let n = ctx.cfg.experiment.episodes;
    let seeds = test_seeds("warehouse", n)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "warehouse", "test", seeds.clone(), &ctx.commit),
    )?;
    let vs = vec![standard(&ctx.cfg)?, proposed(&ctx.cfg)];
    let dirs = ensure_all(&vs, &ctx.runs)?;
    let c = ctx.cfg.experiment.chunk;
    let methods = [
        Row::baseline("A*", Method::Astar),
        Row::baseline("DWA", Method::Dwa),
        Row {
            label: "Standard DQN",
            method: Method::Dqn,
            policy: Some(dirs[0].join("best.safetensors")),
            proposed: false,
        },
        Row {
            label: "CNN-DQN (proposed)",
            method: Method::Dqn,
            policy: Some(dirs[1].join("best.safetensors")),
            proposed: true,
        },
    ];
    let proposed_label = methods
        .iter()
        .find(|m| m.proposed)
        .map(|m| m.label)
        .ok_or_else(|| ExpError::Unsupported {
            experiment: "compare",
            reason: "no proposed method in the table".into(),
        })?;
    let mut units = Vec::new();
    for m in &methods {
        units.extend(chunked(
            m.label,
            "warehouse",
            m.method,
            m.policy.clone(),
            &ctx.cfg,
            "warehouse",
            &seeds,
            c,
        ));
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Compare,
        "Every method on the same warehouse test layouts (same seeds: the same layouts, starts, goals and initial obstacle states; the obstacle mode below says whether their later motion is shared). p: per-episode success against the proposed method, paired t-test (the paper's) and exact McNemar test with Holm's correction over the three comparisons. PL first: the first decision of an episode, with A*'s global plan and the guidance field.",
    );
    t.push_str("| Method | SR (%) | APL (m) | CR (%) | PL (ms) | PL p99 (ms) | PL first (ms) | SPL | MAVV ((rad/s)²) | SR − proposed (pp) | p (SR, t) | only this / only proposed | p (SR, McNemar) | Holm |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let (prop, _) = rows(&res, proposed_label, "warehouse");
    let ok = |e: &&EpisodeMetrics| e.outcome == nav_sim::Event::Success;
    let prop_ok: Vec<bool> = prop.iter().map(ok).collect();
    let prop_sr: Vec<f64> = prop_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
    // Per method: summary, paired t p, McNemar (only this, only proposed, p).
    let mut per = Vec::new();
    for Row { label, .. } in &methods {
        let (eps, s) = summary_of(&res, label, "warehouse");
        let sr_ok: Vec<bool> = eps.iter().map(ok).collect();
        let sr: Vec<f64> = sr_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
        let paired = *label != proposed_label && sr.len() == prop_sr.len();
        let (p, mc) = if paired {
            (
                paired_t_test(&prop_sr, &sr),
                Some(mcnemar_exact(&sr_ok, &prop_ok)),
            )
        } else {
            (f64::NAN, None)
        };
        per.push((label, s, p, mc));
    }
    let adjusted = holm(
        &per.iter()
            .map(|(_, _, _, mc)| mc.map_or(f64::NAN, |m| m.2))
            .collect::<Vec<_>>(),
    );
    let mut json = serde_json::Map::new();
    for ((label, s, p, mc), holm_p) in per.iter().zip(adjusted) {
        // The sign says which way a significant difference goes.
        let diff = if mc.is_some() {
            format!("{:+.1}", 100.0 * (s.sr.mean - summarize_sr(&prop_sr)))
        } else {
            "–".into()
        };
        let discordant = mc.map_or("–".to_string(), |(a, b, _)| format!("{a} / {b}"));
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {diff} | {} | {discordant} | {} | {} |",
            pct(s.sr),
            s.apl,
            pct(s.cr),
            s.pl_ms,
            s.pl_p99_ms,
            s.pl_first_ms,
            s.spl,
            s.mavv,
            pval(*p),
            pval(mc.map_or(f64::NAN, |m| m.2)),
            pval(holm_p)
        );
        json.insert(
            label.to_string(),
            serde_json::json!({
                "summary": s,
                "p_sr_vs_proposed": p,
                "mcnemar_vs_proposed": mc.map(|(a, b, p)| serde_json::json!({"only_this": a, "only_proposed": b, "p": p})),
                "mcnemar_holm_p": holm_p,
            }),
        );
    }
    t.push_str(&format!("\n{PAPER_TABLE1}\n"));
    t.push_str(&incomplete(res.len(), units.len()));
    finish(
        ctx,
        Experiment::Compare,
        &t,
        &serde_json::Value::Object(json),
    )
}

/// One method of Table 1: its label in the table, how it acts, the trained policy it loads,
/// and whether it is the proposed method every other row is tested against.
struct Row {
    label: &'static str,
    method: Method,
    policy: Option<PathBuf>,
    proposed: bool,
}

impl Row {
    fn baseline(label: &'static str, method: Method) -> Self {
        Row {
            label,
            method,
            policy: None,
            proposed: false,
        }
    }
}
