//! The DQN agent: an online and a target Q-network built from a nav-cnn model description, Adam,
//! and the TD step of paper eq. 7-8 (through `nav_cnn::qstep`, the same code the benchmarks
//! time). Also the greedy policy that `nav eval` runs.

use nav_cnn::qstep::{Batch, StepConfig};
use nav_cnn::{Adam, ModelConfig, Network, margin_loss, q_loss};
use nav_sim::{AUX_LEN, Environment, Policy, Shield};

use crate::config::TrainConfig;
use crate::error::{Divergence, Result, cfg_err};
use crate::replay::SampledBatch;

/// The model description an agent uses: `model` with `aux_inputs` set to the simulator's
/// low-dimensional state ([`AUX_LEN`]). A model that already sets another non-zero value is
/// an error, since the environment cannot feed it.
pub fn agent_model(model: &ModelConfig) -> Result<ModelConfig> {
    if model.aux_inputs != 0 && model.aux_inputs != AUX_LEN {
        return Err(cfg_err(
            "model.aux_inputs",
            format!(
                "{} but the environment provides {AUX_LEN} low-dimensional values (0 sets it automatically)",
                model.aux_inputs
            ),
        ));
    }
    let mut m = model.clone();
    m.aux_inputs = AUX_LEN;
    Ok(m)
}

/// Index of the largest value (the first one on ties; NaN never wins).
pub fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in q.iter().enumerate() {
        if v > q[best] || q[best].is_nan() {
            best = i;
        }
    }
    best
}

/// Online and target networks, optimiser and step settings.
#[derive(Debug, Clone)]
pub struct Agent {
    /// The network being trained (and acting).
    pub online: Network,
    /// The target network θ⁻ of eq. 7.
    pub target: Network,
    /// Adam state of the online network.
    pub adam: Adam,
    step_cfg: StepConfig,
    /// Copies of (online, target) for shards 1.. of the batch. Their parameters are made
    /// equal to the primaries' before a step that runs the shards in parallel; a step on one
    /// thread runs every shard on the primaries and uses the replicas only to hold gradients.
    replicas: Vec<(Network, Network)>,
    /// The primaries' online (`.0`) and target (`.1`) parameters changed since they were
    /// last copied into the replicas.
    replicas_stale: (bool, bool),
    /// Whether a step on one thread runs every shard on the primaries (the default).
    one_thread_path: bool,
    scratch: Vec<ShardScratch>,
    hard_every: u64,
    tau: f32,
    /// (weight, margin) of the shield-margin loss (`train.shield_margin_weight`), when on.
    margin: Option<(f32, f32)>,
}

#[derive(Debug, Default, Clone)]
struct ShardScratch {
    q_next: Vec<f32>,
    q_next_online: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
}

/// The gradient of one shard (rows `lo..hi` of a batch of `n`) accumulated into `online`'s
/// gradients, scaled so that the shards' gradients sum to the whole batch's mean-loss
/// gradient. Returns the shard's share of the mean loss.
#[allow(clippy::too_many_arguments)]
fn shard_grad(
    online: &mut Network,
    target: &mut Network,
    b: &Batch<'_>,
    discount: &[f32],
    unsafe_actions: &[u64],
    lo: usize,
    hi: usize,
    n: usize,
    cfg: &StepConfig,
    margin: Option<(f32, f32)>,
    s: &mut ShardScratch,
) -> f64 {
    let k = hi - lo;
    let (m, a) = (online.input_len(), online.config().aux_inputs);
    let na = online.output_len();
    let (obs, aux) = (&b.obs[lo * m..hi * m], &b.obs_aux[lo * a..hi * a]);
    let (nobs, naux) = (&b.next_obs[lo * m..hi * m], &b.next_aux[lo * a..hi * a]);
    let (r, disc) = (&b.rewards[lo..hi], &discount[lo..hi]);
    s.q_next.clear();
    s.q_next.extend_from_slice(target.infer(nobs, naux, k));
    s.y.resize(k, 0.0);
    if cfg.double_dqn {
        s.q_next_online.clear();
        s.q_next_online
            .extend_from_slice(online.infer(nobs, naux, k));
        for i in 0..k {
            let best = argmax(&s.q_next_online[i * na..(i + 1) * na]);
            let q = s.q_next[i * na + best];
            s.y[i] = r[i] + disc[i] * q;
        }
    } else {
        // Eq. 7 with the per-sample bootstrap discount (γ^m for m-step returns, 0 for a
        // terminal state): `td_targets` with γ = 1 on pre-discounted maxima would do the same.
        for i in 0..k {
            let best = s.q_next[i * na..(i + 1) * na]
                .iter()
                .copied()
                .fold(f32::NEG_INFINITY, f32::max);
            s.y[i] = r[i] + disc[i] * best;
        }
    }
    let q = online.forward(obs, aux, k);
    s.dq.resize(q.len(), 0.0);
    let mut loss = q_loss(q, &b.actions[lo..hi], &s.y, na, cfg.loss, &mut s.dq);
    // A batch without verdicts (built by hand, not sampled) has no margin term.
    if let (Some((weight, m)), Some(rejected)) = (margin, unsafe_actions.get(lo..hi)) {
        loss += margin_loss(q, rejected, na, m, weight, &mut s.dq);
    }
    // The losses average over the shard's k rows; the batch mean averages over n.
    let w = k as f32 / n as f32;
    s.dq.iter_mut().for_each(|g| *g *= w);
    online.backward_fresh(&s.dq);
    f64::from(loss) * f64::from(w)
}

impl Agent {
    /// A fresh agent: online network initialised from `seed`, target a copy of it. The batch
    /// of each gradient step is split into `train.grad_shards` fixed shards whose gradients
    /// are computed in parallel (rayon) and summed in shard order, so the result depends on
    /// the shard count but not on the number of threads.
    pub fn new(model: &ModelConfig, train: &TrainConfig, seed: u64) -> Result<Self> {
        let model = agent_model(model)?;
        let online = Network::new(&model, seed)?;
        let mut target = Network::new(&model, seed)?;
        target.copy_params_from(&online);
        let adam = Adam::new(train.adam, &online.param_sizes());
        let shards = train.grad_shards.max(1);
        let replicas = (1..shards)
            .map(|_| (online.clone(), target.clone()))
            .collect();
        Ok(Self {
            online,
            target,
            adam,
            replicas,
            replicas_stale: (false, false),
            one_thread_path: true,
            scratch: vec![ShardScratch::default(); shards],
            step_cfg: StepConfig {
                gamma: train.gamma as f32,
                loss: train.loss_kind(),
                grad_clip: (train.grad_clip > 0.0).then_some(train.grad_clip as f32),
                double_dqn: train.double_dqn,
            },
            hard_every: train.target_update,
            tau: train.tau as f32,
            margin: (train.shield_margin_weight > 0.0).then_some((
                train.shield_margin_weight as f32,
                train.shield_margin as f32,
            )),
        })
    }

    /// The greedy action of the online network for one observation.
    pub fn greedy(&mut self, map: &[f32], aux: &[f32]) -> usize {
        argmax(self.online.infer(map, aux, 1))
    }

    /// The greedy action for the environment's current observation, through `shield` when
    /// it is on (the action the agent executes in training).
    pub fn greedy_shielded(&mut self, env: &dyn Environment, shield: &mut Shield) -> usize {
        let q = self.online.infer(env.obs_map(), env.obs_aux(), 1);
        if shield.config().enabled() {
            shield.choose(env, q)
        } else {
            argmax(q)
        }
    }

    /// One gradient step on `batch`; then the target update due after `grad_steps` steps
    /// (counting this one). Returns the loss, or, when the loss (so a Q-value or a target) or
    /// the gradient is not finite, a [`Divergence`] before any parameter changes: the networks
    /// stay as they were after the last good step.
    pub fn train_step(
        &mut self,
        batch: &SampledBatch,
        grad_steps: u64,
    ) -> std::result::Result<f32, Divergence> {
        use rayon::prelude::*;
        let b = batch.as_batch();
        let n = b.actions.len();
        let shards = (self.replicas.len() + 1).min(n.max(1));
        let cfg = self.step_cfg;
        let margin = self.margin;
        let range = |i: usize| (i * n / shards, (i + 1) * n / shards);
        let one_thread = self.one_thread_path && rayon::current_num_threads() == 1;
        let losses: Vec<f64> = if shards == 1 || one_thread {
            // One thread: every shard on the primaries (whose parameters every replica would
            // only copy), shards 1.. first, each one's gradients then swapped into its
            // replica, shard 0 last. The same gradients in the same places as the parallel
            // branch, without copying the online parameters into each replica every step
            // (for the MLP, 17 MiB read and written a step).
            let mut losses = vec![0.0; shards];
            for i in (1..shards).chain(0..1) {
                let (lo, hi) = range(i);
                let s = &mut self.scratch[i];
                losses[i] = shard_grad(
                    &mut self.online,
                    &mut self.target,
                    &b,
                    &batch.discount,
                    &batch.unsafe_actions,
                    lo,
                    hi,
                    n,
                    &cfg,
                    margin,
                    s,
                );
                if i > 0 {
                    self.online.swap_grads(&mut self.replicas[i - 1].0);
                }
            }
            losses
        } else {
            self.refresh_replicas();
            let mut units: Vec<(&mut Network, &mut Network, &mut ShardScratch, usize, usize)> =
                Vec::with_capacity(shards);
            let mut nets = std::iter::once((&mut self.online, &mut self.target))
                .chain(self.replicas.iter_mut().map(|(o, t)| (o, t)));
            for (i, s) in self.scratch.iter_mut().enumerate().take(shards) {
                let (o, t) = nets.next().expect("one replica per shard");
                let (lo, hi) = range(i);
                units.push((o, t, s, lo, hi));
            }
            units
                .par_iter_mut()
                .map(|(o, t, s, lo, hi)| {
                    shard_grad(
                        o,
                        t,
                        &b,
                        &batch.discount,
                        &batch.unsafe_actions,
                        *lo,
                        *hi,
                        n,
                        &cfg,
                        margin,
                        s,
                    )
                })
                .collect()
        };
        let loss = losses.iter().sum::<f64>() as f32;
        if !loss.is_finite() {
            return Err(Divergence {
                what: "TD loss",
                value: loss,
            });
        }
        // Sum the replicas' gradients into the primary, in shard order, and take the norm of
        // the sum in the same pass.
        let reps: Vec<&Network> = self
            .replicas
            .iter()
            .take(shards - 1)
            .map(|(o, _)| o)
            .collect();
        let norm = self.online.sum_grads_norm(&reps);
        if !norm.is_finite() {
            return Err(Divergence {
                what: "gradient norm",
                value: norm,
            });
        }
        if let Some(c) = cfg.grad_clip {
            self.online.clip_grads(norm, c);
        }
        self.online.adam_step(&mut self.adam);
        let target_changed = if self.hard_every > 0 {
            let due = grad_steps.is_multiple_of(self.hard_every);
            if due {
                self.target.copy_params_from(&self.online);
            }
            due
        } else {
            self.target.polyak_from(&self.online, self.tau);
            true
        };
        // The replicas are refreshed before the next parallel step, the target copies only
        // when the target changed (every `target_update` steps by default).
        self.replicas_stale.0 = true;
        self.replicas_stale.1 |= target_changed;
        Ok(loss)
    }

    /// With `false`, a step on one thread runs its shards as a parallel step does, each on
    /// its own replica whose parameters are copied from the primaries first (the step
    /// before 2026-12-18). The same bits either way; for benchmarks (`nav bench cnn`).
    pub fn set_one_thread_path(&mut self, on: bool) {
        self.one_thread_path = on;
    }

    /// Makes the replicas equal to the primaries again (after loading a state).
    pub fn sync_replicas(&mut self) {
        self.replicas_stale = (true, true);
        self.refresh_replicas();
    }

    /// Copies the primaries' parameters that changed since the last copy into the replicas.
    fn refresh_replicas(&mut self) {
        let (online, target) = self.replicas_stale;
        for (o, t) in &mut self.replicas {
            if online {
                o.copy_params_from(&self.online);
            }
            if target {
                t.copy_params_from(&self.target);
            }
        }
        self.replicas_stale = (false, false);
    }
}

/// A Q-network acting greedily (what `nav eval --method dqn` runs), through the safety
/// filter of the environment's configuration (`sim.shield`; off by default) when it is on.
#[derive(Debug, Clone)]
pub struct GreedyPolicy {
    net: Network,
    name: String,
    shield: Shield,
}

/// Whether `net` (a policy named `name`) fits `env`: its input takes the environment's map and
/// aux values, and it has one output per action.
pub(crate) fn fits(net: &Network, name: &str, env: &dyn Environment) -> nav_sim::Result<()> {
    let (map, aux) = (env.obs_map().len(), env.obs_aux().len());
    let cfg = net.config();
    if net.input_len() != map || cfg.aux_inputs != aux {
        return Err(nav_sim::SimError::Policy {
            policy: name.to_string(),
            reason: format!(
                "the network takes {} map values and {} aux values, the environment gives {map} and {aux}",
                net.input_len(),
                cfg.aux_inputs
            ),
        });
    }
    if net.output_len() != env.num_actions() {
        return Err(nav_sim::SimError::Policy {
            policy: name.to_string(),
            reason: format!(
                "the network has {} outputs, the environment {} actions",
                net.output_len(),
                env.num_actions()
            ),
        });
    }
    Ok(())
}

impl GreedyPolicy {
    /// Wraps a trained network; `name` appears in tables.
    pub fn new(net: Network, name: impl Into<String>) -> Self {
        Self {
            net,
            name: name.into(),
            shield: Shield::default(),
        }
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The network, mutably (activation capture reads its buffers after a forward).
    pub fn network_mut(&mut self) -> &mut Network {
        &mut self.net
    }
}

impl Policy for GreedyPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        fits(&self.net, &self.name, env)?;
        if self.shield.config() != &env.config().shield {
            self.shield = Shield::new(env.config().shield.clone());
        }
        Ok(())
    }

    fn act(&mut self, env: &dyn Environment) -> usize {
        let q = self.net.infer(env.obs_map(), env.obs_aux(), 1);
        let a = if self.shield.config().enabled() {
            self.shield.choose(env, q)
        } else {
            argmax(q)
        };
        tracing::trace!(pose = ?env.robot().map(|r| r.pose), action = a, argmax = argmax(q), q = ?q, "greedy action");
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_first_max_and_nan() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 2.0]), 1);
        assert_eq!(argmax(&[f32::NAN, 0.5, 0.2]), 1);
        assert_eq!(argmax(&[0.0]), 0);
    }
}
