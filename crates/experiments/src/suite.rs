//! The paper's experiments: `compare` (Table 1), `ablation` (Table 2), `generalize`
//! (Table 3), `convergence` (Figure 2), `interpret` (Figure 3), and the report that lays
//! them out beside the paper's numbers.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nav_cnn::{LayerSpec, ModelConfig};
use nav_sim::{Environment, NavEnv, Policy, RewardMode, Subset};

use crate::config::Config;
use crate::error::{ExpError, Result, io};
use crate::eval::{Method, Protocol, write_atomic};
use crate::metrics::{
    EpisodeMetrics, Estimate, estimate, holm, ks_two_sample, mcnemar_exact, paired_t_test,
    summarize,
};
use crate::plot::{Series, line_chart_svg};
use crate::runner::{Ctx, UnitResult, Variant, chunked, ensure_all, run_units, write_protocol};

/// The experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Experiment {
    /// Table 1: A*, DWA, standard DQN, CNN-DQN on the warehouse test layouts.
    Compare,
    /// Table 2: Model A, Model B, full, 3x3-only, 5x5-only.
    Ablation,
    /// Table 3: the warehouse policy on office, factory, mall (and real maps).
    Generalize,
    /// Figure 2: learning curves of standard DQN and CNN-DQN over seeds, KS test.
    Convergence,
    /// Figure 3: branch activations against obstacle distance.
    Interpret,
    /// Every method on the 300 BARN worlds, for our robot and a Jackal-sized one (issue 17).
    Barn,
}

impl Experiment {
    /// Lower-case name (the subcommand and the default result folder).
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Compare => "compare",
            Experiment::Ablation => "ablation",
            Experiment::Generalize => "generalize",
            Experiment::Convergence => "convergence",
            Experiment::Interpret => "interpret",
            Experiment::Barn => "barn",
        }
    }
}

#[derive(serde::Deserialize)]
struct ModelFile {
    model: ModelConfig,
}

/// A model description shipped in `configs/models/` (`mlp`, `single_3x3`, `single_5x5`).
pub fn shipped_model(name: &str) -> Result<ModelConfig> {
    let text = match name {
        "mlp" => include_str!("../configs/models/mlp.toml"),
        "single_3x3" => include_str!("../configs/models/single_3x3.toml"),
        "single_5x5" => include_str!("../configs/models/single_5x5.toml"),
        other => return Err(ExpError::Input(format!("no shipped model `{other}`"))),
    };
    let f: ModelFile = toml::from_str(text).map_err(|e| ExpError::Format {
        path: format!("configs/models/{name}.toml").into(),
        reason: e.to_string(),
    })?;
    Ok(f.model)
}

/// The paper's Table 1 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE1: &str = "The paper's Table 1 (Gazebo, n = 100): A* SR 78.4 ± 4.1, APL 12.1 ± 0.5, CR 8.2 ± 1.5, PL 45 ± 8 ms; DWA 82.1 ± 3.6 / 14.5 ± 1.2 / 12.4 ± 2.1 / 18 ± 3 ms; Standard DQN 75.6 ± 5.2 / 15.3 ± 1.8 / 18.5 ± 3.4 / 22 ± 4 ms; CNN-DQN 93.8 ± 2.5 / 12.8 ± 0.9 / 4.1 ± 1.2 / 25 ± 3 ms.";

/// The paper's Table 2 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE2: &str = "The paper's Table 2: Model A SR 81.2 ± 3.8, PL 21 ± 3 ms, MAVV 0.85 ± 0.2; Model B 91.5 ± 2.9 / 24 ± 2 / 1.84 ± 0.3; full 93.8 ± 2.5 / 25 ± 3 / 0.62 ± 0.1 (3x3-only and 5x5-only are not in the paper).";

/// The paper's Table 3 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE3: &str = "The paper's Table 3: static office SR 95.2 ± 1.8, APL 14.2 ± 0.6, CR 2.1 ± 0.5; dynamic factory 89.7 ± 3.1 / 15.5 ± 1.1 / 5.4 ± 1.3; crowded mall 84.5 ± 4.2 / 17.8 ± 1.6 / 9.8 ± 2.1.";

/// The proposed method: the configuration as given (multi-scale CNN, composite reward).
pub fn proposed(cfg: &Config) -> Variant {
    Variant {
        name: "cnn-dqn".into(),
        cfg: cfg.clone(),
    }
}

/// The standard DQN of Table 1: MLP on the flattened grid, plain reward.
pub fn standard(cfg: &Config) -> Result<Variant> {
    let mut c = cfg.clone();
    c.model = shipped_model("mlp")?;
    c.sim.reward.mode = RewardMode::Plain;
    Ok(Variant {
        name: "mlp-dqn-plain".into(),
        cfg: c,
    })
}

fn with_model(cfg: &Config, name: &str, model: &str) -> Result<Variant> {
    let mut c = cfg.clone();
    c.model = shipped_model(model)?;
    Ok(Variant {
        name: name.into(),
        cfg: c,
    })
}

pub(crate) fn pct(e: Estimate) -> String {
    format!("{:.1}", e.scaled(100.0))
}

fn pval(p: f64) -> String {
    if p.is_nan() {
        "–".into()
    } else if p < 1e-4 {
        "< 1e-4".into()
    } else {
        format!("{p:.4}")
    }
}

/// Results of one label, in seed order.
fn rows<'a>(
    units: &'a [UnitResult],
    label: &str,
    group: &str,
) -> (Vec<&'a crate::metrics::EpisodeMetrics>, Vec<f64>) {
    let mut eps: Vec<&crate::metrics::EpisodeMetrics> = Vec::new();
    let mut dec = Vec::new();
    let mut us: Vec<&UnitResult> = units
        .iter()
        .filter(|u| u.label == label && u.group == group)
        .collect();
    us.sort_by_key(|u| u.seeds.first().copied().unwrap_or(0));
    for u in us {
        eps.extend(u.episodes.iter());
        dec.extend(u.decision_us.iter().map(|&x| f64::from(x) / 1000.0));
    }
    (eps, dec)
}

fn summarize_sr(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// The episodes of one label (seed order) and their summary.
pub(crate) fn summary_of<'a>(
    units: &'a [UnitResult],
    label: &str,
    group: &str,
) -> (
    Vec<&'a crate::metrics::EpisodeMetrics>,
    crate::metrics::Summary,
) {
    let (eps, dec) = rows(units, label, group);
    let owned: Vec<_> = eps.iter().map(|e| (*e).clone()).collect();
    let s = summarize(&owned, &dec);
    (eps, s)
}

fn test_seeds(family: &str, n: usize) -> Result<Vec<u64>> {
    let spec = crate::runner::load_family(family)?;
    Ok(spec.split.seeds(Subset::Test).take(n).collect())
}

pub(crate) fn finish(
    ctx: &Ctx,
    exp: Experiment,
    table: &str,
    json: &serde_json::Value,
) -> Result<String> {
    write_atomic(&ctx.out.join("table.md"), table.as_bytes())?;
    let info = serde_json::json!({"experiment": exp.name(), "profile": ctx.profile.name(), "commit": ctx.commit});
    write_atomic(
        &ctx.out.join("experiment.json"),
        info.to_string().as_bytes(),
    )?;
    write_atomic(
        &ctx.out.join("results.json"),
        serde_json::to_string_pretty(json)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    Ok(table.to_string())
}

pub(crate) fn header(ctx: &Ctx, exp: Experiment, what: &str) -> String {
    format!(
        "# {} ({})\n\n{what}\n\nProfile `{}`, seed {}, commit `{}`. Mean ± 95% CI (t-interval) over episodes.\n\n",
        exp.name(),
        match exp {
            Experiment::Compare => "paper Table 1",
            Experiment::Ablation => "paper Table 2",
            Experiment::Generalize => "paper Table 3",
            Experiment::Convergence => "paper Figure 2",
            Experiment::Interpret => "paper Figure 3",
            Experiment::Barn => "the BARN benchmark, not in the paper",
        },
        ctx.profile.name(),
        ctx.cfg.seed,
        ctx.commit
    )
}

pub(crate) fn incomplete(done: usize, total: usize) -> String {
    if done < total {
        format!(
            "\n**Incomplete: {done} of {total} units finished** (other shards, or rerun to resume).\n"
        )
    } else {
        String::new()
    }
}

/// Runs (or resumes) an experiment and returns its Markdown table.
pub fn run(ctx: &Ctx, exp: Experiment, maps: Option<&Path>) -> Result<String> {
    std::fs::create_dir_all(&ctx.out).map_err(io(&ctx.out))?;
    match exp {
        Experiment::Compare => compare(ctx),
        Experiment::Ablation => ablation(ctx),
        Experiment::Generalize => generalize(ctx, maps),
        Experiment::Convergence => convergence(ctx),
        Experiment::Interpret => interpret(ctx),
        Experiment::Barn => crate::barn::barn(ctx),
    }
}

fn compare(ctx: &Ctx) -> Result<String> {
    let n = ctx.profile.episodes();
    let seeds = test_seeds("warehouse", n)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "warehouse", "test", seeds.clone(), &ctx.commit),
    )?;
    let vs = vec![standard(&ctx.cfg)?, proposed(&ctx.cfg)];
    let dirs = ensure_all(&vs, &ctx.runs)?;
    let c = ctx.profile.chunk();
    let methods: Vec<(&str, Method, Option<PathBuf>)> = vec![
        ("A*", Method::Astar, None),
        ("DWA", Method::Dwa, None),
        (
            "Standard DQN",
            Method::Dqn,
            Some(dirs[0].join("best.safetensors")),
        ),
        (
            "CNN-DQN (proposed)",
            Method::Dqn,
            Some(dirs[1].join("best.safetensors")),
        ),
    ];
    let mut units = Vec::new();
    for (label, m, p) in &methods {
        units.extend(chunked(
            label,
            "warehouse",
            *m,
            p.clone(),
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
        "Every method on the same warehouse test layouts (same seeds: the same layouts, starts, goals and initial obstacle states; pedestrians and vehicles react to the robot, so their later motion differs between methods). p: per-episode success against the proposed method, paired t-test (the paper's) and exact McNemar test with Holm's correction over the three comparisons. PL first: the first decision of an episode, with A*'s global plan and the guidance field.",
    );
    t.push_str("| Method | SR (%) | APL (m) | CR (%) | PL (ms) | PL p99 (ms) | PL first (ms) | SPL | MAVV ((rad/s)²) | SR − proposed (pp) | p (SR, t) | only this / only proposed | p (SR, McNemar) | Holm |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let (prop, _) = rows(&res, methods[3].0, "warehouse");
    let ok = |e: &&EpisodeMetrics| e.outcome == nav_sim::Event::Success;
    let prop_ok: Vec<bool> = prop.iter().map(ok).collect();
    let prop_sr: Vec<f64> = prop_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
    // Per method: summary, paired t p, McNemar (only this, only proposed, p).
    let mut per = Vec::new();
    for (label, _, _) in &methods {
        let (eps, s) = summary_of(&res, label, "warehouse");
        let sr_ok: Vec<bool> = eps.iter().map(ok).collect();
        let sr: Vec<f64> = sr_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
        let paired = *label != methods[3].0 && sr.len() == prop_sr.len();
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

fn ablation(ctx: &Ctx) -> Result<String> {
    let n = ctx.profile.episodes();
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
        "Full framework",
        "3x3-only CNN",
        "5x5-only CNN",
    ];
    // One row per departure from the paper the configuration makes (docs/results/
    // 2026-12-15-learning.md): the same run without it.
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
            ctx.profile.chunk(),
        ));
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Ablation,
        "Each variant trained with the same protocol and evaluated on the same warehouse test layouts.",
    );
    t.push_str("| Model | SR (%) | PL (ms) | MAVV ((rad/s)²) | mean abs(Δω) (rad/s) | CR (%) |\n|---|---|---|---|---|---|\n");
    let mut json = serde_json::Map::new();
    for &label in &labels {
        let (_, s) = summary_of(&res, label, "warehouse");
        let _ = writeln!(
            t,
            "| {label} | {} | {:.3} | {:.3} | {:.3} | {} |",
            pct(s.sr),
            s.pl_ms,
            s.mavv,
            s.mean_abs_domega,
            pct(s.cr)
        );
        json.insert(label.into(), serde_json::to_value(&s).unwrap_or_default());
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

fn generalize(ctx: &Ctx, maps: Option<&Path>) -> Result<String> {
    let n = ctx.profile.episodes();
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
                skipped.push(format!("{label}: {e}"));
            }
        }
    }
    let fams: Vec<&str> = groups.iter().map(|g| g.1.as_str()).collect();
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, &fams.join(","), "test", all_seeds, &ctx.commit),
    )?;
    let dirs = ensure_all(&[proposed(&ctx.cfg)], &ctx.runs)?;
    let policy = dirs[0].join("best.safetensors");
    let mut units = Vec::new();
    // The baselines on the same layouts and seeds, so every row compares like with like.
    let methods = [
        ("CNN-DQN", Method::Dqn),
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
                &ctx.cfg,
                fam,
                seeds,
                ctx.profile.chunk(),
            ));
        }
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Generalize,
        "The warehouse-trained CNN-DQN, zero-shot, on other layout families, beside A* and DWA on the same layouts and seeds.",
    );
    t.push_str("| Environment | CNN-DQN SR (%) | APL (m) | CR (%) | SPL | A* SR (%) | A* CR (%) | DWA SR (%) | DWA CR (%) | Stand CR (%) |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let mut json = serde_json::Map::new();
    let mut map_sr = [Vec::new(), Vec::new(), Vec::new()];
    for (label, _, _) in &groups {
        let (_, s) = summary_of(&res, "CNN-DQN", label);
        let (_, a) = summary_of(&res, "A*", label);
        let (_, d) = summary_of(&res, "DWA", label);
        let (_, st) = summary_of(&res, "Stand", label);
        let _ = writeln!(
            t,
            "| {label} | {} | {:.2} | {} | {:.3} | {} | {} | {} | {} | {} |",
            pct(s.sr),
            s.apl,
            pct(s.cr),
            s.spl,
            pct(a.sr),
            pct(a.cr),
            pct(d.sr),
            pct(d.cr),
            pct(st.cr)
        );
        if label.starts_with("map ") {
            for (k, e) in [s.sr, a.sr, d.sr].into_iter().enumerate() {
                map_sr[k].push(e.mean);
            }
        }
        json.insert(label.clone(), serde_json::to_value(&s).unwrap_or_default());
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
            "| mean over the {} maps | {:.1} | | | | {:.1} | | {:.1} | | |",
            map_sr[0].len(),
            mean(&map_sr[0]),
            mean(&map_sr[1]),
            mean(&map_sr[2])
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
fn map_files(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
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
        return Err(ExpError::Input(format!(
            "{}: no ROS map (.yaml) in it or its subfolders",
            dir.display()
        )));
    }
    Ok(out)
}

fn returns(dir: &Path) -> Result<Vec<f64>> {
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

fn convergence(ctx: &Ctx) -> Result<String> {
    let seeds = match ctx.profile {
        crate::runner::Profile::Smoke => 2,
        crate::runner::Profile::Quick => 3,
        crate::runner::Profile::Paper => 10,
    };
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

fn interpret(ctx: &Ctx) -> Result<String> {
    let n = ctx.profile.episodes();
    let seeds = test_seeds("warehouse", n)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "warehouse", "test", seeds.clone(), &ctx.commit),
    )?;
    if !matches!(
        ctx.cfg.model.layers.first(),
        Some(LayerSpec::MultiScale { .. })
    ) {
        return Err(ExpError::Input(
            "interpret needs a model whose first layer is multi_scale".into(),
        ));
    }
    let dirs = ensure_all(&[proposed(&ctx.cfg)], &ctx.runs)?;
    let ck = nav_cnn::checkpoint::load(&dirs[0].join("best.safetensors"))?;
    let bins = 12usize;
    let width = 3.0 / bins as f64;
    // Per unit of seeds: (bin -> activations) for each branch.
    let spec = crate::runner::load_family("warehouse")?;
    use rayon::prelude::*;
    let per: Vec<Result<Vec<[Vec<f64>; 2]>>> = seeds
        .par_chunks(ctx.profile.chunk())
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

/// Builds `report.md` and `report.html` in `results` from every experiment's `table.md`
/// (figures embedded in the HTML page).
pub fn report(results: &Path) -> Result<(PathBuf, PathBuf)> {
    let mut md = String::from(
        "# Results\n\nGenerated by `nav report` from the experiment folders below; each table states its profile, seed and commit.\n\n",
    );
    let mut html = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>nav results</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}</style></head><body>\n",
    );
    let mut found = 0;
    for exp in [
        "compare",
        "ablation",
        "generalize",
        "convergence",
        "interpret",
        "barn",
    ] {
        let dir = results.join(exp);
        let Ok(table) = std::fs::read_to_string(dir.join("table.md")) else {
            continue;
        };
        found += 1;
        let _ = writeln!(md, "{}\n", table.replace("](", &format!("]({exp}/")));
        html.push_str(&md_to_html(&table, &dir));
    }
    if found == 0 {
        return Err(ExpError::Input(format!(
            "{}: no experiment results (run e.g. `nav compare` first)",
            results.display()
        )));
    }
    html.push_str("</body></html>\n");
    let (m, h) = (results.join("report.md"), results.join("report.html"));
    write_atomic(&m, md.as_bytes())?;
    write_atomic(&h, html.as_bytes())?;
    Ok((m, h))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A small Markdown-to-HTML pass for our own tables: headings, pipe tables, images (inlined
/// SVG), paragraphs.
fn md_to_html(md: &str, dir: &Path) -> String {
    let mut out = String::new();
    let mut in_table = false;
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            if l.starts_with("|---") {
                continue;
            }
            if !in_table {
                out.push_str("<table>\n");
                in_table = true;
            }
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<td>{}</td>", esc(c));
            }
            out.push_str("</tr>\n");
            continue;
        }
        if in_table {
            out.push_str("</table>\n");
            in_table = false;
        }
        if let Some(h) = l.strip_prefix("# ") {
            let _ = writeln!(out, "<h2>{}</h2>", esc(h));
        } else if let Some(rest) = l.strip_prefix("![") {
            if let Some((_, file)) = rest.split_once("](") {
                let file = file.trim_end_matches(')');
                if let Ok(svg) = std::fs::read_to_string(dir.join(file)) {
                    out.push_str(&svg);
                }
            }
        } else if !l.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", esc(l));
        }
    }
    if in_table {
        out.push_str("</table>\n");
    }
    out
}
