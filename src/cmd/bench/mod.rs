//! `nav bench`: speed figures measured against a baseline in the same run, in the same process,
//! alternating the two in every repetition so machine noise hits both (`shared/PITFALLS.md`).
//! Absolute times on a shared machine move by up to 1.4x between runs; ratios do not.

mod astar;
mod cnn;
mod eval;
mod grid;
mod sim;
mod train;

use astar::astar;
use cnn::cnn;
use eval::eval;
use grid::grid;
use sim::sim;
use train::train;

use nav_sim::Environment;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use nav_cnn::bench_fixtures::inputs;
use nav_cnn::qstep::{Batch, StepConfig, StepScratch, dqn_step};
use nav_cnn::{Adam, AdamConfig, LossKind, Network, Threads};
use nav_grid::bench_fixtures::{naive_bresenham_occupancy, random_grid, shelf_grid};
use nav_grid::{DistanceField, DistanceScratch, LocalMapBuilder, ObstacleCells, Pose2, cast_scan};

use crate::config::Config;

/// `nav bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Local map building (vs a naive Bresenham rasteriser) and the 512 x 512 distance transform.
    Grid(BenchArgs),
    /// The configured Q-network: batch-1 forward, per-op GFLOP/s, and the DQN train step at
    /// batch 128 on 1 and 2 threads. Compare with PyTorch / ONNX Runtime via
    /// `scripts/bench_torch.py` (same shapes, same machine).
    Cnn(BenchArgs),
    /// Environment steps per second (warehouse, lidar, local map) against the naive composition
    /// of rapier's step, its query-pipeline ray casts and a Bresenham rasteriser.
    Sim(BenchArgs),
    /// The training loop at the configured settings (`nav train` without validation or
    /// checkpoints): environment steps/s and gradient steps/s on 1 thread and on all threads
    /// of the pool, alternating, plus the acting-only rate (no gradient steps) of the same
    /// episodes, so the share of the gradient steps in the wall time is measured in-run.
    Train(TrainBenchArgs),
    /// Greedy validation episodes of an untrained network of the configured model: the
    /// sequential evaluator against the lockstep one that `nav train` validates with (one
    /// batched forward per step for all running episodes), the same records checked.
    Eval(BenchArgs),
    /// Grid A* on the Moving AI 512 x 512 maps against the `pathfinding` crate's A* on the same
    /// queries (needs `shared/data`).
    Astar(BenchArgs),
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

/// Options of `nav bench train`.
#[derive(Debug, Args)]
pub struct TrainBenchArgs {
    #[command(flatten)]
    pub common: BenchArgs,
    /// Also train the configured run to its end (`train.episodes`, validation on) and report
    /// its time to 90 % and 95 % validation success beside the rates.
    #[arg(long)]
    pub to_quality: bool,
    /// With `--to-quality`: the run folder to train into (default: a temporary one, removed).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Report the time to quality of an existing run folder (its `eval.csv` and `metrics.csv`)
    /// instead of measuring anything.
    #[arg(long, conflicts_with = "to_quality")]
    pub run: Option<PathBuf>,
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
        BenchCommand::Cnn(args) => cnn(&args, cfg),
        BenchCommand::Sim(args) => sim(&args, cfg),
        BenchCommand::Astar(args) => astar(&args),
        BenchCommand::Train(args) => train(&args, cfg),
        BenchCommand::Eval(args) => eval(&args, cfg),
    }
}
