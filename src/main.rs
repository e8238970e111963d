//! `nav`: the command-line face of the toolkit. Every subcommand listed by `nav --help` works;
//! the rest land with the crates that implement them (see `docs/architecture.md`).
//!
//! Errors print their whole chain; bad input (a config, a map, an argument) exits with code 2,
//! any other failure with 1.

mod cmd;
mod config;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use nav_experiments::suite::Experiment;

/// Learning-based local navigation: multi-scale CNN + DQN planner, baselines and experiments.
#[derive(Debug, Parser)]
#[command(name = "nav", version, about, propagate_version = true)]
struct Cli {
    /// More log output (-v debug, -vv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Less log output (warnings and errors only).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Configuration file overlaid on the embedded default (any subset of its keys).
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Profile overlaid on the default before `--config`: smoke, quick, paper, sac, crowd, or a file.
    #[arg(long, global = true, value_name = "NAME")]
    profile: Option<String>,
    /// Override one key, e.g. `--set local_map.size=32` (repeatable, applied last).
    #[arg(long = "set", global = true, value_name = "KEY=VALUE")]
    sets: Vec<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train a DQN agent into a run folder (the main job: `cargo run --release -- train`).
    Train(cmd::train::TrainArgs),
    /// Evaluate a policy (trained DQN, A*, DWA) on a scenario split, with 95% CIs.
    Eval(cmd::eval::EvalArgs),
    /// Table 1: A*, DWA, standard DQN and CNN-DQN on the same warehouse test layouts.
    Compare(cmd::experiment::ExpArgs),
    /// Table 2: ablations (MLP, no smoothness reward, full, 3x3-only, 5x5-only).
    Ablation(cmd::experiment::ExpArgs),
    /// Table 3: zero-shot generalisation to office, factory, mall (and `--maps DIR`).
    Generalize(cmd::experiment::ExpArgs),
    /// Figure 2: learning curves over seeds with CIs and a KS test.
    Convergence(cmd::experiment::ExpArgs),
    /// Figure 3: multi-scale branch activations against obstacle distance.
    Interpret(cmd::experiment::ExpArgs),
    /// The BARN benchmark: every method on its 300 worlds, our robot and a Jackal-sized one.
    Barn(cmd::experiment::ExpArgs),
    /// The crowd benchmark: every method on the mall at rising density (people per m² of
    /// walkable floor), under social-force and unaware pedestrians.
    Crowd(cmd::experiment::ExpArgs),
    /// Join shard result folders of one experiment (refuses different protocols).
    Merge(cmd::experiment::MergeArgs),
    /// Assemble results/*/table.md into one Markdown report and an HTML page.
    Report(cmd::experiment::ReportArgs),
    /// Write docs/reproduction.md: the paper claim by claim, read from the committed results.
    Reproduction(cmd::experiment::ReproductionArgs),
    /// Write a policy's Q-network as an ONNX file (opset 17: inputs map and state, output q).
    Export(cmd::export::ExportArgs),
    /// Draw one episode of a policy (SVG or PNG): layout, obstacle tracks, path, start, goal.
    Render(cmd::render::RenderArgs),
    /// A ROS 2 node that drives a robot with a policy or planner (docs/ros2.md).
    Ros2(cmd::ros2::Ros2Args),
    /// Inspect and render maps (ROS map_server YAML or Moving AI .map).
    #[command(subcommand)]
    Map(cmd::map::MapCommand),
    /// Grid A* on every query of a Moving AI scenario file, checked against its optimal lengths.
    Plan(cmd::plan::PlanArgs),
    /// Render and check the procedural scenario families.
    #[command(subcommand)]
    Scenario(cmd::scenario::ScenarioCommand),
    /// Describe Q-network models: layers, parameters, FLOPs.
    #[command(subcommand)]
    Model(cmd::model::ModelCommand),
    /// Speed figures against a baseline measured in the same run.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Show or check the resolved configuration.
    #[command(subcommand)]
    Config(cmd::config::ConfigCommand),
}

/// An error caused by the user's input (exit code 2); the message says what and where.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// A [`BadInput`] error with this message.
pub fn bad_input(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}

fn init_tracing(verbose: u8, quiet: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "warn",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("NAV_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}

/// Exit code 2 or 1: the outermost error of ours in the chain decides, through its own
/// `is_input_error` (a bare I/O error or a rejected configuration key is input).
fn is_bad_input(e: &anyhow::Error) -> bool {
    for c in e.chain() {
        let verdict = if c.is::<BadInput>()
            || c.is::<config::KeyError>()
            || c.is::<nav_experiments::config::LoadError>()
            || c.is::<std::io::Error>()
        {
            Some(true)
        } else if let Some(e) = c.downcast_ref::<nav_experiments::error::ExpError>() {
            Some(e.is_input_error())
        } else if let Some(e) = c.downcast_ref::<nav_agents::AgentError>() {
            Some(e.is_input_error())
        } else if let Some(e) = c.downcast_ref::<nav_sim::SimError>() {
            Some(e.is_input_error())
        } else if let Some(e) = c.downcast_ref::<nav_cnn::CnnError>() {
            Some(e.is_input_error())
        } else {
            c.downcast_ref::<nav_grid::GridError>()
                .map(nav_grid::GridError::is_input_error)
        };
        if let Some(v) = verdict {
            return v;
        }
    }
    false
}

fn main() -> ExitCode {
    // Like any Unix filter: a closed pipe (`nav eval ... | head`) ends the process quietly
    // instead of panicking in `println!`.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    init_tracing(cli.verbose, cli.quiet);
    let result =
        config::load_with_profile(cli.profile.as_deref(), cli.config.as_deref(), &cli.sets)
            .map_err(|e| bad_input(format!("{e:#}")))
            .and_then(|cfg| match cli.command {
                Command::Map(c) => cmd::map::run(c, &cfg),
                Command::Config(c) => cmd::config::run(c, &cfg),
                Command::Bench(c) => cmd::bench::run(c, &cfg),
                Command::Model(c) => cmd::model::run(c, &cfg, &cli.sets),
                Command::Scenario(c) => cmd::scenario::run(c, &cfg),
                Command::Plan(a) => cmd::plan::run(a),
                Command::Eval(a) => cmd::eval::run(a, &cfg),
                Command::Render(a) => cmd::render::run(a, &cfg),
                Command::Ros2(a) => cmd::ros2::run(a, &cfg),
                Command::Compare(a) => {
                    cmd::experiment::run(Experiment::Compare, a, &cfg, cli.profile.as_deref())
                }
                Command::Ablation(a) => {
                    cmd::experiment::run(Experiment::Ablation, a, &cfg, cli.profile.as_deref())
                }
                Command::Generalize(a) => {
                    cmd::experiment::run(Experiment::Generalize, a, &cfg, cli.profile.as_deref())
                }
                Command::Convergence(a) => {
                    cmd::experiment::run(Experiment::Convergence, a, &cfg, cli.profile.as_deref())
                }
                Command::Interpret(a) => {
                    cmd::experiment::run(Experiment::Interpret, a, &cfg, cli.profile.as_deref())
                }
                Command::Barn(a) => {
                    cmd::experiment::run(Experiment::Barn, a, &cfg, cli.profile.as_deref())
                }
                Command::Crowd(a) => {
                    cmd::experiment::run(Experiment::Crowd, a, &cfg, cli.profile.as_deref())
                }
                Command::Merge(a) => cmd::experiment::merge(a),
                Command::Report(a) => cmd::experiment::report(a),
                Command::Reproduction(a) => cmd::experiment::reproduction(a),
                Command::Export(a) => cmd::export::run(a, &cfg),
                Command::Train(a) => cmd::train::run(
                    a,
                    &cfg,
                    cli.profile.as_deref(),
                    &cli.sets,
                    cli.config.as_deref(),
                ),
            });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(if is_bad_input(&e) { 2 } else { 1 })
        }
    }
}
