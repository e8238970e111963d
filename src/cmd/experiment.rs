//! `nav compare|ablation|generalize|convergence|interpret`, `nav merge` and `nav report`:
//! thin wrappers over `nav_experiments::suite`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use nav_experiments::runner::Ctx;
use nav_experiments::suite::Experiment;

use crate::config::Config;

/// Arguments shared by the experiments.
#[derive(Debug, Args)]
pub struct ExpArgs {
    /// Result folder (default `results/<experiment>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Folder of trained runs, reused when their configuration matches.
    #[arg(long, default_value = "runs")]
    pub runs: PathBuf,
    /// Run only slice I of N of the evaluation units (`--shard 0/4`); join with `nav merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (units' episodes run in parallel; results do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Train the policies the experiment needs and stop (before sharded evaluation).
    #[arg(long)]
    pub train_only: bool,
    /// Folder of ROS maps (`*.yaml`) to add to `generalize` (e.g. ../shared/data/rosmaps).
    #[arg(long)]
    pub maps: Option<PathBuf>,
    /// `convergence` only: folder of kept training logs (`<run>/metrics.csv`): runs whose
    /// log is there are not trained; runs trained now add theirs (e.g. the committed
    /// `docs/results/2026-12-18-convergence-logs`).
    #[arg(long)]
    pub logs: Option<PathBuf>,
    /// `crowd`, `generalize`, `barn`: the policy to evaluate (e.g.
    /// policies/cnn-dqn.safetensors) instead of training the proposed one under the profile.
    #[arg(long)]
    pub policy: Option<PathBuf>,
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || crate::bad_input(format!("--shard {s}: expected I/N with 0 <= I < N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Runs one experiment.
pub fn run(exp: Experiment, args: ExpArgs, cfg: &Config, profile: Option<&str>) -> Result<()> {
    crate::cmd::train::init_threads(args.threads)?;
    if args.logs.is_some() && exp != Experiment::Convergence {
        return Err(crate::bad_input(format!(
            "--logs is for `nav convergence` (the training logs of Figure 2), not `nav {}`",
            exp.name()
        )));
    }
    if args.policy.is_some()
        && !matches!(
            exp,
            Experiment::Crowd | Experiment::Generalize | Experiment::Barn
        )
    {
        return Err(crate::bad_input(format!(
            "--policy is for `nav crowd`, `generalize` and `barn` (one policy against the baselines), not `nav {}`",
            exp.name()
        )));
    }
    let profile = profile.unwrap_or("default").to_string();
    let shard = match &args.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let ctx = Ctx {
        cfg: cfg.clone(),
        profile,
        out: args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("results").join(exp.name())),
        runs: args.runs.clone(),
        shard,
        commit: env!("NAV_COMMIT").into(),
        train_only: args.train_only,
        logs: args.logs.clone(),
        policy: args.policy.clone(),
    };
    let t0 = std::time::Instant::now();
    let table = nav_experiments::suite::run(&ctx, exp, args.maps.as_deref())
        .with_context(|| format!("experiment {}", exp.name()))?;
    println!("{table}");
    println!(
        "({} in {:.1} s; results in {})",
        exp.name(),
        t0.elapsed().as_secs_f64(),
        ctx.out.display()
    );
    Ok(())
}

/// `nav merge` arguments.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Destination result folder.
    pub dest: PathBuf,
    /// Shard result folders to join into it.
    #[arg(required = true)]
    pub sources: Vec<PathBuf>,
}

/// Runs `nav merge`.
pub fn merge(args: MergeArgs) -> Result<()> {
    let n = nav_experiments::runner::merge(&args.dest, &args.sources)?;
    println!(
        "merged {n} units into {}; rerun the experiment with --out {} to rebuild its table",
        args.dest.display(),
        args.dest.display()
    );
    Ok(())
}

/// `nav report` arguments.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Folder holding the experiments' result folders.
    #[arg(default_value = "results")]
    pub results: PathBuf,
}

/// `nav reproduction`.
#[derive(Debug, clap::Args)]
pub struct ReproductionArgs {
    /// Repository root the result folders are read from.
    #[arg(long, default_value = ".")]
    pub root: PathBuf,
    /// Where to write the page (relative to the current folder).
    #[arg(long, default_value = "docs/reproduction.md")]
    pub out: PathBuf,
    /// Do not write: fail when the page on disk differs from what the results give.
    #[arg(long)]
    pub check: bool,
}

/// Runs `nav reproduction`: `docs/reproduction.md` and the README's headline table.
pub fn reproduction(args: ReproductionArgs) -> Result<()> {
    use nav_experiments::suite::{Sources, headline_table, reproduction_page, with_headline};
    let page = reproduction_page(&args.root, &Sources::default())?;
    let readme_path = args.root.join("README.md");
    let readme = std::fs::read_to_string(&readme_path)
        .with_context(|| format!("reading {}", readme_path.display()))?;
    let readme_new = with_headline(&readme, &headline_table(&args.root)?)?;
    let on_disk = std::fs::read_to_string(&args.out).unwrap_or_default();
    if args.check {
        anyhow::ensure!(
            on_disk == page,
            "{} differs from what the committed results give: run `nav reproduction`",
            args.out.display()
        );
        anyhow::ensure!(
            readme == readme_new,
            "the headline table of {} differs from what the committed results give: run `nav reproduction`",
            readme_path.display()
        );
        println!(
            "{} and {} are up to date",
            args.out.display(),
            readme_path.display()
        );
    } else {
        nav_core::write_atomic(&args.out, page.as_bytes())
            .with_context(|| format!("writing {}", args.out.display()))?;
        nav_core::write_atomic(&readme_path, readme_new.as_bytes())
            .with_context(|| format!("writing {}", readme_path.display()))?;
        println!(
            "wrote {} and the headline table of {}",
            args.out.display(),
            readme_path.display()
        );
    }
    Ok(())
}

/// Runs `nav report`.
pub fn report(args: ReportArgs) -> Result<()> {
    let (md, html) = nav_experiments::suite::report(&args.results)?;
    println!("wrote {} and {}", md.display(), html.display());
    Ok(())
}
