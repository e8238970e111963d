//! The BARN experiment (`nav barn`): A*, DWA, MPPI, the CNN-DQN (zero-shot, trained on
//! warehouses) and the standing reference on the 300 static BARN worlds, once for our robot and once for a
//! disc circumscribing the Jackal the challenge drives, with SR, CR, timeouts, SPL and the BARN
//! score ([`nav_grid::barn::SCORE_VERSION`]) in one table.

use std::fmt::Write as _;

use nav_sim::Subset;

use crate::error::{ExpError, Result, io};
use crate::eval::{Method, Protocol};
use crate::metrics::estimate;
use crate::plot::{Series, line_chart_svg};
use crate::runner::UnitResult;
use crate::runner::{Ctx, chunked, run_units, write_protocol};
use crate::suite::{
    Experiment, Learned, finish, header, incomplete, pct, proposed_policy, summary_of,
};

/// The organisers' DWA baseline as issue 17 quotes it (success rate, Gazebo, Jackal).
pub(crate) const ORGANISERS_DWA_SR: &str = "0.88";

/// Runs (or resumes) the BARN experiment and returns its Markdown table.
pub(crate) fn barn(ctx: &Ctx) -> Result<String> {
    let spec = crate::runner::load_family("barn")?;
    let n = ctx.cfg.experiment.barn_worlds;
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(n).collect();
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "barn", "test", seeds.clone(), &ctx.commit),
    )?;
    let policy = proposed_policy(ctx)?;
    let learned = Learned::of(ctx)?;
    let robots = [
        (
            format!("our robot (r = {} m)", ctx.cfg.sim.robot.radius),
            ctx.cfg.sim.robot.radius,
        ),
        (
            format!(
                "Jackal-sized (r = {:.3} m)",
                nav_grid::barn::jackal_radius()
            ),
            nav_grid::barn::jackal_radius(),
        ),
    ];
    let methods = [
        ("CNN-DQN", Method::Dqn),
        ("CNN-DQN (no shield)", Method::Dqn),
        ("A*", Method::Astar),
        ("DWA", Method::Dwa),
        ("MPPI", Method::Mppi),
        ("Stand", Method::Stand),
    ];
    let mut units = Vec::new();
    for (group, radius) in &robots {
        let mut cfg = ctx.cfg.clone();
        cfg.sim.robot.radius = *radius;
        let mut unshielded = cfg.clone();
        unshielded.sim.shield.horizon = 0.0;
        for (label, m) in methods {
            units.extend(chunked(
                label,
                group,
                m,
                (m == Method::Dqn).then(|| policy.clone()),
                if label.ends_with("(no shield)") {
                    &unshielded
                } else {
                    &cfg
                },
                "barn",
                &seeds,
                ctx.cfg.experiment.chunk,
            ));
        }
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Barn,
        &format!(
            "The 300 static worlds of the BARN Challenge (world i = seed i), start, goal, 100 s limit and 1 m success radius as the challenge's run.py; the {} zero-shot (trained on warehouses). Same worlds for every method.",
            learned.name()
        ),
    );
    let _ = writeln!(t, "Score: {}.\n", nav_grid::barn::SCORE_VERSION);
    t.push_str("| Robot | Method | SR (%) | CR (%) | CR at fault (%) | Timeout (%) | SPL | BARN score | PL mean / p99 (ms) |\n|---|---|---|---|---|---|---|---|---|\n");
    let mut json = serde_json::Map::new();
    for (group, _) in &robots {
        for (label, _) in methods {
            let (_, s) = summary_of(&res, label, group);
            let score = s.barn_score.map_or("–".to_string(), |b| {
                format!("{:.3} ± {:.3}", b.mean, b.ci95)
            });
            let shown = learned.show(label);
            let _ = writeln!(
                t,
                "| {group} | {shown} | {} | {} | {} | {} | {:.3} | {score} | {:.3} / {:.3} |",
                pct(s.sr),
                pct(s.cr),
                pct(s.cr_at_fault),
                pct(s.timeout),
                s.spl.mean,
                s.pl_ms.mean,
                s.pl_p99_ms
            );
            json.insert(
                format!("{group} / {shown}"),
                serde_json::to_value(&s).unwrap_or_default(),
            );
        }
    }
    let difficulty = Difficulty {
        spec: &spec,
        seeds: &seeds,
        res: &res,
        group: &robots[0].0,
        learned,
    };
    difficulty_section(ctx, &difficulty, &mut t, &mut json)?;
    let _ = writeln!(
        t,
        "\nThe organisers' DWA baseline, as issue 17 quotes it: {ORGANISERS_DWA_SR} success (Gazebo, a Jackal, ROS move_base's DWA with continuous commands). Ours is our DWA over the 15 discrete actions of the configuration, on a disc robot in our kinematic simulator, with our lidar; the two are not the same controller or the same physics."
    );
    t.push_str(&incomplete(res.len(), units.len()));
    finish(ctx, Experiment::Barn, &t, &serde_json::Value::Object(json))
}

/// A difficulty metric: its name, the sign that makes larger harder, and its accessor.
type DifficultyColumn = (&'static str, f64, fn(&nav_grid::barn::Difficulty) -> f64);

/// What the difficulty section reads: the BARN family, its worlds, the units' results, the
/// robot group it breaks down and the learned rows' name.
struct Difficulty<'a> {
    spec: &'a nav_sim::ScenarioSpec,
    seeds: &'a [u64],
    res: &'a [UnitResult],
    group: &'a str,
    learned: Learned,
}

/// The five difficulty metrics of every world, a composite (the mean of their z-scores over the
/// worlds, signed so that larger is harder), success against difficulty quintile per method
/// (table rows and `barn.svg`), and `difficulty.csv` with one row per world.
fn difficulty_section(
    ctx: &Ctx,
    d: &Difficulty<'_>,
    t: &mut String,
    json: &mut serde_json::Map<String, serde_json::Value>,
) -> Result<()> {
    use nav_grid::barn;
    let (spec, seeds, res, group) = (d.spec, d.seeds, d.res, d.group);
    let dir = std::path::PathBuf::from(
        &spec
            .barn
            .as_ref()
            .ok_or_else(|| ExpError::Unsupported {
                experiment: "barn",
                reason: "the family has no [barn] table".into(),
            })?
            .data,
    );
    let worlds = barn::load_cylinders(&dir.join("barn_cylinders.csv"))?;
    let mut diff = Vec::new();
    for &s in seeds {
        let path = barn::load_path(&dir.join(format!("path_files/path_{s}.npy")))?;
        diff.push(barn::difficulty(&worlds[s as usize], &path));
    }
    // Larger is harder: less clearance, less visibility, more dispersion, narrower, more tortuous.
    let cols: [DifficultyColumn; 5] = [
        ("closest_obstacle", -1.0, |d| d.closest_obstacle),
        ("visibility", -1.0, |d| d.visibility),
        ("dispersion", 1.0, |d| d.dispersion),
        ("characteristic_dimension", -1.0, |d| {
            d.characteristic_dimension
        }),
        ("tortuosity", 1.0, |d| d.tortuosity),
    ];
    let n = diff.len().max(1) as f64;
    let mut composite = vec![0.0; diff.len()];
    for (_, sign, f) in &cols {
        let v: Vec<f64> = diff.iter().map(f).collect();
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        for (c, x) in composite.iter_mut().zip(&v) {
            if sd > 0.0 {
                *c += sign * (x - mean) / sd / cols.len() as f64;
            }
        }
    }
    let methods = [Learned::UNIT, "A*", "DWA", "MPPI"];
    let success: Vec<Vec<f64>> = methods
        .iter()
        .map(|m| {
            let (eps, _) = crate::suite::summary_of(res, m, group);
            let by_seed: std::collections::HashMap<u64, f64> = eps
                .iter()
                .map(|e| {
                    (
                        e.seed,
                        f64::from(u8::from(e.outcome == nav_sim::Event::Success)),
                    )
                })
                .collect();
            seeds
                .iter()
                .map(|s| by_seed.get(s).copied().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    // One row per world.
    let mut csv = String::from("world");
    for (name, _, _) in &cols {
        let _ = write!(csv, ",{name}");
    }
    csv.push_str(",composite");
    for m in methods {
        let col = match m {
            "A*" => "astar".to_string(),
            other => d.learned.show(other).replace('-', "_"),
        };
        let _ = write!(csv, ",success_{}", col.to_lowercase());
    }
    csv.push('\n');
    for (i, s) in seeds.iter().enumerate() {
        let _ = write!(csv, "{s}");
        for (_, _, f) in &cols {
            let _ = write!(csv, ",{:.4}", f(&diff[i]));
        }
        let _ = write!(csv, ",{:.4}", composite[i]);
        for sm in &success {
            let _ = write!(csv, ",{}", sm[i]);
        }
        csv.push('\n');
    }
    let csv_path = ctx.out.join("difficulty.csv");
    std::fs::write(&csv_path, csv).map_err(io(&csv_path))?;
    // Quintiles of the composite.
    let mut order: Vec<usize> = (0..seeds.len()).collect();
    order.sort_by(|&a, &b| composite[a].total_cmp(&composite[b]).then(a.cmp(&b)));
    let bins = 5.min(order.len()).max(1);
    let chunks: Vec<&[usize]> = order.chunks(order.len().div_ceil(bins).max(1)).collect();
    let _ = writeln!(
        t,
        "\nSuccess by difficulty quintile ({group}; difficulty: the mean z-score of the five metrics of Perille et al. 2020, computed by us on each world's occupancy along its reference path, signed so that larger is harder; per-world values in `difficulty.csv`):\n"
    );
    t.push_str("| Method |");
    for (q, ch) in chunks.iter().enumerate() {
        let lo = composite[ch[0]];
        let hi = composite[ch[ch.len() - 1]];
        let _ = write!(t, " Q{} ({lo:.2} to {hi:.2}) |", q + 1);
    }
    t.push('\n');
    t.push_str(&format!("|---|{}\n", "---|".repeat(chunks.len())));
    let mut series = Vec::new();
    for (k, m) in methods.iter().enumerate() {
        let shown = d.learned.show(m);
        let _ = write!(t, "| {shown} |");
        let mut points = Vec::new();
        let mut band = Vec::new();
        for ch in &chunks {
            let v: Vec<f64> = ch.iter().map(|&i| success[k][i]).collect();
            let e = estimate(&v);
            let _ = write!(t, " {:.1} ± {:.1} |", 100.0 * e.mean, 100.0 * e.ci95);
            let x = ch.iter().map(|&i| composite[i]).sum::<f64>() / ch.len() as f64;
            points.push((x, 100.0 * e.mean));
            band.push(100.0 * e.ci95);
        }
        t.push('\n');
        series.push(Series {
            label: shown,
            points,
            band,
            color: k,
            faint: false,
        });
    }
    t.push_str("\n![success against difficulty](barn.svg)\n");
    line_chart_svg(
        &ctx.out.join("barn.svg"),
        "BARN: success rate by difficulty quintile (95% CI)",
        "difficulty (mean z-score of the five metrics)",
        "success rate (%)",
        &series,
    )?;
    json.insert(
        "difficulty".into(),
        serde_json::to_value(&diff).unwrap_or_default(),
    );
    Ok(())
}
