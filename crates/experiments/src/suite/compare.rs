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
    let mut methods = vec![
        Row::baseline("A*", Method::Astar),
        Row::baseline("DWA", Method::Dwa),
        Row {
            label: "Standard DQN",
            method: Method::Dqn,
            policy: Some(dirs[0].join("best.safetensors")),
            proposed: false,
            unshielded: false,
        },
        Row {
            label: "CNN-DQN (proposed)",
            method: Method::Dqn,
            policy: Some(dirs[1].join("best.safetensors")),
            proposed: true,
            unshielded: false,
        },
    ];
    // With the shield on, each learned policy also gets its row without it: the network's
    // own competence beside what the filter adds.
    if ctx.cfg.sim.shield.horizon > 0.0 {
        for (label, k) in [
            ("Standard DQN (no shield)", 0),
            ("CNN-DQN (proposed, no shield)", 1),
        ] {
            methods.push(Row {
                label,
                method: Method::Dqn,
                policy: Some(dirs[k].join("best.safetensors")),
                proposed: false,
                unshielded: true,
            });
        }
    }
    let mut unshielded = ctx.cfg.clone();
    unshielded.sim.shield.horizon = 0.0;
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
            if m.unshielded { &unshielded } else { &ctx.cfg },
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
    t.push_str("| Method | SR (%) | APL (m) | CR (%) | CR at fault (%) | PL (ms) | PL p99 (ms) | PL first (ms) | SPL | MAVV ((rad/s)²) | SR − proposed (pp) | p (SR, t) | only this / only proposed | p (SR, McNemar) | Holm |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let labels: Vec<&str> = methods.iter().map(|m| m.label).collect();
    let paired = paired_success(&res, &labels, proposed_label, "warehouse");
    let mut json = serde_json::Map::new();
    for (label, p) in labels.iter().zip(&paired) {
        let (_, s) = summary_of(&res, label, "warehouse");
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |{}",
            pct(s.sr),
            s.apl,
            pct(s.cr),
            pct(s.cr_at_fault),
            s.pl_ms,
            s.pl_p99_ms,
            s.pl_first_ms,
            s.spl,
            s.mavv,
            p.cells()
        );
        json.insert(
            label.to_string(),
            serde_json::json!({
                "summary": s,
                "p_sr_vs_proposed": p.t_p,
                "mcnemar_vs_proposed": p.mcnemar.map(|(a, b, p)| serde_json::json!({"only_this": a, "only_proposed": b, "p": p})),
                "mcnemar_holm_p": p.holm_p,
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
    /// Evaluated with `sim.shield` off.
    unshielded: bool,
}

impl Row {
    fn baseline(label: &'static str, method: Method) -> Self {
        Row {
            label,
            method,
            policy: None,
            proposed: false,
            unshielded: false,
        }
    }
}
