//! `nav crowd`: the crowd benchmark as a density sweep. Every method (the CNN-DQN with the
//! shield on and off, A*, DWA, MPPI, a robot that never moves) on the mall's test layouts at
//! [`DENSITIES`] people per m² of walkable floor, under both pedestrian models (social force,
//! the default, and the unaware stress variant), on the same seeds; SR, CR and at-fault CR with
//! 95 % intervals, the exact McNemar test of each CNN-DQN row against the best classical planner
//! at each point, and SVGs of SR and at-fault CR against density.

use super::*;

/// The sweep's densities, people per m² of walkable floor (from an empty hall to 0.5).
pub const DENSITIES: [f64; 7] = [0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5];

/// The pedestrian models swept, with their labels.
const MODELS: [(nav_sim::PedestrianModel, &str); 2] = [
    (nav_sim::PedestrianModel::SocialForce, "social force"),
    (nav_sim::PedestrianModel::Unaware, "unaware"),
];

const METHODS: [(&str, Method); 6] = [
    ("CNN-DQN", Method::Dqn),
    ("CNN-DQN (no shield)", Method::Dqn),
    ("A*", Method::Astar),
    ("DWA", Method::Dwa),
    ("MPPI", Method::Mppi),
    ("Stand", Method::Stand),
];

const CLASSICAL: [&str; 3] = ["A*", "DWA", "MPPI"];

/// Mean walkable floor (m², [`nav_sim::Layout::free_area`]) of a family's first `n` test
/// layouts.
pub fn mean_walkable_area(spec: &nav_sim::ScenarioSpec, n: usize, radius: f64) -> Result<f64> {
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(n.max(1)).collect();
    let mut sum = 0.0;
    for &s in &seeds {
        sum += nav_sim::Scenario::generate(spec, s, radius)?
            .layout
            .free_area();
    }
    Ok(sum / seeds.len().max(1) as f64)
}

/// One point of a curve: density (people per m²), SR, at-fault CR.
type CurvePoint = (f64, Estimate, Estimate);

fn group(model: &str, density: f64) -> String {
    format!("{model}, {density:.2} per m²")
}

pub(super) fn crowd(ctx: &Ctx) -> Result<String> {
    let n = ctx.cfg.experiment.episodes;
    let base = crate::runner::load_family("mall")?;
    let seeds = test_seeds("mall", n)?;
    let area = mean_walkable_area(&base, seeds.len(), ctx.cfg.sim.robot.radius)?;
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "mall", "test", seeds.clone(), &ctx.commit),
    )?;
    let policy = proposed_policy(ctx)?;
    let learned = Learned::of(ctx)?;
    let mut unshielded = ctx.cfg.clone();
    unshielded.sim.shield.horizon = 0.0;
    // One scenario file per sweep point, written beside the results (each is the built-in
    // mall with only the crowd's size and model changed; the units' fingerprints hold them).
    let dir = ctx.out.join("scenarios");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let mut points = Vec::new();
    let mut units = Vec::new();
    for (model, model_label) in MODELS {
        for &d in &DENSITIES {
            let people = (d * area).round() as usize;
            let mut spec = base.clone();
            spec.obstacles.pedestrians = people;
            spec.obstacles.pedestrian_model = model;
            let text = toml::to_string(&spec).map_err(|e| ExpError::Serialize {
                what: "a crowd scenario",
                reason: e.to_string(),
            })?;
            let path = dir.join(format!("mall-{}-{people}.toml", model.name()));
            write_atomic(&path, text.as_bytes())?;
            let g = group(model_label, d);
            for (label, m) in METHODS {
                let cfg = if label == "CNN-DQN (no shield)" {
                    &unshielded
                } else {
                    &ctx.cfg
                };
                units.extend(chunked(
                    label,
                    &g,
                    m,
                    (m == Method::Dqn).then(|| policy.clone()),
                    cfg,
                    &path.display().to_string(),
                    &seeds,
                    ctx.cfg.experiment.chunk,
                ));
            }
            points.push((model_label, d, people, g));
        }
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Crowd,
        &format!(
            "The crowd benchmark: the mall's test layouts at rising crowd density, under people who see the robot (social force, the default) and people who do not (unaware), every method on the same seeds. The {} is zero-shot (trained on warehouses).",
            learned.name()
        ),
    );
    let _ = writeln!(
        t,
        "Walkable floor: {area:.1} m² (mean over the {} test layouts); people = round(density × floor). Each cell: SR ± 95% CI / CR / at-fault CR (%; their intervals are in `results.json`). McNemar: the exact test of the row's successes against the best of A*, DWA and MPPI at that point (only the row / only the best, p).\n",
        seeds.len()
    );
    t.push_str("| Pedestrians | Density (per m²) | People |");
    for (label, _) in METHODS {
        let _ = write!(t, " {} |", learned.show(label));
    }
    let _ = write!(
        t,
        " Best classical | {} vs best: McNemar | no shield vs best: McNemar |\n|---|---|---|",
        learned.name()
    );
    t.push_str(&"---|".repeat(METHODS.len() + 3));
    t.push('\n');
    let mut json = serde_json::Map::new();
    let mut curves: Vec<(String, Vec<CurvePoint>)> = Vec::new();
    for (model_label, d, people, g) in &points {
        let _ = write!(t, "| {model_label} | {d:.2} | {people} |");
        let mut best: Option<(&str, f64)> = None;
        for (label, _) in METHODS {
            let (_, s) = summary_of(&res, label, g);
            let _ = write!(
                t,
                " {} / {:.0} / {:.0} |",
                pct(s.sr),
                100.0 * s.cr.mean,
                100.0 * s.cr_at_fault.mean
            );
            if CLASSICAL.contains(&label) && best.is_none_or(|(_, b)| s.sr.mean > b) {
                best = Some((label, s.sr.mean));
            }
            let key = format!("{model_label} / {}", learned.show(label));
            match curves.iter_mut().find(|c| c.0 == key) {
                Some(c) => c.1.push((*d, s.sr, s.cr_at_fault)),
                None => curves.push((key, vec![(*d, s.sr, s.cr_at_fault)])),
            }
            json.insert(
                format!("{g} / {}", learned.show(label)),
                serde_json::to_value(&s).unwrap_or_default(),
            );
        }
        let (best_label, _) = best.unwrap_or(("A*", 0.0));
        let _ = write!(t, " {best_label} |");
        for row in [METHODS[0].0, METHODS[1].0] {
            let p = paired_success(&res, &[row], best_label, g);
            match p.first().and_then(|p| p.mcnemar) {
                Some((a, b, pv)) => {
                    let _ = write!(t, " {a} / {b}, p {} |", pval(pv));
                }
                None => t.push_str(" – |"),
            }
        }
        t.push('\n');
    }
    t.push_str(&incomplete(res.len(), units.len()));
    for (model, model_label) in MODELS {
        for (what, file, y) in [
            ("SR", "sr", "success rate (%)"),
            ("at-fault CR", "at-fault", "at-fault collision rate (%)"),
        ] {
            let series: Vec<Series> = curves
                .iter()
                .filter(|c| c.0.starts_with(model_label))
                .enumerate()
                .map(|(k, (key, pts))| {
                    let pick = |p: &CurvePoint| if file == "sr" { p.1 } else { p.2 };
                    Series {
                        label: key
                            .trim_start_matches(model_label)
                            .trim_start_matches(" / ")
                            .into(),
                        points: pts.iter().map(|p| (p.0, 100.0 * pick(p).mean)).collect(),
                        band: pts
                            .iter()
                            .map(|p| {
                                let c = 100.0 * pick(p).ci95;
                                if c.is_finite() { c } else { 0.0 }
                            })
                            .collect(),
                        color: k,
                        faint: false,
                    }
                })
                .collect();
            let path = ctx.out.join(format!("crowd-{file}-{}.svg", model.name()));
            line_chart_svg(
                &path,
                &format!("{what} against crowd density, {model_label} pedestrians (95% CI)"),
                "people per m² of walkable floor",
                y,
                &series,
            )?;
        }
    }
    for model in MODELS.map(|m| m.0.name()) {
        let _ = writeln!(
            t,
            "\n![SR against density, {model}](crowd-sr-{model}.svg) ![at-fault CR against density, {model}](crowd-at-fault-{model}.svg)"
        );
    }
    json.insert("walkable_area_m2".into(), serde_json::json!(area));
    finish(ctx, Experiment::Crowd, &t, &serde_json::Value::Object(json))
}
