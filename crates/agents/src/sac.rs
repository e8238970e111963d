//! Soft actor-critic (Haarnoja et al. 2018, "Soft Actor-Critic: Off-Policy Maximum Entropy
//! Deep Reinforcement Learning with a Stochastic Actor"), with the automatic entropy
//! temperature of the follow-up paper ("Soft Actor-Critic Algorithms and Applications",
//! 2018, §5): twin Q critics with Polyak-averaged target copies, a tanh-squashed Gaussian
//! actor (`nav_cnn::squash`), and the temperature α learned so that the policy's entropy
//! stays near a target (−d for d action dimensions, as in that paper).
//!
//! Networks: the actor and each critic are separate networks built from the same model
//! description (the multi-scale CNN of the DQN by default), so the encoder is not shared
//! (Stable-Baselines3's default for SAC, `share_features_extractor=False`). The actor's last
//! linear layer outputs 2·d values, the means then the log standard deviations of the
//! pre-squash Gaussian; a critic's outputs one value and takes the action as d more
//! auxiliary inputs after the simulator's low-dimensional state, so the actor's gradient
//! reaches the action through `Network::aux_grad_into`.
//!
//! Actions live in (−1, 1)^d, what the critics see; [`ActionScale`] maps them affinely to a
//! command (v in [v_min, v_max], ω in [−ω_max, ω_max]) for the environment.
//!
//! One update ([`Sac::update`]) follows Stable-Baselines3's order: the temperature used is the
//! one before this step's temperature update; the critics step on
//! `y = r + discount · (min_i Q'_i(s', a') − α log π(a'|s'))` with `a' ~ π(·|s')`; the actor
//! steps on `mean(α log π(ã|s) − min_i Q_i(s, ã))` through the critics as they are after their
//! step, `ã` the reparameterised sample drawn before it; then the targets move by τ. The noise
//! of update k comes from a ChaCha8 stream of the agent's seed and k, and the noise of an
//! exploring action from another stream of the seed and the caller's step counter, so a run
//! resumed from saved networks draws what it would have drawn (nothing random is kept).
//!
//! Parallelism: each pair of twin passes (the targets' forwards, the critics' forward and
//! backward, their forwards and backward-to-action for the actor, their Adam and Polyak steps)
//! runs as two rayon tasks, each network on its own; the losses are summed in one order after
//! both, so an update gives the same bits on one thread or two.

use nav_cnn::squash;
use nav_cnn::{Adam, AdamConfig, LayerSpec, ModelConfig, Network};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Divergence, Result, cfg_err};

/// Action dimensions of the differential-drive robot: (v, ω).
pub const ACTION_DIM: usize = 2;

/// The checkpoint metadata entry (key, value) that marks a soft actor-critic's actor, which
/// `train_sac` writes into every checkpoint it saves.
pub const SAC_AGENT_META: (&str, &str) = ("agent", "sac");

/// Whether checkpoint `metadata` is that of a soft actor-critic's actor (its network then
/// outputs a squashed Gaussian, not Q-values).
pub fn is_sac_actor(metadata: &std::collections::HashMap<String, String>) -> bool {
    metadata.get(SAC_AGENT_META.0).map(String::as_str) == Some(SAC_AGENT_META.1)
}

const STREAM_UPDATE: u64 = 0x0055_AC00_0000_0001;
const STREAM_ACT: u64 = 0x0055_AC00_0000_0002;

/// Settings of a soft actor-critic (SB3's defaults where the papers leave a choice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacConfig {
    /// Discount γ of one step.
    pub gamma: f32,
    /// Polyak rate τ of the target critics (0.005).
    pub tau: f32,
    /// Adam of the actor, the critics and the temperature (lr 3e-4).
    pub adam: AdamConfig,
    /// α at the start (1.0).
    pub init_alpha: f32,
    /// Whether α is learned (true); false keeps `init_alpha`.
    pub learn_alpha: bool,
    /// Target entropy of the automatic temperature, nats (−d).
    pub target_entropy: f32,
}

impl SacConfig {
    /// The update's settings of a run: `[train.sac]` with γ and the other Adam settings of
    /// `[train]`.
    pub fn of_run(train: &crate::config::TrainConfig) -> Self {
        let s = &train.sac;
        Self {
            gamma: train.gamma as f32,
            tau: s.tau as f32,
            adam: AdamConfig {
                lr: s.lr as f32,
                ..train.adam
            },
            init_alpha: s.init_alpha as f32,
            learn_alpha: s.learn_alpha,
            target_entropy: s.target_entropy as f32,
        }
    }
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            tau: 0.005,
            adam: AdamConfig {
                lr: 3e-4,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
                weight_decay: 0.0,
            },
            init_alpha: 1.0,
            learn_alpha: true,
            target_entropy: -(ACTION_DIM as f32),
        }
    }
}

/// The affine map from a squashed action in (−1, 1)² to a command (v m/s, ω rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionScale {
    /// Slowest linear speed, m/s (0, or negative when every method may reverse).
    pub v_min: f64,
    /// Fastest linear speed, m/s.
    pub v_max: f64,
    /// Largest turn rate magnitude, rad/s.
    pub w_max: f64,
}

impl ActionScale {
    /// The robot's limits: v in [0, v_max] (the simulator does not reverse), ω in ±ω_max.
    pub fn for_robot(sim: &nav_sim::SimConfig) -> Self {
        Self {
            v_min: 0.0,
            v_max: sim.robot.v_max,
            w_max: sim.robot.omega_max,
        }
    }

    /// The command of action `y` (two values in [−1, 1]).
    pub fn command(&self, y: &[f32]) -> (f64, f64) {
        let (a, b) = (f64::from(y[0]), f64::from(y[1]));
        let v = self.v_min + (a + 1.0) * 0.5 * (self.v_max - self.v_min);
        (v, b * self.w_max)
    }

    /// [`ActionScale::command`] as `scale·y + offset` per component: `(scale, offset)`, for
    /// an exported actor (`Network::to_onnx_squashed`).
    pub fn affine(&self) -> ([f32; ACTION_DIM], [f32; ACTION_DIM]) {
        let half = 0.5 * (self.v_max - self.v_min);
        (
            [half as f32, self.w_max as f32],
            [(self.v_min + half) as f32, 0.0],
        )
    }

    /// The action of command (v, ω), clamped to [−1, 1] (the inverse of [`ActionScale::command`]).
    pub fn action(&self, v: f64, w: f64) -> [f32; 2] {
        let a = 2.0 * (v - self.v_min) / (self.v_max - self.v_min) - 1.0;
        let b = w / self.w_max;
        [a.clamp(-1.0, 1.0) as f32, b.clamp(-1.0, 1.0) as f32]
    }
}

/// A batch of transitions with continuous actions, as an update reads it. Row-major; `n`
/// rows, `m` map values and `a` low-dimensional values a row.
#[derive(Debug, Clone, Copy)]
pub struct SacBatch<'a> {
    /// Observations, n x m.
    pub obs: &'a [f32],
    /// Low-dimensional state of the observations, n x a.
    pub obs_aux: &'a [f32],
    /// Next observations, n x m.
    pub next_obs: &'a [f32],
    /// Low-dimensional state of the next observations, n x a.
    pub next_aux: &'a [f32],
    /// Actions taken, n x [`ACTION_DIM`], in [−1, 1].
    pub actions: &'a [f32],
    /// Rewards (an m-step return where the replay made one).
    pub rewards: &'a [f32],
    /// Discount of the bootstrap term: γ^m, 0 after a terminal state (a timeout bootstraps).
    pub discount: &'a [f32],
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacStats {
    /// Mean over both critics of 0.5·mean((Q − y)²).
    pub critic_loss: f32,
    /// mean(α log π(ã|s) − min Q(s, ã)).
    pub actor_loss: f32,
    /// α used in this update.
    pub alpha: f32,
    /// Mean log π(ã|s) of the batch (minus the entropy estimate), nats.
    pub log_prob: f32,
}

/// The actor's and a critic's model descriptions from one description whose last layer is
/// linear: the actor outputs 2·d values, a critic one, and takes `aux` + d auxiliary inputs.
pub fn sac_models(model: &ModelConfig, aux: usize) -> Result<(ModelConfig, ModelConfig)> {
    if !matches!(model.layers.last(), Some(LayerSpec::Linear { .. })) {
        return Err(cfg_err(
            "model.layers",
            "soft actor-critic needs a model that ends in a linear layer (its outputs are \
             replaced: 2·d for the actor, 1 for a critic)",
        ));
    }
    let last = model.layers.len() - 1;
    let mut actor = model.clone();
    actor.aux_inputs = aux;
    actor.layers[last] = LayerSpec::Linear {
        out: 2 * ACTION_DIM,
    };
    let mut critic = model.clone();
    critic.aux_inputs = aux + ACTION_DIM;
    critic.layers[last] = LayerSpec::Linear { out: 1 };
    Ok((actor, critic))
}

/// Two independent standard-normal values (Box-Muller on two uniforms of `rng`).
fn normal_pair(rng: &mut ChaCha8Rng) -> (f32, f32) {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let t = std::f64::consts::TAU * u2;
    ((r * t.cos()) as f32, (r * t.sin()) as f32)
}

#[derive(Debug, Default, Clone)]
struct Scratch {
    eps: Vec<f32>,
    eps_next: Vec<f32>,
    head: Vec<f32>,
    y: Vec<f32>,
    logp: Vec<f32>,
    y_next: Vec<f32>,
    logp_next: Vec<f32>,
    caux: Vec<f32>,
    q_next: [Vec<f32>; 2],
    target: Vec<f32>,
    /// Per critic: ∂L/∂Q of the batch rows, and (critic step) the TD errors Q − y.
    dq: [Vec<f32>; 2],
    err: [Vec<f32>; 2],
    q_pi: [Vec<f32>; 2],
    da: [Vec<f32>; 2],
    dhead: Vec<f32>,
}

/// A soft actor-critic: the actor, twin critics, their targets, optimisers and temperature.
#[derive(Debug, Clone)]
pub struct Sac {
    /// The policy network: means and log standard deviations of the pre-squash Gaussian.
    pub actor: Network,
    /// The twin critics Q₁, Q₂.
    pub critics: [Network; 2],
    /// Their Polyak-averaged targets.
    pub targets: [Network; 2],
    /// Adam of the actor.
    pub adam_actor: Adam,
    /// Adam of each critic.
    pub adam_critics: [Adam; 2],
    /// log α.
    pub log_alpha: f32,
    /// Adam of log α.
    pub adam_alpha: Adam,
    /// Settings.
    pub cfg: SacConfig,
    /// The seed of the noise streams.
    noise_seed: u64,
    s: Scratch,
}

/// Lengths of one row: map values, low-dimensional values.
fn row_lens(actor: &Network) -> (usize, usize) {
    (actor.input_len(), actor.config().aux_inputs)
}

impl Sac {
    /// A fresh agent for observations of `model`'s input and `aux` low-dimensional values:
    /// actor and critics initialised from streams of `seed`, targets copies of the critics.
    pub fn new(model: &ModelConfig, aux: usize, cfg: SacConfig, seed: u64) -> Result<Self> {
        for (name, v) in [
            ("gamma", cfg.gamma),
            ("tau", cfg.tau),
            ("init_alpha", cfg.init_alpha),
            ("target_entropy", cfg.target_entropy),
        ] {
            if !v.is_finite() {
                return Err(cfg_err(format!("sac.{name}"), format!("{v} is not finite")));
            }
        }
        if !(cfg.tau > 0.0 && cfg.tau <= 1.0) {
            return Err(cfg_err("sac.tau", format!("{} is not in (0, 1]", cfg.tau)));
        }
        if cfg.init_alpha <= 0.0 {
            return Err(cfg_err(
                "sac.init_alpha",
                format!("{} is not positive", cfg.init_alpha),
            ));
        }
        let (am, cm) = sac_models(model, aux)?;
        let actor = Network::new(&am, seed)?;
        let mut critics = [
            Network::new(&cm, seed.wrapping_add(1))?,
            Network::new(&cm, seed.wrapping_add(2))?,
        ];
        for c in &mut critics {
            c.set_aux_grad(true);
        }
        let targets = critics.clone();
        let adam_actor = Adam::new(cfg.adam, &actor.param_sizes());
        let adam_critics = [
            Adam::new(cfg.adam, &critics[0].param_sizes()),
            Adam::new(cfg.adam, &critics[1].param_sizes()),
        ];
        Ok(Self {
            actor,
            critics,
            targets,
            adam_actor,
            adam_critics,
            log_alpha: cfg.init_alpha.ln(),
            adam_alpha: Adam::new(cfg.adam, &[1]),
            cfg,
            noise_seed: seed ^ 0x5AC0_5AC0_5AC0_5AC0,
            s: Scratch::default(),
        })
    }

    /// α now.
    pub fn alpha(&self) -> f32 {
        self.log_alpha.exp()
    }

    /// The deterministic action tanh(μ) for one observation (what a trained actor executes),
    /// in (−1, 1)².
    pub fn mean_action(&mut self, map: &[f32], aux: &[f32]) -> [f32; ACTION_DIM] {
        let head = self.actor.infer(map, aux, 1);
        let mut y = [0.0; ACTION_DIM];
        squash::mean_action(&head[..ACTION_DIM], &mut y);
        y
    }

    /// A sampled action for one observation (exploration), with the noise of the caller's
    /// step `step` (an environment-step counter).
    pub fn sample_action(&mut self, map: &[f32], aux: &[f32], step: u64) -> [f32; ACTION_DIM] {
        let mut rng = self.stream(STREAM_ACT, step);
        let (e0, e1) = normal_pair(&mut rng);
        let head = self.actor.infer(map, aux, 1);
        let mut y = [0.0; ACTION_DIM];
        squash::sample(
            &head[..ACTION_DIM],
            &head[ACTION_DIM..2 * ACTION_DIM],
            &[e0, e1],
            &mut y,
        );
        y
    }

    /// The noise stream `k` of kind `kind`.
    fn stream(&self, kind: u64, k: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.noise_seed ^ kind);
        rng.set_stream(k);
        rng
    }

    /// Draws the noise of update `step`: n rows for the observations, then n for the next
    /// ones.
    fn draw_noise(&mut self, n: usize, step: u64) {
        let d = ACTION_DIM;
        let mut rng = self.stream(STREAM_UPDATE, step);
        for buf in [&mut self.s.eps, &mut self.s.eps_next] {
            buf.clear();
            while buf.len() < n * d {
                let (a, b) = normal_pair(&mut rng);
                buf.push(a);
                buf.push(b);
            }
            buf.truncate(n * d);
        }
    }

    /// Update number `step` on `batch` (see the module docs; `step` picks its noise).
    /// Returns what it measured, or a [`Divergence`] when a loss or a gradient is not finite:
    /// the critics do not step when theirs is not, the actor and the temperature not when the
    /// actor's is not.
    pub fn update(
        &mut self,
        b: &SacBatch<'_>,
        step: u64,
    ) -> std::result::Result<SacStats, Divergence> {
        self.draw_noise(b.rewards.len(), step);
        let alpha = self.alpha();
        let critic_loss = self.critic_grads(b, alpha);
        let norms = [self.critics[0].grad_norm(), self.critics[1].grad_norm()];
        if !critic_loss.is_finite() || norms.iter().any(|g| !g.is_finite()) {
            return Err(Divergence {
                what: "critic loss",
                value: critic_loss as f32,
            });
        }
        {
            let ([c0, c1], [a0, a1]) = (&mut self.critics, &mut self.adam_critics);
            rayon::join(|| c0.adam_step(a0), || c1.adam_step(a1));
        }
        let (actor_loss, mean_logp) = self.actor_grads(b, alpha);
        if !actor_loss.is_finite() || !self.actor.grad_norm().is_finite() {
            return Err(Divergence {
                what: "actor loss",
                value: actor_loss as f32,
            });
        }
        self.actor.adam_step(&mut self.adam_actor);
        // The temperature: L_α = −mean(log α · (log π + H̄)), ∂/∂log α = −mean(log π + H̄).
        if self.cfg.learn_alpha {
            let g = -(mean_logp as f32 + self.cfg.target_entropy);
            let mut p = [self.log_alpha];
            self.adam_alpha.begin_step();
            self.adam_alpha.update(0, &mut p, &[g]);
            self.log_alpha = p[0];
        }
        let ([t0, t1], [c0, c1], tau) = (&mut self.targets, &self.critics, self.cfg.tau);
        rayon::join(|| t0.polyak_from(c0, tau), || t1.polyak_from(c1, tau));
        Ok(SacStats {
            critic_loss: (critic_loss / 2.0) as f32,
            actor_loss: actor_loss as f32,
            alpha,
            log_prob: mean_logp as f32,
        })
    }

    /// Checks that the batch's slices agree; returns (rows, map values, aux values).
    fn batch_lens(&self, b: &SacBatch<'_>) -> (usize, usize, usize) {
        let d = ACTION_DIM;
        let n = b.rewards.len();
        let (m, a) = row_lens(&self.actor);
        assert!(
            b.obs.len() == n * m
                && b.next_obs.len() == n * m
                && b.obs_aux.len() == n * a
                && b.next_aux.len() == n * a
                && b.actions.len() == n * d
                && b.discount.len() == n,
            "Sac::update: the batch's slices disagree on its size"
        );
        (n, m, a)
    }

    /// The critics' gradients of Σ_k 0.5 · mean((Q_k(s, a) − y)²), y from the targets and
    /// the noise in `eps_next`, written into their gradient buffers. Returns that sum.
    fn critic_grads(&mut self, b: &SacBatch<'_>, alpha: f32) -> f64 {
        let d = ACTION_DIM;
        let (n, _, a) = self.batch_lens(b);
        let s = &mut self.s;
        s.y_next.resize(n * d, 0.0);
        s.logp_next.resize(n, 0.0);
        let head = self.actor.infer(b.next_obs, b.next_aux, n);
        for i in 0..n {
            let h = &head[i * 2 * d..(i + 1) * 2 * d];
            s.logp_next[i] = squash::sample(
                &h[..d],
                &h[d..],
                &s.eps_next[i * d..(i + 1) * d],
                &mut s.y_next[i * d..(i + 1) * d],
            );
        }
        join_aux(&mut s.caux, b.next_aux, &s.y_next, a, d);
        // Each pair of twin passes below runs as two rayon tasks: they are independent, so
        // the bits are the same on one thread or two.
        let caux = &s.caux;
        let ([qn0, qn1], [t0, t1]) = (&mut s.q_next, &mut self.targets);
        let next = |q: &mut Vec<f32>, t: &mut Network| {
            q.clear();
            q.extend_from_slice(t.infer(b.next_obs, caux, n));
        };
        rayon::join(|| next(qn0, t0), || next(qn1, t1));
        s.target.resize(n, 0.0);
        for i in 0..n {
            let soft = s.q_next[0][i].min(s.q_next[1][i]) - alpha * s.logp_next[i];
            s.target[i] = b.rewards[i] + b.discount[i] * soft;
        }
        join_aux(&mut s.caux, b.obs_aux, b.actions, a, d);
        let (caux, target) = (&s.caux, &s.target);
        let step = |c: &mut Network, dq: &mut Vec<f32>, err: &mut Vec<f32>| {
            let q = c.forward(b.obs, caux, n);
            dq.resize(n, 0.0);
            err.resize(n, 0.0);
            for (((dq, e), &q), &y) in dq.iter_mut().zip(err.iter_mut()).zip(q).zip(target) {
                *e = q - y;
                *dq = *e / n as f32;
            }
            c.backward_fresh(dq);
        };
        let ([c0, c1], [d0, d1], [e0, e1]) = (&mut self.critics, &mut s.dq, &mut s.err);
        rayon::join(|| step(c0, d0, e0), || step(c1, d1, e1));
        // Summed in one order, critic 0's rows then critic 1's, whatever ran first.
        let mut loss = 0.0f64;
        for &e in s.err.iter().flatten() {
            loss += 0.5 * f64::from(e) * f64::from(e) / n as f64;
        }
        loss
    }

    /// The actor's gradient of mean(α log π(ã|s) − min_k Q_k(s, ã)), ã reparameterised with
    /// the noise in `eps`, through the critics as they are now, written into its gradient
    /// buffers (the critics' head gradients are overwritten on the way). Returns (that loss, mean
    /// log π(ã|s)).
    fn actor_grads(&mut self, b: &SacBatch<'_>, alpha: f32) -> (f64, f64) {
        let d = ACTION_DIM;
        let (n, _, a) = self.batch_lens(b);
        let s = &mut self.s;
        s.head.clear();
        s.head
            .extend_from_slice(self.actor.forward(b.obs, b.obs_aux, n));
        s.y.resize(n * d, 0.0);
        s.logp.resize(n, 0.0);
        for i in 0..n {
            let h = &s.head[i * 2 * d..(i + 1) * 2 * d];
            s.logp[i] = squash::sample(
                &h[..d],
                &h[d..],
                &s.eps[i * d..(i + 1) * d],
                &mut s.y[i * d..(i + 1) * d],
            );
        }
        join_aux(&mut s.caux, b.obs_aux, &s.y, a, d);
        let caux = &s.caux;
        let ([q0, q1], [c0, c1]) = (&mut s.q_pi, &mut self.critics);
        let fwd = |q: &mut Vec<f32>, c: &mut Network| {
            q.clear();
            q.extend_from_slice(c.forward(b.obs, caux, n));
        };
        rayon::join(|| fwd(q0, c0), || fwd(q1, c1));
        let (mut loss, mut logp_sum) = (0.0f64, 0.0f64);
        for i in 0..n {
            let qmin = s.q_pi[0][i].min(s.q_pi[1][i]);
            loss += (f64::from(alpha) * f64::from(s.logp[i]) - f64::from(qmin)) / n as f64;
            logp_sum += f64::from(s.logp[i]);
        }
        // ∂L/∂ã through the critic that gives the minimum (critic 0 on ties); each critic's
        // activations are those of its forward on (s, ã) just above.
        for (k, dq) in s.dq.iter_mut().enumerate() {
            dq.resize(n, 0.0);
            for (i, g) in dq.iter_mut().enumerate() {
                let first = s.q_pi[0][i] <= s.q_pi[1][i];
                *g = if first == (k == 0) {
                    -1.0 / n as f32
                } else {
                    0.0
                };
            }
        }
        // Only ∂Q/∂ã is wanted: the pass stops at the flatten, where the action joins.
        let to_action = |c: &mut Network, dq: &[f32], da: &mut Vec<f32>| {
            c.backward_to_aux(dq);
            c.aux_grad_into(da);
        };
        let ([c0, c1], [d0, d1], [a0, a1]) = (&mut self.critics, &s.dq, &mut s.da);
        rayon::join(|| to_action(c0, d0, a0), || to_action(c1, d1, a1));
        s.dhead.resize(n * 2 * d, 0.0);
        for i in 0..n {
            let mut dy = [0.0f32; ACTION_DIM];
            for (j, v) in dy.iter_mut().enumerate() {
                let at = i * (a + d) + a + j;
                *v = s.da[0][at] + s.da[1][at];
            }
            let h = &s.head[i * 2 * d..(i + 1) * 2 * d];
            let (dmu, dls) = s.dhead[i * 2 * d..(i + 1) * 2 * d].split_at_mut(d);
            squash::sample_backward(
                &h[..d],
                &h[d..],
                &s.eps[i * d..(i + 1) * d],
                &dy,
                alpha / n as f32,
                dmu,
                dls,
            );
        }
        self.actor.backward_fresh(&s.dhead);
        (loss, logp_sum / n as f64)
    }
}

/// Rows of `aux` (a values) each followed by the row of `act` (d values), into `out`.
fn join_aux(out: &mut Vec<f32>, aux: &[f32], act: &[f32], a: usize, d: usize) {
    let n = act.len() / d;
    out.clear();
    for i in 0..n {
        out.extend_from_slice(&aux[i * a..(i + 1) * a]);
        out.extend_from_slice(&act[i * d..(i + 1) * d]);
    }
}

#[cfg(test)]
mod tests;

/// A trained actor acting with its mean action, tanh(μ), scaled to the robot's limits: what
/// validation runs for a soft actor-critic. It emits continuous commands
/// ([`nav_sim::Policy::command`]); its discrete `act` is the action nearest to that command.
/// With the shield on (`sim.shield`, as for the DQN) the command goes through
/// [`nav_sim::Shield::choose_command`]: executed when its rollout is clear, else the clear
/// discrete action nearest to it; with `sim.shield.horizon = 0` a row of this policy is the
/// network on its own.
#[derive(Debug, Clone)]
pub struct SacPolicy {
    actor: Network,
    scale: ActionScale,
    shield: nav_sim::Shield,
}

impl SacPolicy {
    /// The policy of `actor` (an actor network: 2·[`ACTION_DIM`] outputs) under `scale`.
    pub fn new(actor: Network, scale: ActionScale) -> Self {
        Self {
            actor,
            scale,
            shield: nav_sim::Shield::default(),
        }
    }

    fn decide(&mut self, env: &dyn nav_sim::Environment) -> (f64, f64) {
        let head = self.actor.infer(env.obs_map(), env.obs_aux(), 1);
        let mut y = [0.0; ACTION_DIM];
        squash::mean_action(&head[..ACTION_DIM], &mut y);
        let cmd = self.scale.command(&y);
        self.shield.choose_command(env, cmd)
    }
}

impl nav_sim::Policy for SacPolicy {
    fn name(&self) -> &str {
        "sac"
    }

    fn reset(&mut self, env: &dyn nav_sim::Environment) -> nav_sim::Result<()> {
        if self.shield.config() != &env.config().shield {
            self.shield = nav_sim::Shield::new(env.config().shield.clone());
        }
        Ok(())
    }

    fn act(&mut self, env: &dyn nav_sim::Environment) -> usize {
        let (v, w) = self.decide(env);
        env.config().nearest_action(v, w)
    }

    fn command(&mut self, env: &dyn nav_sim::Environment) -> Option<(f64, f64)> {
        Some(self.decide(env))
    }
}
