//! `nav bench`: speed figures measured against a baseline in the same run, in the same process,
//! alternating the two in every repetition so machine noise hits both (`shared/PITFALLS.md`).
//! Absolute times on a shared machine move by up to 1.4x between runs; ratios do not.

use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use nav_grid::bench_fixtures::{naive_bresenham_occupancy, random_grid, shelf_grid};
use nav_grid::{DistanceField, DistanceScratch, LocalMapBuilder, ObstacleCells, Pose2, cast_scan};

use crate::config::Config;

/// `nav bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Local map building (vs a naive Bresenham rasteriser) and the 512 x 512 distance transform.
    Grid(BenchArgs),
}

/// Options shared by the benchmarks.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Fewer repetitions (a smoke run; figures are noisier).
    #[arg(long)]
    pub quick: bool,
}

/// Sorted samples in microseconds.
pub struct Samples(Vec<f64>);

impl Samples {
    fn quantile(&self, q: f64) -> f64 {
        let i = ((self.0.len() - 1) as f64 * q).round() as usize;
        self.0[i]
    }
    /// Median, µs.
    pub fn median(&self) -> f64 {
        self.quantile(0.5)
    }
    /// 99th percentile, µs.
    pub fn p99(&self) -> f64 {
        self.quantile(0.99)
    }
}

/// Times `a` and `b` alternately, `reps` times each, after a warm-up; each sample is the mean
/// over `inner` calls (so sub-microsecond timer resolution does not matter).
pub fn interleaved(
    reps: usize,
    inner: usize,
    mut a: impl FnMut(),
    mut b: impl FnMut(),
) -> (Samples, Samples) {
    for _ in 0..inner.max(3) {
        a();
        b();
    }
    let (mut sa, mut sb) = (Vec::with_capacity(reps), Vec::with_capacity(reps));
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..inner {
            a();
        }
        sa.push(t.elapsed().as_secs_f64() * 1e6 / inner as f64);
        let t = Instant::now();
        for _ in 0..inner {
            b();
        }
        sb.push(t.elapsed().as_secs_f64() * 1e6 / inner as f64);
    }
    sa.sort_by(f64::total_cmp);
    sb.sort_by(f64::total_cmp);
    (Samples(sa), Samples(sb))
}

/// Runs a `nav bench` subcommand.
pub fn run(cmd: BenchCommand, cfg: &Config) -> Result<()> {
    match cmd {
        BenchCommand::Grid(args) => grid(&args, cfg),
    }
}

fn grid(args: &BenchArgs, cfg: &Config) -> Result<()> {
    let reps = if args.quick { 30 } else { 300 };
    let grid = shelf_grid();
    let pose = Pose2::new(12.3, 4.6, 0.4);
    let mut scan = cfg.lidar.empty_scan();
    cast_scan(&grid, pose, &cfg.lidar, ObstacleCells::Occupied, &mut scan);
    let mut builder = LocalMapBuilder::new(cfg.local_map.clone(), cfg.robot.radius as f32)?;
    let mut out = vec![0.0f32; cfg.local_map.len()];
    let s = cfg.local_map.size;
    let mut plane = vec![0.0f32; s * s];
    let res = cfg.local_map.resolution;
    let (ours, naive) = interleaved(
        reps,
        20,
        || builder.build_into(black_box(&scan), black_box(pose), (20.0, 9.0), &mut out),
        || naive_bresenham_occupancy(black_box(&scan), &mut plane, s, res),
    );
    let map = random_grid(512, 512, 0.1, 7);
    let mut df = DistanceField::compute(&map, ObstacleCells::Occupied);
    let mut scratch = DistanceScratch::default();
    let mut dt = Vec::new();
    for _ in 0..reps.min(60) {
        let t = Instant::now();
        df.compute_into(black_box(&map), ObstacleCells::Occupied, &mut scratch);
        dt.push(t.elapsed().as_secs_f64() * 1e3);
    }
    dt.sort_by(f64::total_cmp);
    let dt = Samples(dt);
    let channels = cfg.local_map.channels.len();
    if args.json {
        let v = serde_json::json!({
            "local_map_us_median": ours.median(),
            "local_map_us_p99": ours.p99(),
            "naive_bresenham_occupancy_us_median": naive.median(),
            "local_map_speedup_vs_naive": naive.median() / ours.median(),
            "distance_transform_512_ms_median": dt.median(),
            "distance_transform_512_ms_p99": dt.p99(),
            "local_map": format!("{channels} x {s} x {s}, {} rays", cfg.lidar.rays),
        });
        println!("{v}");
    } else {
        println!("| kernel | median | p99 | budget |");
        println!("|---|---|---|---|");
        println!(
            "| local map {channels}x{s}x{s} from {} rays | {:.1} µs | {:.1} µs | 20 µs |",
            cfg.lidar.rays,
            ours.median(),
            ours.p99()
        );
        println!(
            "| baseline: Bresenham occupancy channel only | {:.1} µs | {:.1} µs | |",
            naive.median(),
            naive.p99()
        );
        println!(
            "| distance transform 512 x 512 | {:.2} ms | {:.2} ms | 5 ms |",
            dt.median(),
            dt.p99()
        );
        println!(
            "\nlocal map: {:.2}x faster than the naive single-channel rasteriser (same run)",
            naive.median() / ours.median()
        );
    }
    Ok(())
}
