//! The BARN experiment (`nav barn`): A*, DWA, the CNN-DQN (zero-shot, trained on warehouses)
//! and the standing reference on the 300 static BARN worlds, once for our robot and once for a
//! disc circumscribing the Jackal the challenge drives, with SR, CR, timeouts, SPL and the BARN
//! score ([`nav_grid::barn::SCORE_VERSION`]) in one table.

use std::fmt::Write as _;

use nav_sim::Subset;

use crate::error::Result;
use crate::eval::{Method, Protocol};
use crate::runner::{Ctx, Profile, chunked, ensure_all, run_units, write_protocol};
use crate::suite::{Experiment, finish, header, incomplete, pct, proposed, summary_of};

/// The organisers' DWA baseline as issue 17 quotes it (success rate, Gazebo, Jackal).
pub const ORGANISERS_DWA_SR: &str = "0.88";

/// Runs (or resumes) the BARN experiment and returns its Markdown table.
pub(crate) fn barn(ctx: &Ctx) -> Result<String> {
    let spec = crate::runner::load_family("barn")?;
    let n = match ctx.profile {
        Profile::Smoke => 4,
        _ => nav_grid::barn::WORLDS,
    };
    let seeds: Vec<u64> = spec.split.seeds(Subset::Test).take(n).collect();
    write_protocol(
        ctx,
        &Protocol::new(&ctx.cfg, "barn", "test", seeds.clone(), &ctx.commit),
    )?;
    let dirs = ensure_all(&[proposed(&ctx.cfg)], &ctx.runs)?;
    let policy = dirs[0].join("best.safetensors");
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
        ("A*", Method::Astar),
        ("DWA", Method::Dwa),
        ("Stand", Method::Stand),
    ];
    let mut units = Vec::new();
    for (group, radius) in &robots {
        let mut cfg = ctx.cfg.clone();
        cfg.sim.robot.radius = *radius;
        for (label, m) in methods {
            units.extend(chunked(
                label,
                group,
                m,
                (m == Method::Dqn).then(|| policy.clone()),
                &cfg,
                "barn",
                &seeds,
                ctx.profile.chunk(),
            ));
        }
    }
    let res = run_units(ctx, &units)?;
    let mut t = header(
        ctx,
        Experiment::Barn,
        "The 300 static worlds of the BARN Challenge (world i = seed i), start, goal, 100 s limit and 1 m success radius as the challenge's run.py; the CNN-DQN zero-shot (trained on warehouses). Same worlds for every method.",
    );
    let _ = writeln!(t, "Score: {}.\n", nav_grid::barn::SCORE_VERSION);
    t.push_str("| Robot | Method | SR (%) | CR (%) | Timeout (%) | SPL | BARN score | PL mean (ms) |\n|---|---|---|---|---|---|---|---|\n");
    let mut json = serde_json::Map::new();
    for (group, _) in &robots {
        for (label, _) in methods {
            let (_, s) = summary_of(&res, label, group);
            let score = s.barn_score.map_or("–".to_string(), |b| {
                format!("{:.3} ± {:.3}", b.mean, b.ci95)
            });
            let _ = writeln!(
                t,
                "| {group} | {label} | {} | {} | {} | {:.3} | {score} | {:.3} |",
                pct(s.sr),
                pct(s.cr),
                pct(s.timeout),
                s.spl.mean,
                s.pl_ms.mean
            );
            json.insert(
                format!("{group} / {label}"),
                serde_json::to_value(&s).unwrap_or_default(),
            );
        }
    }
    let _ = writeln!(
        t,
        "\nThe organisers' DWA baseline, as issue 17 quotes it: {ORGANISERS_DWA_SR} success (Gazebo, a Jackal, ROS move_base's DWA with continuous commands). Ours is our DWA over the 15 discrete actions of the configuration, on a disc robot in our kinematic simulator, with our lidar; the two are not the same controller or the same physics."
    );
    t.push_str(&incomplete(res.len(), units.len()));
    finish(ctx, Experiment::Barn, &t, &serde_json::Value::Object(json))
}
