//! `nav generalize`: the paper's Table 3, the warehouse policy zero-shot on other families and maps.

use super::*;

pub(super) fn generalize(ctx: &Ctx, maps: Option<&Path>) -> Result<String> {
    let n = ctx.cfg.experiment.episodes;
    let mut envs: Vec<(String, String)> = vec![
        ("Static office".into(), "office".into()),
        ("Dynamic factory".into(), "factory".into()),
        ("Crowded mall".into(), "mall".into()),
    ];
    if let Some(dir) = maps {
        for (name, f) in map_files(dir)? {
            envs.push((format!("map {name}"), f.display().to_string()));
        }
    }
    let mut all_seeds = Vec::new();
    let mut groups = Vec::new();
    let mut skipped = Vec::new();
    for (label, fam) in &envs {
        // A map too small or too cluttered for the family's task (start and goal 8-14 m
        // apart, reachable) cannot host the protocol: it is listed, not silently dropped.
        let usable = test_seeds(fam, n).and_then(|s| {
            let spec = crate::runner::load_family(fam)?;
            for &seed in s.iter().take(3) {
                nav_sim::Scenario::generate(&spec, seed, ctx.cfg.sim.robot.radius)?;
            }
            Ok(s)
        });
        match usable {
            Ok(s) => {
                all_seeds.extend(s.iter().copied());
                groups.push((label.clone(), fam.clone(), s));
            }
            Err(e) => {
                tracing::warn!("{label}: skipped ({e})");
                skipped.push(format!("{label}: {}", nav_core::error_chain(&e)));
            }
        }
    }
    let fams: Vec<&str> = groups.iter().map(|g| g.1.as_str()).collect();
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, &fams.join(","), "test", all_seeds, &ctx.commit),
    )?;
    let policy = proposed_policy(ctx)?;
    let learned = Learned::of(ctx)?;
    let mut units = Vec::new();
    let mut unshielded = ctx.cfg.clone();
    unshielded.sim.shield.horizon = 0.0;
    // The baselines on the same layouts and seeds, so every row compares like with like.
    let methods = [
        ("CNN-DQN", Method::Dqn),
        ("CNN-DQN (no shield)", Method::Dqn),
        ("A*", Method::Astar),
        ("DWA", Method::Dwa),
        ("Stand", Method::Stand),
    ];
    for (label, fam, seeds) in &groups {
        for (name, m) in methods {
            units.extend(chunked(
                name,
                label,
                m,
                (m == Method::Dqn).then(|| policy.clone()),
                if name.ends_with("(no shield)") {
                    &unshielded
                } else {
                    &ctx.cfg
                },
                fam,
                seeds,
                ctx.cfg.experiment.chunk,
            ));
        }
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Generalize,
        &format!(
            "The warehouse-trained {}, zero-shot, on other layout families, beside A* and DWA on the same layouts and seeds.",
            learned.name()
        ),
    );
    let _ = write!(t, "| Environment | {} SR (%) |", learned.name());
    t.push_str(" APL (m) | CR (%) | CR at fault (%) | SPL | no shield: SR (%) | no shield: CR (%) | A* SR (%) | A* CR (%) | DWA SR (%) | DWA CR (%) | Stand CR (%) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut json = serde_json::Map::new();
    let mut map_sr = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for (label, _, _) in &groups {
        let (_, s) = summary_of(&res, "CNN-DQN", label);
        let (_, off) = summary_of(&res, "CNN-DQN (no shield)", label);
        let (_, a) = summary_of(&res, "A*", label);
        let (_, d) = summary_of(&res, "DWA", label);
        let (_, st) = summary_of(&res, "Stand", label);
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {} | {} | {:.3} | {} | {} | {} | {} | {} | {} | {} |",
            pct(s.sr),
            s.apl,
            pct(s.cr),
            pct(s.cr_at_fault),
            s.spl,
            pct(off.sr),
            pct(off.cr),
            pct(a.sr),
            pct(a.cr),
            pct(d.sr),
            pct(d.cr),
            pct(st.cr)
        );
        if label.starts_with("map ") {
            for (k, e) in [s.sr, off.sr, a.sr, d.sr].into_iter().enumerate() {
                map_sr[k].push(e.mean);
            }
        }
        json.insert(label.clone(), serde_json::to_value(&s).unwrap_or_default());
        json.insert(
            format!("{label} / no shield"),
            serde_json::to_value(&off).unwrap_or_default(),
        );
        json.insert(
            format!("{label} / A*"),
            serde_json::to_value(&a).unwrap_or_default(),
        );
        json.insert(
            format!("{label} / DWA"),
            serde_json::to_value(&d).unwrap_or_default(),
        );
        json.insert(
            format!("{label} / Stand"),
            serde_json::to_value(&st).unwrap_or_default(),
        );
    }
    if !map_sr[0].is_empty() {
        let mean = |v: &[f64]| 100.0 * v.iter().sum::<f64>() / v.len() as f64;
        let _ = writeln!(
            t,
            "| mean over the {} maps | {:.1} | | | | | {:.1} | | {:.1} | | {:.1} | | |",
            map_sr[0].len(),
            mean(&map_sr[0]),
            mean(&map_sr[1]),
            mean(&map_sr[2]),
            mean(&map_sr[3])
        );
    }
    t.push_str("\nStand: a robot that never moves, on the same seeds; its CR is how often the moving obstacles alone reach the robot within the time limit.\n");
    if !skipped.is_empty() {
        t.push_str("\nSkipped (no valid task under this protocol):\n\n");
        for k in &skipped {
            let _ = writeln!(t, "- {k}");
        }
    }
    t.push_str(&format!("\n{PAPER_TABLE3}\n"));
    t.push_str(&incomplete(res.len(), units.len()));
    finish(
        ctx,
        Experiment::Generalize,
        &t,
        &serde_json::Value::Object(json),
    )
}

/// ROS map YAML files in `dir` and its immediate subfolders (a folder per map, as
/// `../shared/data/rosmaps` is laid out), named by their folder (or stem at the top level).
pub(super) fn map_files(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let is_yaml = |p: &Path| p.extension().is_some_and(|e| e == "yaml" || e == "yml");
    let mut out = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(&p)
                .map_err(io(&p))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| is_yaml(q))
                .collect();
            inner.sort();
            let folder = p
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            for q in inner {
                out.push((folder.clone(), q));
            }
        } else if is_yaml(&p) {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.push((stem, p));
        }
    }
    if out.is_empty() {
        return Err(ExpError::Empty {
            path: dir.into(),
            what: "no ROS map (.yaml) in it or its subfolders",
        });
    }
    Ok(out)
}
