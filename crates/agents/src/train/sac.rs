//! The training loop of a soft actor-critic ([`crate::sac`]): episodes on the training
//! layouts with continuous commands (uniform random ones until `learning_starts` environment
//! steps, then the actor's samples), one update every `train_every` steps once the buffer
//! holds `learning_starts` transitions, validation of the actor's mean action with the shield
//! off every `eval_every` episodes (the best by success rate kept as `best.safetensors`).
//!
//! It shares the DQN's run settings (`[train]`: episodes, layouts, replay size, batch,
//! replay ratio, n-step returns, validation) and its determinism: every draw comes from a
//! ChaCha8 stream of the run's seed and a counter, validation episodes are independent units
//! gathered in seed order. The run folder is the DQN's: `config.toml`, `invocations.csv`,
//! `metrics.csv`, `eval.csv`, `best.safetensors`, `policy.safetensors` and
//! `checkpoints/ep<NNNNN>.safetensors` (actor networks, metadata `agent = "sac"`), and every
//! `checkpoint_every` episodes the resumable state (`checkpoints/state.safetensors`, format
//! `nav-sac-state/1`, [`crate::state::save_sac`]) with the replay buffer beside it, so a
//! resumed run repeats the uninterrupted one bit for bit. `nav train` calls it for
//! `train.agent = "sac"`.

use std::path::Path;
use std::time::Instant;

use nav_cnn::checkpoint;
use nav_sim::{AUX_LEN, Environment, Event};
use rand::Rng;

use super::folder::{self, append_line};
use super::validate::validation_units;
use super::{Progress, RunSpec, STREAM_INIT, TrainSummary};
use crate::error::{AgentError, Result};
use crate::replay::{ObsCodec, SampledBatch};
use crate::sac::{ActionScale, Sac, SacConfig, SacPolicy};
use crate::state;

/// Header of a soft actor-critic's `metrics.csv`.
pub const SAC_METRICS_HEADER: &str =
    "episode,layout,return,length,outcome,alpha,critic_loss,actor_loss,env_steps,grad_steps,wall_s";
/// Header of its `eval.csv`: its validation is the mean action with the shield off, so its
/// rates carry the names the DQN's file gives that pass (`sr_off`, `cr_off`, `timeout_off`).
pub const SAC_EVAL_HEADER: &str = "episode,n,sr_off,cr_off,timeout_off,mean_return,best";

/// Trains a soft actor-critic into the run folder `out` (which must not hold a run) or, with
/// `resume`, continues the run there from its last checkpoint. `sac.gamma` is replaced by
/// `spec.train.gamma`.
pub fn train_sac(
    spec: &RunSpec,
    sac_cfg: &SacConfig,
    out: &Path,
    resume: bool,
    progress: &mut dyn Progress,
) -> Result<TrainSummary> {
    let t = &spec.train;
    t.validate("train")?;
    if t.shield_margin_weight > 0.0 {
        return Err(crate::error::cfg_err(
            "train.shield_margin_weight",
            "the shield-margin loss ranks discrete actions; a soft actor-critic has none (set 0)",
        ));
    }
    if t.crowd_validation > 0 {
        return Err(crate::error::cfg_err(
            "train.crowd_validation",
            "the soft actor-critic validates the network alone only (set 0)",
        ));
    }
    let (family, train_seeds) = super::training_family(spec)?;
    let val_seeds = validation_units(&family, t)?;
    let make_env = super::env_maker(spec, &family, true);
    // Validation measures the network on its own (the DQN's default `best_by = "unshielded"`):
    // with the shield, a policy's commands would be the filter's where they matter most.
    let make_val_env = super::env_maker(spec, &family, false);
    let mut env = make_env()?;
    let scale = ActionScale::for_robot(&spec.sim);
    let cfg = SacConfig {
        gamma: t.gamma as f32,
        ..*sac_cfg
    };
    let mut sac = Sac::new(&spec.model, AUX_LEN, cfg, spec.seed ^ STREAM_INIT)?;
    let files = folder::RunFiles::new(out);
    // One writer per run folder, held until this function returns (on every path).
    let (mut c, _lock) = folder::open(
        &files,
        out,
        &spec.config_toml,
        resume,
        |p| state::load_sac(&mut sac, p),
        (SAC_METRICS_HEADER, SAC_EVAL_HEADER),
    )?;
    let (metrics, eval) = (&files.metrics, &files.eval);
    let codec = ObsCodec::for_local_map(&spec.local_map);
    let mut buffer = folder::replay_buffer(&files, resume, &c, codec, t)?;
    let mut batch = SampledBatch::default();
    progress.start(&c, t.episodes, buffer.memory_bytes());
    let started = Instant::now();
    let wall0 = c.wall_s;
    let (ep0, steps0) = (c.episode, c.env_steps);
    let warmup = t.learning_starts.max(t.batch_size as u64) as usize;
    let meta = |ep: u64| -> Vec<(&'static str, String)> {
        vec![
            (crate::SAC_AGENT_META.0, crate::SAC_AGENT_META.1.into()),
            ("config", spec.config_toml.clone()),
            ("episodes", ep.to_string()),
            ("seed", spec.seed.to_string()),
        ]
    };
    while c.episode < t.episodes {
        let ep = c.episode;
        let (mut rng, layout) =
            super::start_episode(spec, &train_seeds, ep, &mut env, &mut buffer)?;
        let (mut ret, mut length) = (0.0f64, 0u64);
        let (mut closs, mut aloss, mut updates, mut alpha) = (0.0f64, 0.0f64, 0u64, sac.alpha());
        let outcome = loop {
            let y = if c.env_steps < t.learning_starts {
                [
                    rng.random::<f32>() * 2.0 - 1.0,
                    rng.random::<f32>() * 2.0 - 1.0,
                ]
            } else {
                sac.sample_action(env.obs_map(), env.obs_aux(), c.env_steps)
            };
            let (v, w) = scale.command(&y);
            let step = env.step_command(v, w);
            buffer.push_command(
                y,
                step.reward as f32,
                step.terminated,
                step.truncated,
                env.obs_map(),
                env.obs_aux(),
            );
            c.env_steps += 1;
            ret += step.reward;
            length += 1;
            if buffer.len() >= warmup && c.env_steps.is_multiple_of(t.train_every) {
                super::sample_batch(spec, &buffer, c.grad_steps, &mut batch);
                c.grad_steps += 1;
                let s = sac
                    .update(&batch.as_sac_batch(), c.grad_steps)
                    .map_err(|d| AgentError::diverged(out, ep, c.grad_steps, d))?;
                closs += f64::from(s.critic_loss);
                aloss += f64::from(s.actor_loss);
                alpha = s.alpha;
                updates += 1;
            }
            if let Some(e) = step.info.event {
                break e;
            }
        };
        c.episode += 1;
        c.wall_s = wall0 + started.elapsed().as_secs_f64();
        let mean = |x: f64| {
            if updates > 0 {
                x / updates as f64
            } else {
                f64::NAN
            }
        };
        append_line(
            metrics,
            &format!(
                "{ep},{layout},{ret:.6},{length},{},{alpha:.6},{:.6},{:.6},{},{},{:.3}",
                super::outcome_name(outcome),
                mean(closs),
                mean(aloss),
                c.env_steps,
                c.grad_steps,
                c.wall_s
            ),
        )?;
        let last = c.episode == t.episodes;
        if t.eval_every > 0 && (c.episode.is_multiple_of(t.eval_every) || last) {
            let actor = sac.actor.clone();
            let make_policy = || Ok(SacPolicy::new(actor.clone(), scale));
            let recs = nav_sim::run_episodes_tasks(&make_val_env, &make_policy, &val_seeds)?;
            let n = recs.len() as f64;
            let rate = |e: Event| recs.iter().filter(|r| r.event == e).count() as f64 / n;
            let sr = rate(Event::Success);
            let mean_return = recs.iter().map(|r| r.ret).sum::<f64>() / n;
            // Counters start at best_sr = -1: the first validation is always the best so far.
            let is_best = (sr, mean_return) > (c.best_sr, c.best_return);
            if is_best {
                c.best_sr = sr;
                c.best_return = mean_return;
                c.best_episode = c.episode;
                checkpoint::save(&sac.actor, &out.join("best.safetensors"), &meta(c.episode))?;
            }
            append_line(
                eval,
                &format!(
                    "{},{},{sr:.4},{:.4},{:.4},{mean_return:.6},{is_best}",
                    c.episode,
                    recs.len(),
                    rate(Event::Collision),
                    rate(Event::Timeout)
                ),
            )?;
        }
        if c.episode.is_multiple_of(t.checkpoint_every) || last {
            c.wall_s = wall0 + started.elapsed().as_secs_f64();
            let m = meta(c.episode);
            folder::save_checkpoint(&files, out, &sac.actor, &m, t, &buffer, &c, |p| {
                state::save_sac(&sac, &c, &spec.config_toml, p)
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
