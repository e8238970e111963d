//! The paper's experiments: `compare` (Table 1), `ablation` (Table 2), `generalize`
//! (Table 3), `convergence` (Figure 2), `interpret` (Figure 3), and the report that lays
//! them out beside the paper's numbers.

mod ablation;
mod barn;
mod compare;
mod convergence;
mod crowd;
mod generalize;
mod interpret;
mod report;
mod reproduction;

use ablation::ablation;
use compare::compare;
use convergence::convergence;
use crowd::crowd;
pub use crowd::{DENSITIES, mean_walkable_area};
use generalize::generalize;
use interpret::interpret;
pub use report::report;
pub use reproduction::{
    CLAIMS, Claim, HEADLINE_BEGIN, HEADLINE_END, Sources, headline_table, reproduction_page,
    with_headline,
};

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nav_cnn::{LayerSpec, ModelConfig};
use nav_sim::{Environment, NavEnv, Policy, RewardMode, Subset};

use crate::config::Config;
use crate::error::{ExpError, Result, io};
use crate::eval::{Method, Protocol, write_atomic};
use crate::metrics::{
    EpisodeMetrics, Estimate, estimate, holm, ks_exact_p, ks_two_sample, mcnemar_exact,
    paired_t_test, summarize,
};
use crate::plot::{Series, line_chart_svg};
use crate::runner::{Ctx, UnitResult, Variant, chunked, ensure_all, run_units, write_protocol};

/// The experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Experiment {
    /// Table 1: A*, DWA, standard DQN, CNN-DQN on the warehouse test layouts.
    Compare,
    /// Table 2: Model A, Model B, full, 3x3-only, 5x5-only.
    Ablation,
    /// Table 3: the warehouse policy on office, factory, mall (and real maps).
    Generalize,
    /// Figure 2: learning curves of standard DQN and CNN-DQN over seeds, KS test.
    Convergence,
    /// Figure 3: branch activations against obstacle distance.
    Interpret,
    /// Every method on the 300 BARN worlds, for our robot and a Jackal-sized one (issue 17).
    Barn,
    /// The crowd benchmark: every method on the mall at rising density, both pedestrian models.
    Crowd,
}

impl Experiment {
    /// Lower-case name (the subcommand and the default result folder).
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Compare => "compare",
            Experiment::Ablation => "ablation",
            Experiment::Generalize => "generalize",
            Experiment::Convergence => "convergence",
            Experiment::Interpret => "interpret",
            Experiment::Barn => "barn",
            Experiment::Crowd => "crowd",
        }
    }
}

#[derive(serde::Deserialize)]
struct ModelFile {
    model: ModelConfig,
}

/// A model description shipped in `configs/models/` (`mlp`, `single_3x3`, `single_5x5`).
pub fn shipped_model(name: &str) -> Result<ModelConfig> {
    let text = match name {
        "mlp" => include_str!("../../configs/models/mlp.toml"),
        "single_3x3" => include_str!("../../configs/models/single_3x3.toml"),
        "single_5x5" => include_str!("../../configs/models/single_5x5.toml"),
        other => return Err(ExpError::UnknownModel(other.into())),
    };
    let f: ModelFile = toml::from_str(text).map_err(|e| ExpError::Format {
        path: format!("configs/models/{name}.toml").into(),
        reason: e.to_string(),
    })?;
    Ok(f.model)
}

/// The paper's Table 1 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE1: &str = "The paper's Table 1 (Gazebo, n = 100): A* SR 78.4 ± 4.1, APL 12.1 ± 0.5, CR 8.2 ± 1.5, PL 45 ± 8 ms; DWA 82.1 ± 3.6 / 14.5 ± 1.2 / 12.4 ± 2.1 / 18 ± 3 ms; Standard DQN 75.6 ± 5.2 / 15.3 ± 1.8 / 18.5 ± 3.4 / 22 ± 4 ms; CNN-DQN 93.8 ± 2.5 / 12.8 ± 0.9 / 4.1 ± 1.2 / 25 ± 3 ms.";

/// The paper's Table 2 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE2: &str = "The paper's Table 2: Model A SR 81.2 ± 3.8, PL 21 ± 3 ms, MAVV 0.85 ± 0.2; Model B 91.5 ± 2.9 / 24 ± 2 / 1.84 ± 0.3; full 93.8 ± 2.5 / 25 ± 3 / 0.62 ± 0.1 (3x3-only and 5x5-only are not in the paper).";

/// The paper's Table 3 as quoted under our table (checked against `shared/paper.md` by a test).
pub const PAPER_TABLE3: &str = "The paper's Table 3: static office SR 95.2 ± 1.8, APL 14.2 ± 0.6, CR 2.1 ± 0.5; dynamic factory 89.7 ± 3.1 / 15.5 ± 1.1 / 5.4 ± 1.3; crowded mall 84.5 ± 4.2 / 17.8 ± 1.6 / 9.8 ± 2.1.";

/// The paper's Figure 2 claims (section 4.3) as quoted under our convergence table (checked
/// against `shared/paper.md` by a test).
pub const PAPER_FIGURE2: &str = "The paper: CNN-DQN plateaus near episode 800 with a dip around 300; the standard DQN fluctuates; KS p < 0.01.";

/// The paper's three statements on Figure 3 (section 4.5), which `nav interpret` tests one by
/// one with the distances of [`PAPER_FIGURE3_M`] (checked against `shared/paper.md` by a test).
pub const PAPER_FIGURE3: [&str; 3] = [
    "3x3: pronounced increase of activation at about 0.6-1.0 m",
    "5x5: consistently high activation plateau beyond 1.5 m",
    "both: activation drops sharply to near zero below 0.5 m",
];

/// The obstacle distances (m) of the paper's Figure 3 statements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figure3Distances {
    /// The 3x3 branch's activation peak lies in `[peak.0, peak.1)` m.
    pub peak: (f64, f64),
    /// The 5x5 branch plateaus beyond this distance (m).
    pub plateau: f64,
    /// Both branches are near zero below this distance (m).
    pub cold: f64,
}

/// The distances of [`PAPER_FIGURE3`], in the order the statements give them.
pub const PAPER_FIGURE3_M: Figure3Distances = Figure3Distances {
    peak: (0.6, 1.0),
    plateau: 1.5,
    cold: 0.5,
};

/// The proposed method: the configuration as given (multi-scale CNN, composite reward).
pub fn proposed(cfg: &Config) -> Variant {
    Variant {
        name: "cnn-dqn".into(),
        cfg: cfg.clone(),
    }
}

/// The policy an experiment of one policy against the baselines evaluates: `--policy` when
/// given, else the proposed method's `best.safetensors`, trained first if `runs` lacks it.
pub(crate) fn proposed_policy(ctx: &Ctx) -> Result<PathBuf> {
    match &ctx.policy {
        Some(p) => Ok(p.clone()),
        None => Ok(ensure_all(&[proposed(&ctx.cfg)], &ctx.runs)?[0].join("best.safetensors")),
    }
}

/// The standard DQN of Table 1: MLP on the flattened grid, plain reward (without the default's
/// time cost and shield-margin loss, which are not part of a standard DQN).
pub fn standard(cfg: &Config) -> Result<Variant> {
    let mut c = cfg.clone();
    c.model = shipped_model("mlp")?;
    c.sim.reward.mode = RewardMode::Plain;
    // The standard DQN learns from its reward alone: no time cost, no shield labels.
    c.sim.reward.time_cost = 0.0;
    c.train.shield_margin_weight = 0.0;
    Ok(Variant {
        name: "mlp-dqn-plain".into(),
        cfg: c,
    })
}

fn with_model(cfg: &Config, name: &str, model: &str) -> Result<Variant> {
    let mut c = cfg.clone();
    c.model = shipped_model(model)?;
    Ok(Variant {
        name: name.into(),
        cfg: c,
    })
}

pub(crate) fn pct(e: Estimate) -> String {
    format!("{:.1}", e.scaled(100.0))
}

fn pval(p: f64) -> String {
    if p.is_nan() {
        "–".into()
    } else if p < 1e-4 {
        "< 1e-4".into()
    } else {
        format!("{p:.4}")
    }
}

/// Results of one label, in seed order.
fn rows<'a>(
    units: &'a [UnitResult],
    label: &str,
    group: &str,
) -> (Vec<&'a crate::metrics::EpisodeMetrics>, Vec<f64>) {
    let mut eps: Vec<&crate::metrics::EpisodeMetrics> = Vec::new();
    let mut dec = Vec::new();
    let mut us: Vec<&UnitResult> = units
        .iter()
        .filter(|u| u.label == label && u.group == group)
        .collect();
    us.sort_by_key(|u| u.seeds.first().copied().unwrap_or(0));
    for u in us {
        eps.extend(u.episodes.iter());
        dec.extend(u.decision_us.iter().map(|&x| f64::from(x) / 1000.0));
    }
    (eps, dec)
}

fn summarize_sr(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// One row's per-episode success against a reference row's, on the same seeds.
struct Paired {
    /// SR of the row minus the reference's, percentage points.
    diff_pp: f64,
    /// Paired t-test p (the paper's test).
    t_p: f64,
    /// Exact McNemar test: episodes only this row succeeded in, only the reference did, p.
    mcnemar: Option<(usize, usize, f64)>,
    /// The McNemar p with Holm's correction over the rows compared.
    holm_p: f64,
}

impl Paired {
    /// The five table cells, `| ... |` without the leading bar.
    fn cells(&self) -> String {
        let (diff, disc) = match self.mcnemar {
            Some((a, b, _)) => (format!("{:+.1}", self.diff_pp), format!("{a} / {b}")),
            None => ("–".into(), "–".into()),
        };
        format!(
            " {diff} | {} | {disc} | {} | {} |",
            pval(self.t_p),
            pval(self.mcnemar.map_or(f64::NAN, |m| m.2)),
            pval(self.holm_p)
        )
    }
}

/// Each of `labels` against `reference` in `group`: SR difference, paired t-test, exact
/// McNemar test and Holm's correction over the rows compared. The reference row, and a row
/// whose episode count differs from the reference's (an incomplete run), are not compared.
fn paired_success(
    units: &[UnitResult],
    labels: &[&str],
    reference: &str,
    group: &str,
) -> Vec<Paired> {
    let ok = |e: &&EpisodeMetrics| e.outcome == nav_sim::Event::Success;
    let (r, _) = rows(units, reference, group);
    let r_ok: Vec<bool> = r.iter().map(ok).collect();
    let r_sr: Vec<f64> = r_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
    let mut out: Vec<Paired> = labels
        .iter()
        .map(|&label| {
            let (eps, _) = rows(units, label, group);
            let x_ok: Vec<bool> = eps.iter().map(ok).collect();
            let x_sr: Vec<f64> = x_ok.iter().map(|&b| f64::from(u8::from(b))).collect();
            if label == reference || x_sr.len() != r_sr.len() || x_sr.is_empty() {
                return Paired {
                    diff_pp: f64::NAN,
                    t_p: f64::NAN,
                    mcnemar: None,
                    holm_p: f64::NAN,
                };
            }
            Paired {
                diff_pp: 100.0 * (summarize_sr(&x_sr) - summarize_sr(&r_sr)),
                t_p: paired_t_test(&r_sr, &x_sr),
                mcnemar: Some(mcnemar_exact(&x_ok, &r_ok)),
                holm_p: f64::NAN,
            }
        })
        .collect();
    let adjusted = holm(
        &out.iter()
            .map(|p| p.mcnemar.map_or(f64::NAN, |m| m.2))
            .collect::<Vec<_>>(),
    );
    for (p, h) in out.iter_mut().zip(adjusted) {
        p.holm_p = h;
    }
    out
}

/// The episodes of one label (seed order) and their summary.
pub(crate) fn summary_of<'a>(
    units: &'a [UnitResult],
    label: &str,
    group: &str,
) -> (
    Vec<&'a crate::metrics::EpisodeMetrics>,
    crate::metrics::Summary,
) {
    let (eps, dec) = rows(units, label, group);
    let owned: Vec<_> = eps.iter().map(|e| (*e).clone()).collect();
    let s = summarize(&owned, &dec);
    (eps, s)
}

fn test_seeds(family: &str, n: usize) -> Result<Vec<u64>> {
    let spec = crate::runner::load_family(family)?;
    Ok(spec.split.seeds(Subset::Test).take(n).collect())
}

/// How the learned rows of an experiment of one policy against the baselines (BARN, the crowd
/// sweep, generalisation) are shown: `CNN-DQN`, or `CNN-SAC` for a soft actor-critic's actor
/// (checkpoint metadata `agent = "sac"`, or `train.agent = "sac"` for a policy the experiment
/// trains). Only what is written is renamed (tables, results' keys, legends, CSV columns); the
/// units keep their labels (`CNN-DQN`, `CNN-DQN (no shield)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Learned {
    name: &'static str,
}

impl Learned {
    /// The unit label of the learned rows, whatever the agent.
    pub(crate) const UNIT: &'static str = "CNN-DQN";

    /// The learned rows' name for the policy under test of `ctx`.
    pub(crate) fn of(ctx: &Ctx) -> Result<Self> {
        let sac = match &ctx.policy {
            Some(p) => nav_agents::is_sac_actor(&nav_cnn::checkpoint::load(p)?.metadata),
            None => ctx.cfg.train.agent == nav_agents::AgentKind::Sac,
        };
        Ok(Self {
            name: if sac { "CNN-SAC" } else { Self::UNIT },
        })
    }

    /// The name shown: `CNN-DQN` or `CNN-SAC`.
    pub(crate) fn name(self) -> &'static str {
        self.name
    }

    /// What unit label `label` is shown as: a learned row's label (`CNN-DQN`, `CNN-DQN (no
    /// shield)`) with the agent's name, any other label unchanged.
    pub(crate) fn show(self, label: &str) -> String {
        match label.strip_prefix(Self::UNIT) {
            Some(rest) if rest.is_empty() || rest.starts_with(' ') => {
                format!("{}{rest}", self.name)
            }
            _ => label.to_string(),
        }
    }
}

/// Writes an experiment's `table.md`, `experiment.json` and `results.json`.
pub(crate) fn finish(
    ctx: &Ctx,
    exp: Experiment,
    table: &str,
    json: &serde_json::Value,
) -> Result<String> {
    write_atomic(&ctx.out.join("table.md"), table.as_bytes())?;
    let info = serde_json::json!({"experiment": exp.name(), "profile": ctx.profile.as_str(), "commit": ctx.commit});
    write_atomic(
        &ctx.out.join("experiment.json"),
        info.to_string().as_bytes(),
    )?;
    let results = serde_json::to_string_pretty(json).map_err(|e| ExpError::Serialize {
        what: "results.json",
        reason: e.to_string(),
    })?;
    write_atomic(&ctx.out.join("results.json"), results.as_bytes())?;
    Ok(table.to_string())
}

pub(crate) fn header(ctx: &Ctx, exp: Experiment, what: &str) -> String {
    format!(
        "# {} ({})\n\n{what}\n\nProfile `{}`, seed {}, commit `{}`. Moving obstacles: {}. Mean ± 95% CI (t-interval) over {}.\n\n",
        exp.name(),
        match exp {
            Experiment::Compare => "paper Table 1",
            Experiment::Ablation => "paper Table 2",
            Experiment::Generalize => "paper Table 3",
            Experiment::Convergence => "paper Figure 2",
            Experiment::Interpret => "paper Figure 3",
            Experiment::Barn => "the BARN benchmark, not in the paper",
            Experiment::Crowd => "a density sweep, not in the paper",
        },
        ctx.profile.as_str(),
        ctx.cfg.seed,
        ctx.commit,
        match ctx.cfg.sim.episode.movers {
            nav_sim::MoverMode::Reactive => {
                "reactive (`sim.episode.movers`: they react to the robot, so methods share the initial states, not the whole motion)"
            }
            nav_sim::MoverMode::Replayed => {
                "replayed (`sim.episode.movers`: they ignore the robot, so every method meets exactly the same motion)"
            }
        },
        match exp {
            Experiment::Convergence => "seeds (one value per seed and episode)",
            _ => "episodes",
        }
    )
}

pub(crate) fn incomplete(done: usize, total: usize) -> String {
    if done < total {
        format!(
            "\n**Incomplete: {done} of {total} units finished** (other shards, or rerun to resume).\n"
        )
    } else {
        String::new()
    }
}

/// Runs (or resumes) an experiment and returns its Markdown table.
pub fn run(ctx: &Ctx, exp: Experiment, maps: Option<&Path>) -> Result<String> {
    std::fs::create_dir_all(&ctx.out).map_err(io(&ctx.out))?;
    match exp {
        Experiment::Compare => compare(ctx),
        Experiment::Ablation => ablation(ctx),
        Experiment::Generalize => generalize(ctx, maps),
        Experiment::Convergence => convergence(ctx),
        Experiment::Interpret => interpret(ctx),
        Experiment::Barn => barn::barn(ctx),
        Experiment::Crowd => crowd(ctx),
    }
}

#[cfg(test)]
mod learned_tests {
    use super::Learned;

    #[test]
    fn only_the_learned_rows_are_renamed() {
        let sac = Learned { name: "CNN-SAC" };
        assert_eq!(sac.show("CNN-DQN"), "CNN-SAC");
        assert_eq!(sac.show("CNN-DQN (no shield)"), "CNN-SAC (no shield)");
        for other in ["A*", "DWA", "MPPI", "Stand", "Standard DQN", "CNN-DQNx"] {
            assert_eq!(sac.show(other), other);
        }
        let dqn = Learned {
            name: Learned::UNIT,
        };
        assert_eq!(dqn.show("CNN-DQN (no shield)"), "CNN-DQN (no shield)");
        assert_eq!(dqn.name(), "CNN-DQN");
    }
}
