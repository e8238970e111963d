//! `nav scenario render|check`: look at a scenario family's layouts and check that its seeds
//! give valid tasks.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use nav_sim::{Scenario, ScenarioSpec, World};

use crate::config::Config;

/// `nav scenario` subcommands.
#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// Draw one layout with its start (green), goal (red), people (blue), vehicles (orange)
    /// and vehicle lanes (grey) to a PNG at 20 pixels per metre.
    Render {
        /// Family: warehouse, office, factory, mall, a family TOML file, or a map file
        /// (ROS `.yaml` or Moving AI `.map`) as a static layout.
        family: String,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
    },
    /// Generate N seeds and report reachability, distances and obstacle counts.
    Check {
        /// Family name or TOML path.
        family: String,
        /// Number of seeds (from 0).
        #[arg(short, default_value_t = 100)]
        n: u64,
    },
}

/// A family by name or TOML path; a ROS map (`.yaml`) or Moving AI map (`.map`) becomes a
/// static `map` family with the office family's task settings.
pub(crate) fn load(family: &str) -> Result<ScenarioSpec> {
    let lower = family.to_ascii_lowercase();
    if lower.ends_with(".yaml") || lower.ends_with(".yml") || lower.ends_with(".map") {
        let template = ScenarioSpec::load("office")?;
        return Ok(ScenarioSpec::from_map(
            std::path::Path::new(family),
            &template,
        ));
    }
    ScenarioSpec::load(family).map_err(|e| crate::bad_input(nav_core::error_chain(&e)))
}

/// Runs a `nav scenario` subcommand.
pub fn run(cmd: ScenarioCommand, cfg: &Config) -> Result<()> {
    let radius = cfg.sim.robot.radius;
    match cmd {
        ScenarioCommand::Render { family, seed, out } => {
            let spec = load(&family)?;
            let sc = Scenario::generate(&spec, seed, radius)?;
            let world = World::new(&sc, &cfg.sim.robot, seed)?;
            let img = render(&sc, &world, radius);
            nav_grid::save_png(&img, &out)?;
            println!(
                "wrote {}: {} x {} m, {} static boxes, {} discs, {} people, {} vehicles, start ({:.1}, {:.1}) -> goal ({:.1}, {:.1}), shortest path {:.1} m",
                out.display(),
                sc.layout.width,
                sc.layout.height,
                sc.layout.rects.len(),
                sc.layout.discs.len(),
                world.pedestrians.len(),
                world.vehicles.len(),
                sc.start[0],
                sc.start[1],
                sc.goal[0],
                sc.goal[1],
                sc.shortest_path
            );
            Ok(())
        }
        ScenarioCommand::Check { family, n } => {
            let spec = load(&family)?;
            let (mut ok, mut failed) = (0u64, Vec::new());
            let (mut sp, mut straight, mut boxes) = (0.0, 0.0, 0usize);
            for seed in 0..n {
                match Scenario::generate(&spec, seed, radius)
                    .and_then(|sc| World::new(&sc, &cfg.sim.robot, seed).map(|w| (sc, w)))
                {
                    Ok((sc, _)) => {
                        ok += 1;
                        sp += sc.shortest_path;
                        straight += ((sc.goal[0] - sc.start[0]).powi(2)
                            + (sc.goal[1] - sc.start[1]).powi(2))
                        .sqrt();
                        boxes += sc.layout.rects.len();
                    }
                    Err(e) => failed.push(format!("seed {seed}: {e}")),
                }
            }
            let k = ok.max(1) as f64;
            println!(
                "family {} ({} x {} m): {ok} / {n} seeds give a reachable start/goal pair with all obstacles placed",
                spec.family, spec.width, spec.height
            );
            println!(
                "mean straight-line distance {:.2} m, mean shortest path {:.2} m, mean static boxes {:.1}",
                straight / k,
                sp / k,
                boxes as f64 / k
            );
            println!(
                "moving obstacles: {} pedestrians, {} vehicles",
                spec.obstacles.pedestrians, spec.obstacles.vehicles
            );
            for f in failed.iter().take(10) {
                println!("  {f}");
            }
            if !failed.is_empty() {
                anyhow::bail!("{} of {n} seeds failed", failed.len());
            }
            Ok(())
        }
    }
}

pub(crate) fn render(sc: &Scenario, w: &World, radius: f64) -> image::RgbImage {
    let ppm = 20.0;
    let (wp, hp) = (
        (sc.layout.width * ppm).ceil() as u32,
        (sc.layout.height * ppm).ceil() as u32,
    );
    let mut img = image::RgbImage::from_pixel(wp, hp, image::Rgb([255, 255, 255]));
    let put = |x: f64, y: f64, c: [u8; 3], img: &mut image::RgbImage| {
        let (px, py) = ((x * ppm) as i64, hp as i64 - 1 - (y * ppm) as i64);
        if px >= 0 && py >= 0 && (px as u32) < wp && (py as u32) < hp {
            img.put_pixel(px as u32, py as u32, image::Rgb(c));
        }
    };
    for l in &sc.lanes {
        let n = ((l[2] - l[0]).hypot(l[3] - l[1]) * ppm) as usize;
        for k in 0..n {
            let t = k as f64 / n.max(1) as f64;
            put(
                l[0] + (l[2] - l[0]) * t,
                l[1] + (l[3] - l[1]) * t,
                [200, 200, 200],
                &mut img,
            );
        }
    }
    for r in &sc.layout.rects {
        // Whole pixels whose centres lie inside the rectangle.
        let (x0, x1) = (
            (r.min[0] * ppm).round() as i64,
            (r.max[0] * ppm).round() as i64,
        );
        let (y0, y1) = (
            (r.min[1] * ppm).round() as i64,
            (r.max[1] * ppm).round() as i64,
        );
        for py in y0..y1.max(y0 + 1) {
            for px in x0..x1.max(x0 + 1) {
                put(
                    (px as f64 + 0.5) / ppm,
                    (py as f64 + 0.5) / ppm,
                    [40, 40, 40],
                    &mut img,
                );
            }
        }
    }
    let disc = |c: [f64; 2], r: f64, col: [u8; 3], img: &mut image::RgbImage| {
        let mut y = c[1] - r;
        while y <= c[1] + r {
            let mut x = c[0] - r;
            while x <= c[0] + r {
                if (x - c[0]).hypot(y - c[1]) <= r {
                    put(x, y, col, img);
                }
                x += 0.5 / ppm;
            }
            y += 0.5 / ppm;
        }
    };
    for d in &sc.layout.discs {
        disc(d.c, d.r, [40, 40, 40], &mut img);
    }
    for v in &w.vehicles {
        let s = v.shape;
        let r = s.half[0].max(s.half[1]);
        let mut y = s.c[1] - r;
        while y <= s.c[1] + r {
            let mut x = s.c[0] - r;
            while x <= s.c[0] + r {
                if s.distance([x, y]) == 0.0 {
                    put(x, y, [240, 140, 20], &mut img);
                }
                x += 0.5 / ppm;
            }
            y += 0.5 / ppm;
        }
    }
    for p in &w.pedestrians {
        disc(p.pos, p.radius, [40, 90, 220], &mut img);
    }
    disc([sc.start[0], sc.start[1]], radius, [20, 170, 60], &mut img);
    let h = [
        sc.start[0] + radius * 1.8 * sc.start[2].cos(),
        sc.start[1] + radius * 1.8 * sc.start[2].sin(),
    ];
    disc(h, radius * 0.3, [20, 120, 40], &mut img);
    disc(sc.goal, 0.3, [220, 30, 30], &mut img);
    img
}
