//! `nav plan`: run grid A* on every query of a Moving AI scenario file and report, per bucket,
//! how many matched the optimal length and the mean time per query.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use nav_baselines::{AstarConfig, movingai_planner};
use nav_grid::{MovingAiMap, Scenario};

/// `nav plan` options.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Moving AI map (`.map`).
    #[arg(long)]
    pub map: PathBuf,
    /// Its scenario file (`.scen`).
    #[arg(long)]
    pub scen: PathBuf,
    /// Allow corner cutting (the benchmark files assume it is not allowed).
    #[arg(long)]
    pub corner_cutting: bool,
    /// Relative tolerance of a match (1e-4 as the issue asks; the 8-decimal files match to 1e-6).
    #[arg(long, default_value_t = 1e-4)]
    pub tolerance: f64,
}

/// Runs `nav plan`.
pub fn run(args: PlanArgs) -> Result<()> {
    let map = MovingAiMap::load(&args.map)?;
    let scen = Scenario::load(&args.scen)?;
    scen.check_against(&args.scen, &args.map, &map)?;
    let mut a = movingai_planner(
        &map,
        AstarConfig {
            diagonal: true,
            corner_cutting: args.corner_cutting,
        },
    );
    // bucket -> (matched, total, seconds)
    let mut buckets: std::collections::BTreeMap<u32, (usize, usize, f64)> = Default::default();
    for p in &scen.problems {
        let t0 = Instant::now();
        let got = a.plan(p.start, p.goal);
        let dt = t0.elapsed().as_secs_f64();
        let ok = got.is_ok_and(|g| {
            (g.length - p.optimal_length).abs() <= args.tolerance * p.optimal_length.max(1.0)
        });
        let e = buckets.entry(p.bucket).or_default();
        e.0 += ok as usize;
        e.1 += 1;
        e.2 += dt;
    }
    println!("| bucket | matched | mean µs per query |");
    println!("|---|---|---|");
    let (mut m, mut n, mut secs) = (0, 0, 0.0);
    for (b, (ok, total, s)) in &buckets {
        println!("| {b} | {ok} / {total} | {:.1} |", s * 1e6 / *total as f64);
        m += ok;
        n += total;
        secs += s;
    }
    println!(
        "\n{}: {m} / {n} queries match the optimal length (tolerance {:e} relative), mean {:.1} µs per query",
        args.scen.display(),
        args.tolerance,
        secs * 1e6 / n.max(1) as f64
    );
    if m != n {
        anyhow::bail!("{} of {n} queries did not match", n - m);
    }
    Ok(())
}
