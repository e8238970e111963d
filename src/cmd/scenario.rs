//! `nav scenario render|check`: look at a scenario family's layouts and check that its seeds
//! give valid tasks.

use std::path::PathBuf;

use anyhow::{Context, Result};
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
        /// Output PNG (or binary PPM when it ends in `.ppm`).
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
            if out
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("ppm"))
            {
                // Binary PPM (P6): a header and the raw RGB bytes.
                let mut ppm = format!("P6\n{} {}\n255\n", img.width(), img.height()).into_bytes();
                ppm.extend_from_slice(img.as_raw());
                nav_core::write_atomic(&out, &ppm)
                    .with_context(|| format!("writing {}", out.display()))?;
            } else {
                nav_grid::save_png(&img, &out)?;
            }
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
            let (mut sp, mut straight, mut boxes, mut floor) = (0.0, 0.0, 0usize, 0.0);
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
                        floor += sc.layout.free_area();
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
                "moving obstacles: {} pedestrians ({}), {} vehicles; mean walkable floor {:.1} m², {:.3} people per m²",
                spec.obstacles.pedestrians,
                spec.obstacles.pedestrian_model.name(),
                spec.obstacles.vehicles,
                floor / k,
                spec.obstacles.pedestrians as f64 / (floor / k).max(1e-9)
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

/// The scene at 20 pixels per metre, the robot at the start ([`nav_sim::raster::draw`]).
pub(crate) fn render(sc: &Scenario, w: &World, radius: f64) -> image::RgbImage {
    let r = nav_sim::raster::draw(sc, w, None, radius, 20.0);
    image::RgbImage::from_raw(r.width, r.height, r.rgb).expect("width * height * 3 bytes")
}
