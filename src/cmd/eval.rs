//! `nav eval`: runs a policy (the trained DQN, A* or DWA) on a scenario split and reports the
//! metrics of `docs/metrics.md` with 95% confidence intervals, per-episode CSV, a summary and
//! the protocol it was measured under.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
pub use nav_experiments::eval::{
    Method, Protocol, Split, measure, policy_factory, run_method_tasks, summary_lines,
    write_atomic, write_episodes_csv,
};

use crate::config::Config;

/// Which controller (command-line spelling of [`Method`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// A trained Q-network acting greedily (`--policy FILE`).
    Dqn,
    /// Global A* + regulated pure pursuit + replanning.
    Astar,
    /// The Dynamic Window Approach.
    Dwa,
    /// Model Predictive Path Integral control (Nav2's critics; continuous commands).
    Mppi,
    /// Uniformly random actions.
    Random,
    /// Never moves: how often the moving obstacles alone cause a collision.
    Stand,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Dqn => Method::Dqn,
            MethodArg::Astar => Method::Astar,
            MethodArg::Dwa => Method::Dwa,
            MethodArg::Mppi => Method::Mppi,
            MethodArg::Random => Method::Random,
            MethodArg::Stand => Method::Stand,
        }
    }
}

/// Which seeds (command-line spelling of [`Split`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    /// Training seeds.
    Train,
    /// Validation seeds.
    Val,
    /// Test seeds (the default).
    Test,
}

impl From<SplitArg> for Split {
    fn from(m: SplitArg) -> Self {
        match m {
            SplitArg::Train => Split::Train,
            SplitArg::Val => Split::Val,
            SplitArg::Test => Split::Test,
        }
    }
}

/// `nav eval` arguments.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Controller to evaluate.
    #[arg(long, value_enum, default_value_t = MethodArg::Dqn)]
    pub method: MethodArg,
    /// Trained policy checkpoint (safetensors), for `--method dqn`: a DQN's Q-network or a soft
    /// actor-critic's actor (metadata `agent = "sac"`).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Scenario family (warehouse, office, factory, mall, a family TOML, or a map file).
    #[arg(long, default_value = "warehouse")]
    pub scenarios: String,
    /// Seed split of the family.
    #[arg(long, value_enum, default_value_t = SplitArg::Test)]
    pub split: SplitArg,
    /// Episodes: the first N seeds of the split.
    #[arg(short, default_value_t = 100)]
    pub n: u64,
    /// Episodes per seed: the layout's own start and goal, then task variants 1, 2, ... (a
    /// larger validation set from the same layouts; variant-major order in episodes.csv).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub tasks: u64,
    /// Output folder (default `results/eval/<method>-<scenarios>-<split>`, `sac-...` for a
    /// soft actor-critic's policy).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every episode as a ROS 2 bag (MCAP) in this folder, `seed-<seed>.mcap`
    /// (`seed-<seed>-task-<t>.mcap` for task variants); the episodes are run again one by
    /// one for it, with the same commands.
    #[arg(long, value_name = "DIR")]
    pub mcap: Option<PathBuf>,
    /// Also write `commands.csv`: every (v, ω) command of every episode, exactly.
    #[arg(long)]
    pub commands: bool,
    /// Worker threads (episodes run in parallel; metrics other than latency do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `nav eval`.
pub fn run(args: EvalArgs, cfg: &Config) -> Result<()> {
    crate::cmd::train::init_threads(args.threads)?;
    let (method, split): (Method, Split) = (args.method.into(), args.split.into());
    let spec = crate::cmd::scenario::load(&args.scenarios)?;
    let seeds: Vec<u64> = spec
        .split
        .seeds(split.subset())
        .take(args.n as usize)
        .collect();
    if seeds.is_empty() {
        return Err(crate::bad_input(format!(
            "{}: the {} split has no seeds",
            args.scenarios,
            split.name()
        )));
    }
    let family = Path::new(&args.scenarios)
        .file_stem()
        .map_or(args.scenarios.clone(), |s| s.to_string_lossy().into_owned());
    let label = method_label(method, args.policy.as_deref())?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("results/eval").join(format!("{label}-{family}-{}", split.name()))
    });
    let t0 = std::time::Instant::now();
    let units = nav_experiments::eval::task_units(&seeds, args.tasks);
    let records = run_method_tasks(method, args.policy.as_deref(), cfg, &spec, &units)?;
    let wall = t0.elapsed().as_secs_f64();
    let (m, s) = measure(&records, cfg);
    write_episodes_csv(&out.join("episodes.csv"), &m)?;
    if args.commands {
        nav_experiments::eval::write_commands_csv(&out.join("commands.csv"), &units, &records)?;
    }
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&s)?.as_bytes(),
    )?;
    let protocol = Protocol::new(
        cfg,
        &args.scenarios,
        split.name(),
        seeds,
        env!("NAV_COMMIT"),
    )
    .with_tasks(args.tasks);
    write_atomic(
        &out.join("protocol.json"),
        serde_json::to_string_pretty(&protocol)?.as_bytes(),
    )?;
    if let Some(dir) = &args.mcap {
        write_bags(
            dir,
            method,
            args.policy.as_deref(),
            cfg,
            &spec,
            &units,
            &records,
        )?;
    }
    for l in summary_lines(label, &s) {
        println!("{l}");
    }
    println!(
        "  ({} episodes in {wall:.1} s on {} threads; latency measured with them running)",
        records.len(),
        rayon::current_num_threads()
    );
    println!("wrote {}", out.display());
    Ok(())
}

/// The name a method's results are shown under: the method's own, but `sac` for a policy
/// whose checkpoint metadata says `agent = "sac"` (`--method dqn` runs any learned policy).
fn method_label(method: Method, policy: Option<&Path>) -> Result<&'static str> {
    if let (Method::Dqn, Some(p)) = (method, policy) {
        let ck = nav_cnn::checkpoint::load(p)
            .with_context(|| format!("reading the policy {}", p.display()))?;
        if nav_agents::is_sac_actor(&ck.metadata) {
            return Ok("sac");
        }
    }
    Ok(method.name())
}

/// Runs every unit again, recording it as a bag in `dir`; each must repeat its evaluated
/// episode command for command.
fn write_bags(
    dir: &Path,
    method: Method,
    policy: Option<&Path>,
    cfg: &Config,
    spec: &nav_sim::ScenarioSpec,
    units: &[(u64, Option<u64>)],
    records: &[nav_sim::EpisodeRecord],
) -> Result<()> {
    let factory = policy_factory(method, policy, cfg)?;
    for (&(seed, task), want) in units.iter().zip(records) {
        let mut env = nav_sim::NavEnv::new(
            cfg.sim.clone(),
            spec.clone(),
            cfg.lidar,
            cfg.local_map.clone(),
        )?;
        let mut p = factory()?;
        let name = match task {
            Some(t) => format!("seed-{seed}-task-{t}.mcap"),
            None => format!("seed-{seed}.mcap"),
        };
        let path = dir.join(name);
        let got = nav_ros2::bag::record_episode(
            &mut env,
            p.as_mut(),
            (seed, task),
            &cfg.local_map,
            &path,
        )?;
        if got.commands != want.commands {
            return Err(anyhow::anyhow!(
                "{}: the recorded episode differs from the evaluated one (a nondeterministic policy?)",
                path.display()
            ));
        }
    }
    println!("wrote {} bags in {}", units.len(), dir.display());
    Ok(())
}
