//! `nav bench astar`: our A* against the `pathfinding` crate on Moving AI maps.

use super::*;

pub(super) fn astar(args: &BenchArgs) -> Result<()> {
    use nav_baselines::{AstarConfig, movingai_planner};
    use nav_grid::{MovingAiMap, Scenario};
    let Some(dir) = nav_core::shared_data::shared_dir(env!("CARGO_MANIFEST_DIR"))
        .map(|d| d.join("data/movingai/grid2d"))
    else {
        return Err(crate::bad_input(
            "shared/data/movingai not found (set NAV_SHARED_DIR): the A* benchmark runs on the Moving AI 512 x 512 maps",
        ));
    };
    let per_map = if args.quick { 10 } else { 60 };
    let mut rows = Vec::new();
    for name in ["AR0011SR", "8room_000", "maze512-32-0", "random512-10-0"] {
        let map = MovingAiMap::load(dir.join(format!("{name}.map")))?;
        let scen = Scenario::load(dir.join(format!("{name}.map.scen")))?;
        // Queries spread evenly over the buckets (short to long).
        let step = (scen.problems.len() / per_map).max(1);
        let queries: Vec<_> = scen
            .problems
            .iter()
            .step_by(step)
            .take(per_map)
            .cloned()
            .collect();
        let mut ours = movingai_planner(
            &map,
            AstarConfig {
                diagonal: true,
                corner_cutting: false,
            },
        );
        let (w, h) = (map.width() as i64, map.height() as i64);
        let free = map.passable_mask();
        let is_free =
            |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && free[(y * w + x) as usize];
        // pathfinding needs Ord costs: micro-cells (√2 rounded to 1e-6), far finer than the
        // benchmark's tolerance, so both find paths of the same exact length.
        const D: u64 = 1_414_214;
        let their_expansions = std::cell::Cell::new(0usize);
        let theirs = |s: (usize, usize), g: (usize, usize)| {
            pathfinding::directed::astar::astar(
                &(s.0 as i64, s.1 as i64),
                |&(x, y)| {
                    their_expansions.set(their_expansions.get() + 1);
                    let mut v: Vec<((i64, i64), u64)> = Vec::with_capacity(8);
                    for (dx, dy) in [
                        (1i64, 0i64),
                        (-1, 0),
                        (0, 1),
                        (0, -1),
                        (1, 1),
                        (1, -1),
                        (-1, 1),
                        (-1, -1),
                    ] {
                        if !is_free(x + dx, y + dy) {
                            continue;
                        }
                        let diag = dx != 0 && dy != 0;
                        if diag && !(is_free(x + dx, y) && is_free(x, y + dy)) {
                            continue;
                        }
                        v.push(((x + dx, y + dy), if diag { D } else { 1_000_000 }));
                    }
                    v
                },
                |&(x, y)| {
                    let (dx, dy) = (
                        (x - g.0 as i64).unsigned_abs(),
                        (y - g.1 as i64).unsigned_abs(),
                    );
                    dx.max(dy) * 1_000_000 + dx.min(dy) * (D - 1_000_000)
                },
                |&(x, y)| (x as usize, y as usize) == g,
            )
        };
        let (mut to, mut tp, mut same) = (Vec::new(), Vec::new(), 0usize);
        let mut our_expansions = 0usize;
        for q in &queries {
            let t0 = Instant::now();
            let a = ours.plan(q.start, q.goal).ok();
            our_expansions += a.as_ref().map_or(0, |p| p.expanded);
            to.push(t0.elapsed().as_secs_f64() * 1e6);
            let t0 = Instant::now();
            let b = theirs(q.start, q.goal);
            tp.push(t0.elapsed().as_secs_f64() * 1e6);
            if let (Some(a), Some((path, _))) = (a, b) {
                let len: f64 = path
                    .windows(2)
                    .map(|p| {
                        if p[0].0 != p[1].0 && p[0].1 != p[1].1 {
                            std::f64::consts::SQRT_2
                        } else {
                            1.0
                        }
                    })
                    .sum();
                if (len - a.length).abs() <= 1e-6 * a.length.max(1.0) {
                    same += 1;
                }
            }
        }
        to.sort_by(f64::total_cmp);
        tp.sort_by(f64::total_cmp);
        let (mo, mp) = (Samples(to).median(), Samples(tp).median());
        tracing::debug!(
            "{name}: expansions ours {our_expansions}, pathfinding {}",
            their_expansions.get()
        );
        rows.push((name, queries.len(), mo, mp, same));
    }
    if args.json {
        let v: Vec<_> = rows
            .iter()
            .map(|(n, q, o, p, s)| serde_json::json!({"map": n, "queries": q, "ours_us_median": o, "pathfinding_us_median": p, "ratio": o / p, "identical_costs": s}))
            .collect();
        println!("{}", serde_json::json!({ "maps": v }));
    } else {
        println!(
            "| map (512 x 512) | queries | ours µs (median) | pathfinding µs (median) | ours / pathfinding | identical costs |"
        );
        println!("|---|---|---|---|---|---|");
        for (n, q, o, p, s) in &rows {
            println!("| {n} | {q} | {o:.0} | {p:.0} | {:.2} | {s} / {q} |", o / p);
        }
    }
    Ok(())
}
