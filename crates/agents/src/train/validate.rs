//! Greedy validation: the episodes a training validates on and the greedy runs over them.

use nav_cnn::Network;
use nav_sim::{Event, NavEnv, ScenarioSpec, Subset};

use super::EvalRow;
use crate::agent::GreedyPolicy;
use crate::config::TrainConfig;
use crate::error::Result;

/// Greedy episodes of `net` on `seeds`, split into contiguous chunks run on the rayon pool
/// (each with its own environment and network copy); results come back in seed order, so they
/// do not depend on the thread count.
pub fn evaluate_greedy(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    seeds: &[u64],
) -> Result<Vec<nav_sim::EpisodeRecord>> {
    let make_policy = || Ok(GreedyPolicy::new(net.clone(), "dqn"));
    Ok(nav_sim::run_episodes(make_env, &make_policy, seeds)?)
}

/// [`evaluate_greedy`] over (layout seed, task variant) units.
pub fn evaluate_greedy_tasks(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    units: &[(u64, Option<u64>)],
) -> Result<Vec<nav_sim::EpisodeRecord>> {
    let make_policy = || Ok(GreedyPolicy::new(net.clone(), "dqn"));
    Ok(nav_sim::run_episodes_tasks(make_env, &make_policy, units)?)
}

/// The (layout seed, task variant) units of a training's validation: `train.eval_episodes`
/// episodes over the family's validation layouts, each layout's own task first, then its task
/// variants 1, 2, ... once every layout has been used.
pub(super) fn validation_units(
    family: &ScenarioSpec,
    t: &TrainConfig,
) -> Result<Vec<(u64, Option<u64>)>> {
    let val_layouts: Vec<u64> = family.split.seeds(Subset::Val).collect();
    let val_seeds: Vec<(u64, Option<u64>)> = (0..t.eval_episodes as usize)
        .filter(|_| !val_layouts.is_empty())
        .map(|i| {
            let k = i / val_layouts.len();
            (
                val_layouts[i % val_layouts.len()],
                (k > 0).then_some(k as u64),
            )
        })
        .collect();
    if t.eval_every > 0 && val_seeds.is_empty() {
        return Err(crate::error::cfg_err(
            "train.eval_every",
            format!(
                "family `{}` has no validation seeds (split.val = 0); set eval_every = 0",
                t.scenarios
            ),
        ));
    }
    Ok(val_seeds)
}

/// The environments of one validation pass: with the shield, optionally without it
/// (`train.unshielded_validation`) and optionally among people (`train.crowd_validation`).
pub(super) struct ValidationEnvs<'a> {
    /// The training family, `sim.shield` as configured.
    pub shielded: &'a (dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    /// The same with the shield off.
    pub unshielded: Option<&'a (dyn Fn() -> nav_sim::Result<NavEnv> + Sync)>,
    /// The training family with `train.crowd_validation` people, shield as configured.
    pub crowd: Option<&'a (dyn Fn() -> nav_sim::Result<NavEnv> + Sync)>,
}

/// One validation pass of `net` after `episode` episodes: the units in each environment of
/// `envs`. `best` is left false for the caller to decide.
pub(super) fn validation_pass(
    net: &Network,
    envs: &ValidationEnvs<'_>,
    val_seeds: &[(u64, Option<u64>)],
    episode: u64,
) -> Result<EvalRow> {
    // The same episodes as `evaluate_greedy_tasks`; a large network is read once per
    // step for several of them (`lockstep_width`).
    let run = |make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync)| {
        crate::lockstep::evaluate_greedy_lockstep(
            net,
            &make_env,
            val_seeds,
            crate::lockstep::lockstep_width(net),
        )
    };
    let recs = run(envs.shielded)?;
    let rates = |recs: &[nav_sim::EpisodeRecord]| {
        let n = recs.len() as f64;
        let count = |e: Event| recs.iter().filter(|r| r.event == e).count() as f64 / n;
        [
            count(Event::Success),
            count(Event::Collision),
            count(Event::Timeout),
        ]
    };
    let n = recs.len() as f64;
    let [sr, cr, timeout] = rates(&recs);
    let unshielded = envs.unshielded.map(run).transpose()?.map(|r| rates(&r));
    let crowd = envs.crowd.map(run).transpose()?.map(|r| rates(&r));
    Ok(EvalRow {
        episode,
        n: recs.len() as u64,
        sr,
        cr,
        timeout,
        mean_return: recs.iter().map(|r| r.ret).sum::<f64>() / n,
        mean_length: recs.iter().map(|r| r.steps as f64).sum::<f64>() / n,
        best: false,
        unshielded,
        crowd,
    })
}
