//! `nav train`: trains the CNN-DQN (or any model config) into a run folder, with a progress
//! bar, resumable checkpoints and the learning curve.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use nav_agents::{Counters, EpisodeRow, EvalRow, Progress};
use nav_experiments::plot::{Series, line_chart_svg, moving_average};

use crate::config::Config;

/// `nav train` arguments.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Run name: the folder is `runs/<NAME>` (default `<profile>-seed<SEED>`).
    #[arg(long)]
    pub name: Option<String>,
    /// Run folder (instead of `runs/<NAME>`).
    #[arg(long, conflicts_with = "name")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint (its config.toml is the
    /// configuration; only `--set train.episodes=N` may change it).
    #[arg(long, conflicts_with_all = ["name", "out"])]
    pub resume: Option<PathBuf>,
    /// Master seed (default: the config's `seed`, 42).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (validation episodes run in parallel; results do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The thread pool for `--threads` (the global rayon pool, built once).
pub fn init_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            return Err(crate::bad_input("--threads must be at least 1"));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("building the thread pool")?;
    }
    Ok(())
}

struct Bar {
    bar: ProgressBar,
    recent: Vec<(f64, bool)>,
    start: std::time::Instant,
    steps0: u64,
    tty: bool,
}

impl Progress for Bar {
    fn start(&mut self, from: &Counters, total: u64, replay_bytes: usize) {
        self.bar.set_length(total);
        self.bar.set_position(from.episode);
        self.steps0 = from.env_steps;
        tracing::info!(
            "replay buffer: {:.0} MB preallocated; starting at episode {} of {total}",
            replay_bytes as f64 / 1e6,
            from.episode
        );
    }

    fn episode(&mut self, r: &EpisodeRow) {
        self.recent
            .push((r.ret, r.outcome == nav_sim::Event::Success));
        if self.recent.len() > 20 {
            self.recent.remove(0);
        }
        let n = self.recent.len() as f64;
        let ret = self.recent.iter().map(|x| x.0).sum::<f64>() / n;
        let sr = self.recent.iter().filter(|x| x.1).count() as f64 / n;
        let sps = (r.env_steps - self.steps0) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let msg = format!(
            "{sps:.0} steps/s  ε {:.2}  return(20) {ret:.1}  SR(20) {:.0}%",
            r.epsilon,
            sr * 100.0
        );
        self.bar.set_position(r.episode + 1);
        self.bar.set_message(msg.clone());
        if !self.tty && (r.episode + 1).is_multiple_of(10) {
            tracing::info!("episode {}: {msg}", r.episode + 1);
        }
    }

    fn eval(&mut self, r: &EvalRow) {
        self.bar.suspend(|| {
            tracing::info!(
                "validation after {} episodes: SR {:.0}%  CR {:.0}%  timeout {:.0}%  return {:.1}{}",
                r.episode,
                r.sr * 100.0,
                r.cr * 100.0,
                r.timeout * 100.0,
                r.mean_return,
                if r.best { "  (best so far)" } else { "" }
            )
        });
    }
}

/// Reads `metrics.csv` and draws `curve.svg` (episodic return and its moving average).
pub fn write_curve(run: &Path) -> Result<PathBuf> {
    let csv = run.join("metrics.csv");
    let text =
        std::fs::read_to_string(&csv).with_context(|| format!("reading {}", csv.display()))?;
    let mut pts = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let mut f = line.split(',');
        let ep: f64 = f
            .next()
            .and_then(|s| s.parse().ok())
            .with_context(|| format!("{}:{}: bad episode field", csv.display(), i + 1))?;
        let ret: f64 = f
            .nth(1)
            .and_then(|s| s.parse().ok())
            .with_context(|| format!("{}:{}: bad return field", csv.display(), i + 1))?;
        pts.push((ep + 1.0, ret));
    }
    let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let w = (pts.len() / 20).clamp(5, 50);
    let ma: Vec<(f64, f64)> = pts
        .iter()
        .zip(moving_average(&ys, w))
        .map(|(p, m)| (p.0, m))
        .collect();
    let out = run.join("curve.svg");
    line_chart_svg(
        &out,
        "Episodic return",
        "episode",
        "return",
        &[
            Series {
                label: "return".into(),
                points: pts,
                band: vec![],
                color: 0,
                faint: true,
            },
            Series {
                label: format!("moving average ({w} episodes)"),
                points: ma,
                band: vec![],
                color: 0,
                faint: false,
            },
        ],
    )?;
    Ok(out)
}

/// Runs `nav train`.
pub fn run(
    args: TrainArgs,
    cfg: &Config,
    profile: Option<&str>,
    sets: &[String],
    config_file: Option<&Path>,
) -> Result<()> {
    init_threads(args.threads)?;
    let (cfg, out, resume) = match &args.resume {
        Some(dir) => {
            if profile.is_some() || config_file.is_some() {
                return Err(crate::bad_input(
                    "--resume takes the configuration from the run's config.toml; drop --profile/--config",
                ));
            }
            let file = dir.join("config.toml");
            if !file.is_file() {
                return Err(crate::bad_input(format!(
                    "{}: no config.toml: not a run folder",
                    dir.display()
                )));
            }
            let c = crate::config::load(Some(&file), sets)?;
            (c, dir.clone(), true)
        }
        None => {
            let mut c = cfg.clone();
            if let Some(s) = args.seed {
                c.seed = s;
            }
            let out = match (&args.out, &args.name) {
                (Some(o), _) => o.clone(),
                (None, Some(n)) => PathBuf::from("runs").join(n),
                (None, None) => PathBuf::from("runs").join(format!(
                    "{}-seed{}",
                    profile.unwrap_or("default"),
                    c.seed
                )),
            };
            (c, out, false)
        }
    };
    if args.resume.is_some()
        && let Some(s) = args.seed
        && s != cfg.seed
    {
        return Err(crate::bad_input("--seed cannot change on --resume"));
    }
    let spec = cfg.run_spec()?;
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = ProgressBar::new(cfg.train.episodes);
    if !tty {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} episodes  {msg}")
            .context("progress template")?
            .progress_chars("=> "),
    );
    let mut progress = Bar {
        bar,
        recent: Vec::new(),
        start: std::time::Instant::now(),
        steps0: 0,
        tty,
    };
    tracing::info!("training into {}", out.display());
    let summary = match cfg.train.agent {
        nav_agents::AgentKind::Dqn => nav_agents::train(&spec, &out, resume, &mut progress),
        nav_agents::AgentKind::Sac => {
            let sac = nav_agents::SacConfig::of_run(&cfg.train);
            nav_agents::train_sac(&spec, &sac, &out, resume, &mut progress)
        }
    }
    .with_context(|| format!("training run {}", out.display()))?;
    progress.bar.finish_and_clear();
    let curve = write_curve(&out)?;
    let c = summary.counters;
    println!("run folder      {}", out.display());
    println!(
        "episodes        {} ({} this invocation), {} env steps, {} gradient steps",
        c.episode, summary.episodes_run, c.env_steps, c.grad_steps
    );
    println!(
        "wall time       {:.1} s this invocation ({:.0} env steps/s including training)",
        summary.wall_s,
        summary.env_steps_run as f64 / summary.wall_s.max(1e-9)
    );
    println!(
        "kernels         {} (recorded in invocations.csv: the bits depend on it)",
        summary.kernels_isa
    );
    if c.best_sr >= 0.0 {
        // The score of train.best_by (the SAC validates the network alone).
        let what = match (cfg.train.agent, cfg.train.best_by) {
            (nav_agents::AgentKind::Sac, _) => "SR, network alone",
            (_, nav_agents::BestBy::Shielded) => "SR, shield on",
            (_, nav_agents::BestBy::Unshielded) => "SR, network alone",
            (_, nav_agents::BestBy::UnshieldedAndCrowd) => "lower of the SR alone and among people",
        };
        println!(
            "best validation {:.1}% ({what}) after episode {} -> {}",
            c.best_sr * 100.0,
            c.best_episode,
            out.join("best.safetensors").display()
        );
    }
    println!("curve           {}", curve.display());
    Ok(())
}
