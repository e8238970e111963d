//! The training loop of `nav train`: ε-greedy episodes on the training layouts, a gradient step
//! every `train_every` environment steps once the buffer holds `learning_starts` transitions,
//! greedy validation every `eval_every` episodes (the best by success rate is kept), and a
//! checkpoint every `checkpoint_every` episodes.
//!
//! Determinism: every random draw comes from a ChaCha8 stream derived from the run's seed and
//! a counter (episode index for layout choice and exploration, gradient-step index for replay
//! sampling), the networks run their products on one thread, and validation episodes are
//! independent units whose results are gathered in seed order. So the same configuration and
//! seed give the same `metrics.csv` (bar the wall-time column) whatever the thread count.
//!
//! Run folder: `config.toml`, `metrics.csv` (one row per episode, appended and flushed as each
//! ends), `eval.csv`, `checkpoints/state.safetensors` (resumable state, see [`crate::state`]),
//! `checkpoints/ep<NNNNN>.safetensors` (the policy at each checkpoint), `policy.safetensors`
//! (the last policy), `best.safetensors` (best validation success rate) and `invocations.csv`
//! (one row per `train` call: start time, crate version, the kernels' instruction-set level,
//! threads, the episode it began at). The level is recorded because the bits of a training
//! depend on it: the same seed trains other weights under AVX2 than under AVX-512, so a resume
//! under another level than the previous call's is warned about.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nav_cnn::{ModelConfig, checkpoint};
use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::{Environment, Event, NavEnv, ScenarioSpec, SimConfig, Subset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::agent::Agent;
use crate::config::TrainConfig;
use crate::error::{AgentError, Result};
use crate::replay::{ObsCodec, ReplayBuffer, SampledBatch};
use crate::state::{self, Counters};

mod folder;
pub mod quality;
mod rows;
pub mod sac;
mod validate;

pub use folder::INVOCATIONS_HEADER;
use folder::append_line;
pub use rows::{
    EVAL_HEADER, EVAL_HEADER_UNSHIELDED, EpisodeRow, EvalRow, METRICS_HEADER, eval_header,
    outcome_name,
};
pub use validate::{evaluate_greedy, evaluate_greedy_tasks};

const STREAM_EPISODE: u64 = 0x0E75_0DE5_0000_0001;
const STREAM_SAMPLE: u64 = 0x5A3F_1E00_0000_0002;
const STREAM_INIT: u64 = 0x1417_0000_0000_0003;
const STREAM_MIRROR: u64 = 0x4D12_2020_0000_0004;
const STREAM_CROWD: u64 = 0xC40D_0000_0000_0005;

/// Everything a training run is made of.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Master seed.
    pub seed: u64,
    /// Simulator settings (the reward mode picks composite or plain).
    pub sim: SimConfig,
    /// Lidar geometry.
    pub lidar: ScanGeometry,
    /// Local map tensor.
    pub local_map: LocalMapConfig,
    /// Q-network description (its `aux_inputs` is set by the agent).
    pub model: ModelConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// The resolved configuration as TOML, written to `config.toml` and into checkpoints.
    pub config_toml: String,
}

/// Receives progress as the run goes (the CLI draws a progress bar).
pub trait Progress {
    /// Called once before the first episode, with the counters the run starts from and the
    /// replay buffer's size in bytes.
    fn start(&mut self, _from: &Counters, _total_episodes: u64, _replay_bytes: usize) {}
    /// Called after each episode.
    fn episode(&mut self, _row: &EpisodeRow) {}
    /// Called after each validation pass.
    fn eval(&mut self, _row: &EvalRow) {}
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Default)]
pub struct Silent;
impl Progress for Silent {}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Final counters.
    pub counters: Counters,
    /// The run folder.
    pub out: PathBuf,
    /// Episodes run in this invocation.
    pub episodes_run: u64,
    /// Wall time of this invocation, seconds.
    pub wall_s: f64,
    /// Environment steps of this invocation.
    pub env_steps_run: u64,
    /// Instruction-set level of the network kernels (`scalar`, `avx2`, `avx512`): a training's
    /// bits depend on it.
    pub kernels_isa: &'static str,
}

/// Starts training episode `ep`: its layout and task drawn from the episode stream (and, with
/// `train.crowd_training`, its number of people from its own stream), the
/// environment reset to them and the buffer's episode begun. Returns the stream (exploration
/// draws from it next) and the layout.
fn start_episode(
    spec: &RunSpec,
    train_seeds: &std::ops::Range<u64>,
    ep: u64,
    env: &mut NavEnv,
    buffer: &mut crate::replay::ReplayBuffer,
) -> Result<(ChaCha8Rng, u64)> {
    let [lo, hi] = spec.train.crowd_training;
    if hi > 0 {
        let mut crng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_CROWD);
        crng.set_stream(ep);
        env.set_pedestrians(crng.random_range(lo..=hi))?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_EPISODE);
    rng.set_stream(ep);
    let layout = train_seeds.start + rng.random_range(0..train_seeds.end - train_seeds.start);
    // The task variant is drawn after the layout, so a run without random tasks keeps the
    // episode stream it always had.
    let task = spec.train.random_tasks.then(|| rng.random::<u64>() >> 1);
    env.reset_task(layout, task)?;
    buffer.begin_episode(env.obs_map(), env.obs_aux());
    Ok((rng, layout))
}

/// Draws gradient step `grad_step`'s mini-batch from `buffer` into `batch`: its own stream of
/// the run's seed, so that a resumed run draws what an uninterrupted one would.
pub(crate) fn sample_batch(
    spec: &RunSpec,
    buffer: &ReplayBuffer,
    grad_step: u64,
    batch: &mut SampledBatch,
) {
    let t = &spec.train;
    let mut srng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_SAMPLE);
    srng.set_stream(grad_step);
    buffer.sample(&mut srng, t.batch_size, t.n_step, t.gamma as f32, batch);
}

/// The training family of `spec` (`train.scenarios`) and its training seeds; an error naming
/// the key when it has none.
pub(crate) fn training_family(spec: &RunSpec) -> Result<(ScenarioSpec, std::ops::Range<u64>)> {
    let t = &spec.train;
    let family = ScenarioSpec::load(&t.scenarios)?;
    let train_seeds = family.split.seeds(Subset::Train);
    if train_seeds.is_empty() {
        return Err(crate::error::cfg_err(
            "train.scenarios",
            format!(
                "family `{}` has no training seeds (split.train = 0)",
                t.scenarios
            ),
        ));
    }
    Ok((family, train_seeds))
}

/// Makes environments of `family` under `spec`'s configuration, with `sim.shield` as
/// configured when `shielded`, else with the shield off (the network on its own).
pub(crate) fn env_maker<'a>(
    spec: &'a RunSpec,
    family: &'a ScenarioSpec,
    shielded: bool,
) -> impl Fn() -> nav_sim::Result<NavEnv> + Sync + 'a {
    move || {
        let mut sim = spec.sim.clone();
        if !shielded {
            sim.shield.horizon = 0.0;
        }
        NavEnv::new(sim, family.clone(), spec.lidar, spec.local_map.clone())
    }
}

/// The score of a validation pass that `train.best_by` compares, as (primary, secondary);
/// the mean return breaks a tie of both. A pass that lacks the rule's columns (the config
/// check refuses such runs) falls back to the shielded success rate.
pub(crate) fn selection_score(best_by: crate::config::BestBy, ev: &EvalRow) -> (f64, f64) {
    use crate::config::BestBy;
    match (best_by, ev.unshielded, ev.crowd) {
        (BestBy::Unshielded, Some([off, _, _]), _) => (off, ev.sr),
        (BestBy::UnshieldedAndCrowd, Some([off, _, _]), Some([crowd, _, _])) => {
            (off.min(crowd), off + crowd)
        }
        _ => (ev.sr, 0.0),
    }
}

/// Trains (or, with `resume`, continues training) into the run folder `out`.
pub fn train(
    spec: &RunSpec,
    out: &Path,
    resume: bool,
    progress: &mut dyn Progress,
) -> Result<TrainSummary> {
    let t = &spec.train;
    t.validate("train")?;
    if t.shield_margin_weight > 0.0 && !spec.sim.shield.enabled() {
        return Err(crate::error::cfg_err(
            "train.shield_margin_weight",
            "the shield-margin loss labels actions with sim.shield, which is off \
             (sim.shield.horizon = 0)",
        ));
    }
    let (family, train_seeds) = training_family(spec)?;
    let val_seeds = validate::validation_units(&family, t)?;
    let make_env = env_maker(spec, &family, true);
    let make_env_unshielded = env_maker(spec, &family, false);
    // The crowd pass: the training family's layouts with train.crowd_validation people.
    let mut crowd_family = family.clone();
    crowd_family.obstacles.pedestrians = t.crowd_validation;
    let make_env_crowd = env_maker(spec, &crowd_family, true);
    let val_envs = validate::ValidationEnvs {
        shielded: &make_env,
        unshielded: t.unshielded_validation.then_some(&make_env_unshielded as _),
        crowd: (t.crowd_validation > 0).then_some(&make_env_crowd as _),
    };
    let mut env = make_env()?;
    let na = env.num_actions();
    let mut agent = Agent::new(&spec.model, t, spec.seed ^ STREAM_INIT)?;
    if agent.online.output_len() != na {
        return Err(crate::error::cfg_err(
            "model.layers",
            format!(
                "the network has {} outputs but the action set has {na} actions",
                agent.online.output_len()
            ),
        ));
    }
    let files = folder::RunFiles::new(out);
    let eval_header = rows::eval_header(t.unshielded_validation, t.crowd_validation > 0);
    // One writer per run folder, held until this function returns (on every path).
    let (mut c, _lock) = folder::open(
        &files,
        out,
        &spec.config_toml,
        resume,
        |p| state::load(&mut agent, p),
        (rows::METRICS_HEADER, &eval_header),
    )?;
    let codec = ObsCodec::for_local_map(&spec.local_map);
    let mut buffer = folder::replay_buffer(&files, resume, &c, codec, t)?;
    let mut batch = SampledBatch::default();
    let mirror = if t.mirror_probability > 0.0 {
        Some(crate::replay::Mirror::new(&spec.sim, &spec.local_map)?)
    } else {
        None
    };
    // The filter of the acting policy: validation (GreedyPolicy) always applies sim.shield;
    // training's own greedy actions only with train.shield_acting.
    let mut shield = nav_sim::Shield::new(if t.shield_acting {
        spec.sim.shield.clone()
    } else {
        nav_sim::ShieldConfig {
            horizon: 0.0,
            ..spec.sim.shield.clone()
        }
    });
    // The labeller of the shield-margin loss: sim.shield's own settings, whether or not
    // training acts through it.
    let mut labeller =
        (t.shield_margin_weight > 0.0).then(|| nav_sim::Shield::new(spec.sim.shield.clone()));
    progress.start(&c, t.episodes, buffer.memory_bytes());
    let started = Instant::now();
    let wall0 = c.wall_s;
    let (ep0, steps0) = (c.episode, c.env_steps);
    let warmup = t.learning_starts.max(t.batch_size as u64) as usize;
    let meta = |ep: u64| -> Vec<(&'static str, String)> {
        vec![
            ("config", spec.config_toml.clone()),
            ("episodes", ep.to_string()),
            ("seed", spec.seed.to_string()),
        ]
    };

    while c.episode < t.episodes {
        let ep = c.episode;
        let (mut rng, layout) = start_episode(spec, &train_seeds, ep, &mut env, &mut buffer)?;
        let mut row = EpisodeRow {
            episode: ep,
            layout,
            ret: 0.0,
            length: 0,
            outcome: Event::Timeout,
            r_dist: 0.0,
            r_col: 0.0,
            r_smooth: 0.0,
            r_terminal: 0.0,
            epsilon: 0.0,
            loss: f64::NAN,
            env_steps: 0,
            grad_steps: 0,
            wall_s: 0.0,
        };
        let (mut loss_sum, mut loss_n) = (0.0f64, 0u64);
        loop {
            let eps = t.epsilon.at(c.env_steps);
            let a = if rng.random::<f64>() < eps {
                rng.random_range(0..na)
            } else {
                agent.greedy_shielded(&env, &mut shield)
            };
            let verdicts = labeller.as_mut().map_or(0, |l| l.unsafe_actions(&env));
            let step = env.step(a);
            buffer.push_labelled(
                a,
                step.reward as f32,
                step.terminated,
                step.truncated,
                verdicts,
                env.obs_map(),
                env.obs_aux(),
            );
            c.env_steps += 1;
            row.ret += step.reward;
            row.length += 1;
            row.r_dist += step.info.terms.dist;
            row.r_col += step.info.terms.col;
            row.r_smooth += step.info.terms.smooth;
            row.r_terminal += step.info.terms.terminal;
            row.epsilon = eps;
            if buffer.len() >= warmup && c.env_steps.is_multiple_of(t.train_every) {
                sample_batch(spec, &buffer, c.grad_steps, &mut batch);
                if let Some(m) = &mirror {
                    // Its own stream, so that a run without mirroring keeps its samples.
                    let mut mrng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_MIRROR);
                    mrng.set_stream(c.grad_steps);
                    for row in 0..t.batch_size {
                        if mrng.random::<f64>() < t.mirror_probability {
                            m.apply(&mut batch, row);
                        }
                    }
                }
                c.grad_steps += 1;
                let loss = agent
                    .train_step(&batch, c.grad_steps)
                    .map_err(|d| AgentError::diverged(out, ep, c.grad_steps, d))?;
                loss_sum += f64::from(loss);
                loss_n += 1;
            }
            if let Some(e) = step.info.event {
                row.outcome = e;
                break;
            }
        }
        c.episode += 1;
        c.wall_s = wall0 + started.elapsed().as_secs_f64();
        row.loss = if loss_n > 0 {
            loss_sum / loss_n as f64
        } else {
            f64::NAN
        };
        row.env_steps = c.env_steps;
        row.grad_steps = c.grad_steps;
        row.wall_s = c.wall_s;
        append_line(&files.metrics, &row.csv())?;
        progress.episode(&row);

        let last = c.episode == t.episodes;
        if t.eval_every > 0 && (c.episode.is_multiple_of(t.eval_every) || last) {
            let mut ev =
                validate::validation_pass(&agent.online, &val_envs, &val_seeds, c.episode)?;
            // Compared lexicographically: (primary, secondary), then the mean return.
            let score = selection_score(t.best_by, &ev);
            let best = (c.best_sr, c.best_sr2);
            if score > best || (score == best && ev.mean_return > c.best_return) {
                ev.best = true;
                c.best_sr = score.0;
                c.best_sr2 = score.1;
                c.best_return = ev.mean_return;
                c.best_episode = c.episode;
                checkpoint::save(
                    &agent.online,
                    &out.join("best.safetensors"),
                    &meta(c.episode),
                )?;
            }
            append_line(&files.eval, &ev.csv())?;
            progress.eval(&ev);
        }
        if c.episode.is_multiple_of(t.checkpoint_every) || last {
            c.wall_s = wall0 + started.elapsed().as_secs_f64();
            let m = meta(c.episode);
            folder::save_checkpoint(&files, out, &agent.online, &m, t, &buffer, &c, |p| {
                state::save(&agent, &c, &spec.config_toml, p)
            })?;
        }
    }
    Ok(TrainSummary {
        counters: c,
        out: out.into(),
        episodes_run: c.episode - ep0,
        wall_s: started.elapsed().as_secs_f64(),
        env_steps_run: c.env_steps - steps0,
        kernels_isa: nav_cnn::simd::isa().name(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BestBy;

    fn row(sr: f64, off: f64, crowd: f64) -> EvalRow {
        EvalRow {
            episode: 50,
            n: 100,
            sr,
            cr: 0.0,
            timeout: 1.0 - sr,
            mean_return: 0.0,
            mean_length: 100.0,
            best: false,
            unshielded: Some([off, 0.0, 1.0 - off]),
            crowd: Some([crowd, 0.0, 1.0 - crowd]),
        }
    }

    #[test]
    fn each_rule_ranks_the_passes_by_its_own_columns() {
        // A: alone 0.89, crowd 0.82; B: alone 0.84, crowd 0.85 (two checkpoints of one run).
        let (a, b) = (row(0.98, 0.89, 0.82), row(0.97, 0.84, 0.85));
        let s = |by, r: &EvalRow| selection_score(by, r);
        assert!(s(BestBy::Shielded, &a) > s(BestBy::Shielded, &b));
        assert!(s(BestBy::Unshielded, &a) > s(BestBy::Unshielded, &b));
        assert!(s(BestBy::UnshieldedAndCrowd, &b) > s(BestBy::UnshieldedAndCrowd, &a));
        assert_eq!(s(BestBy::UnshieldedAndCrowd, &b), (0.84, 0.84 + 0.85));
        // Equal minimum: the sum decides.
        let c = row(0.97, 0.84, 0.90);
        assert!(s(BestBy::UnshieldedAndCrowd, &c) > s(BestBy::UnshieldedAndCrowd, &b));
        // Without the crowd column the shielded success rate is all there is.
        let mut d = row(0.9, 0.8, 0.7);
        d.crowd = None;
        assert_eq!(s(BestBy::UnshieldedAndCrowd, &d), (0.9, 0.0));
    }
}
