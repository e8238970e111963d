//! `nav map info|render|local`: a user's first look at a map and at what the robot sees on it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use nav_grid::{
    DistanceField, LocalMapBuilder, MovingAiMap, ObstacleCells, OccupancyGrid, Pose2, inflate,
    load_ros_map, render_grid, save_png,
};

use crate::bad_input;
use crate::config::Config;

/// `nav map` subcommands.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Print size, resolution, origin, cell counts, largest free component and clearance.
    Info {
        /// A ROS map YAML (`.yaml`) or a Moving AI map (`.map`).
        file: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render a map to PNG (free white, occupied black, unknown grey).
    Render {
        /// A ROS map YAML (`.yaml`) or a Moving AI map (`.map`).
        file: PathBuf,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
        /// Shade free space by its clearance (distance to the nearest occupied cell).
        #[arg(long)]
        distance: bool,
        /// Inflate obstacles by this radius in metres before rendering.
        #[arg(long, value_name = "METRES")]
        inflate: Option<f64>,
    },
    /// Render the local map (each channel side by side, 4 pixels per cell) the robot would
    /// build at a pose on the map, from a lidar scan cast on the grid.
    Local {
        /// A ROS map YAML (`.yaml`) or a Moving AI map (`.map`).
        file: PathBuf,
        /// Robot pose `x,y,theta` (metres, metres, radians), world frame.
        #[arg(long, value_parser = numbers::<3>, allow_hyphen_values = true)]
        pose: [f64; 3],
        /// Goal `x,y` (metres), world frame.
        #[arg(long, value_parser = numbers::<2>, allow_hyphen_values = true)]
        goal: [f64; 2],
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Parses `N` comma-separated finite numbers.
fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got `{s}`"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{p}` is not a finite number"))?;
    }
    Ok(out)
}

fn load(path: &Path, cfg: &Config) -> Result<(OccupancyGrid, String)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("yaml") | Some("yml") => {
            let (g, m) = load_ros_map(path)?;
            let desc = format!(
                "ROS map_server (image {}, mode {:?}, negate {}, occupied_thresh {}, free_thresh {})",
                m.image.display(),
                m.mode,
                m.negate as u8,
                m.occupied_thresh,
                m.free_thresh
            );
            Ok((g, desc))
        }
        Some("map") => {
            let m = MovingAiMap::load(path)?;
            let g = m.to_occupancy(cfg.map.movingai_resolution)?;
            Ok((
                g,
                format!(
                    "Moving AI octile map ({} m per cell from map.movingai_resolution)",
                    cfg.map.movingai_resolution
                ),
            ))
        }
        _ => Err(bad_input(format!(
            "{}: expected a ROS map (.yaml) or a Moving AI map (.map)",
            path.display()
        ))),
    }
}

/// Runs a `nav map` subcommand.
pub fn run(cmd: MapCommand, cfg: &Config) -> Result<()> {
    match cmd {
        MapCommand::Info { file, json } => info(&file, json, cfg),
        MapCommand::Render {
            file,
            out,
            distance,
            inflate: radius,
        } => {
            let (mut g, _) = load(&file, cfg)?;
            if let Some(r) = radius {
                g = inflate(&g, r, ObstacleCells::Occupied).context("--inflate")?;
            }
            let df = distance.then(|| DistanceField::compute(&g, ObstacleCells::Occupied));
            let img = render_grid(
                &g,
                df.as_ref().map(|d| (d, cfg.map.render_distance_max as f32)),
            );
            save_png(&img, &out)?;
            tracing::info!(
                "wrote {} ({} x {} px)",
                out.display(),
                img.width(),
                img.height()
            );
            Ok(())
        }
        MapCommand::Local {
            file,
            pose,
            goal,
            out,
        } => {
            let (g, _) = load(&file, cfg)?;
            let pose = Pose2::new(pose[0], pose[1], pose[2]);
            if g.world_to_cell(pose.x, pose.y).is_none() {
                return Err(bad_input(format!(
                    "--pose ({}, {}) is outside the map",
                    pose.x, pose.y
                )));
            }
            let mut b = LocalMapBuilder::new(cfg.local_map.clone(), cfg.sim.robot.radius as f32)?;
            let mut data = vec![0.0; cfg.local_map.len()];
            b.build_from_grid_into(&g, &cfg.lidar, pose, (goal[0], goal[1]), &mut data);
            let s = cfg.local_map.size;
            let c = cfg.local_map.channels.len();
            let (scale, gap) = (4u32, 4u32);
            let w = c as u32 * (s as u32 * scale + gap) - gap;
            let mut img =
                image::RgbImage::from_pixel(w, s as u32 * scale, image::Rgb([200, 60, 60]));
            for k in 0..c {
                for r in 0..s {
                    for col in 0..s {
                        let v = (data[(k * s + r) * s + col].clamp(0.0, 1.0) * 255.0) as u8;
                        let v = 255 - v; // occupied / goal / robot dark on light
                        for dy in 0..scale {
                            for dx in 0..scale {
                                let x =
                                    k as u32 * (s as u32 * scale + gap) + col as u32 * scale + dx;
                                let y = (s - 1 - r) as u32 * scale + dy;
                                img.put_pixel(x, y, image::Rgb([v, v, v]));
                            }
                        }
                    }
                }
            }
            save_png(&img, &out)?;
            println!(
                "wrote {}: channels {:?}, robot at the centre facing right",
                out.display(),
                cfg.local_map.channels
            );
            Ok(())
        }
    }
}

fn info(file: &Path, json: bool, cfg: &Config) -> Result<()> {
    let (g, desc) = load(file, cfg)?;
    let c = g.counts();
    let n = (g.width() * g.height()) as f64;
    let comp = g.largest_free_component();
    let df = DistanceField::compute(&g, ObstacleCells::Occupied);
    let (ex, ey) = g.extent();
    let o = g.origin();
    let cell_area = g.resolution() * g.resolution();
    if json {
        let v = serde_json::json!({
            "file": file.display().to_string(),
            "format": desc,
            "width": g.width(), "height": g.height(),
            "resolution_m": g.resolution(),
            "extent_m": [ex, ey],
            "origin": [o.x, o.y, o.theta],
            "free": c.free, "occupied": c.occupied, "unknown": c.unknown,
            "largest_free_component_cells": comp,
            "largest_free_component_m2": comp as f64 * cell_area,
            "max_clearance_m": df.max_finite(),
        });
        println!("{v}");
        return Ok(());
    }
    let pct = |k: usize| 100.0 * k as f64 / n;
    println!("map:        {}", file.display());
    println!("format:     {desc}");
    println!(
        "size:       {} x {} cells, {} m/cell, {:.2} x {:.2} m",
        g.width(),
        g.height(),
        g.resolution(),
        ex,
        ey
    );
    println!("origin:     x {} m, y {} m, yaw {} rad", o.x, o.y, o.theta);
    println!(
        "cells:      free {} ({:.1} %), occupied {} ({:.1} %), unknown {} ({:.1} %)",
        c.free,
        pct(c.free),
        c.occupied,
        pct(c.occupied),
        c.unknown,
        pct(c.unknown)
    );
    println!(
        "largest free component (4-connected): {} cells, {:.2} m², {:.1} % of free cells",
        comp,
        comp as f64 * cell_area,
        if c.free > 0 {
            100.0 * comp as f64 / c.free as f64
        } else {
            0.0
        }
    );
    println!(
        "max clearance to an occupied cell: {:.2} m",
        df.max_finite()
    );
    Ok(())
}
