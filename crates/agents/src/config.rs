//! Training settings (`[train]` in the config): the paper's values where it gives them
//! (Adam lr 1e-4, batch 128, γ = 0.99, 1,200 episodes), common DQN practice elsewhere.

use nav_cnn::{AdamConfig, LossKind};

use crate::error::{Result, cfg_err};

/// Shape of the ε-greedy schedule over environment steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsilonSchedule {
    /// From `start` to `end` linearly over `decay_steps`, then constant.
    Linear,
    /// `end + (start − end)·exp(−steps / decay_steps)`.
    Exponential,
}

/// ε-greedy exploration (`[train.epsilon]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpsilonConfig {
    /// Schedule shape.
    pub schedule: EpsilonSchedule,
    /// ε at step 0.
    pub start: f64,
    /// Final ε.
    pub end: f64,
    /// Environment steps of the decay (linear: to reach `end`; exponential: time constant).
    pub decay_steps: u64,
}

impl EpsilonConfig {
    /// ε after `steps` environment steps.
    pub fn at(&self, steps: u64) -> f64 {
        let s = steps as f64;
        let d = self.decay_steps.max(1) as f64;
        match self.schedule {
            EpsilonSchedule::Linear => self.start + (self.end - self.start) * (s / d).min(1.0),
            EpsilonSchedule::Exponential => self.end + (self.start - self.end) * (-s / d).exp(),
        }
    }
}

/// Loss of the TD error, as written in the config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossName {
    /// Squared error (paper eq. 8).
    Mse,
    /// Huber (smooth L1, β = 1).
    Huber,
}

/// Which validation pass picks `best.safetensors` (`train.best_by`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BestBy {
    /// The success rate with `sim.shield` on (ties: the mean return), as every run before
    /// 2026-12-24 chose.
    #[default]
    Shielded,
    /// The success rate of the network on its own, `sim.shield` off (ties: the shielded
    /// success rate, then the mean return); needs `unshielded_validation`.
    Unshielded,
    /// The lower of the network's own success rate (`sim.shield` off) and the success rate
    /// among people (`crowd_validation`, shield on), so that a checkpoint is kept only when
    /// it does well both alone and in a crowd (ties: the sum of the two, then the mean
    /// return); needs `unshielded_validation` and `crowd_validation`.
    UnshieldedAndCrowd,
}

impl BestBy {
    /// True for [`BestBy::Shielded`], the value of every configuration before 2026-12-24
    /// (not written, so their run names and hashes stay as they were).
    pub fn is_shielded(&self) -> bool {
        *self == BestBy::Shielded
    }
}

/// The learning agent of a run (`train.agent`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentKind {
    /// The DQN over the discrete (v, ω) actions (paper §3.5).
    #[default]
    Dqn,
    /// The soft actor-critic over continuous commands ([`crate::sac`], `[train.sac]`).
    Sac,
}

impl AgentKind {
    /// True for [`AgentKind::Dqn`], the agent of every configuration before the key existed
    /// (not written, so their run names and hashes stay as they were).
    pub fn is_dqn(&self) -> bool {
        *self == AgentKind::Dqn
    }
}

/// `[train.sac]`: the soft actor-critic's own settings (the run settings it shares with the
/// DQN stay in `[train]`: episodes, replay, batch, replay ratio, n-step, γ, validation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacSettings {
    /// Polyak rate τ of the target critics.
    pub tau: f64,
    /// Temperature α at the start.
    pub init_alpha: f64,
    /// Whether α is learned toward `target_entropy`.
    pub learn_alpha: bool,
    /// Target entropy of the temperature, nats (the papers: −2 for two action dimensions).
    pub target_entropy: f64,
    /// Adam's learning rate of the actor, the critics and the temperature (the other Adam
    /// settings are `[train.adam]`'s).
    pub lr: f64,
}

impl Default for SacSettings {
    fn default() -> Self {
        Self {
            tau: 0.005,
            init_alpha: 1.0,
            learn_alpha: true,
            target_entropy: -2.0,
            lr: 3e-4,
        }
    }
}

impl SacSettings {
    /// True at the defaults (not written then, so configurations keep their hashes).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// `[train.epsilon]` of the default configuration: linear from 1 to 0.05 over 100,000 steps.
impl Default for EpsilonConfig {
    fn default() -> Self {
        Self {
            schedule: EpsilonSchedule::Linear,
            start: 1.0,
            end: 0.05,
            decay_steps: 100_000,
        }
    }
}

/// Everything `nav train` needs besides the simulator and the model (`[train]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The learning agent (absent: `dqn`).
    #[serde(default, skip_serializing_if = "AgentKind::is_dqn")]
    pub agent: AgentKind,
    /// Training episodes (paper: 1,200).
    pub episodes: u64,
    /// Scenario family (built-in name or `.toml` path): training layouts are its `train`
    /// seeds, validation its `val` seeds.
    pub scenarios: String,
    /// Replay buffer capacity, transitions.
    pub replay_capacity: usize,
    /// Mini-batch size (paper: 128).
    pub batch_size: usize,
    /// Discount γ (paper: 0.99).
    pub gamma: f64,
    /// Environment steps collected before the first gradient step.
    pub learning_starts: u64,
    /// Environment steps per gradient step.
    pub train_every: u64,
    /// Gradient steps between hard target-network copies (0: use Polyak `tau` every step).
    pub target_update: u64,
    /// Polyak factor θ⁻ ← (1 − τ)θ⁻ + τθ, used when `target_update` is 0.
    pub tau: f64,
    /// Multi-step returns: the TD target sums this many rewards before bootstrapping
    /// (1: eq. 7 as written).
    pub n_step: usize,
    /// Double DQN targets (the online network picks the next action).
    pub double_dqn: bool,
    /// TD loss: `mse` (paper eq. 8) or `huber`.
    pub loss: LossName,
    /// Global gradient-norm clip (0: off).
    pub grad_clip: f64,
    /// Fixed shards of each mini-batch whose gradients are computed in parallel and summed
    /// (1: no split). Results depend on this number, not on the thread count.
    pub grad_shards: usize,
    /// Greedy validation every this many episodes (0: never).
    pub eval_every: u64,
    /// Validation episodes per evaluation: the first N validation layouts; beyond the split's
    /// size the layouts repeat with task variants 1, 2, ... (their own start and goal).
    pub eval_episodes: u64,
    /// Checkpoint every this many episodes (a killed run loses at most this many).
    pub checkpoint_every: u64,
    /// Each training episode draws its own start and goal on its layout (a task variant of
    /// the layout seed) instead of the layout's one fixed task (absent: false, the paper's
    /// protocol).
    #[serde(default)]
    pub random_tasks: bool,
    /// The greedy actions of training go through the safety filter `sim.shield` too (absent:
    /// false; validation and evaluation always use it when it is on).
    #[serde(default)]
    pub shield_acting: bool,
    /// Each validation pass also runs the same episodes with `sim.shield` off (the network on
    /// its own), written as `sr_off`, `cr_off`, `timeout_off` in `eval.csv` (absent: false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unshielded_validation: bool,
    /// Which validation success rate picks `best.safetensors` (absent: `shielded`).
    #[serde(default, skip_serializing_if = "BestBy::is_shielded")]
    pub best_by: BestBy,
    /// People on the validation layouts of a third validation pass (absent or 0: off): each
    /// pass also runs the same episodes with the training family's `pedestrians` set to this
    /// number (its own pedestrian model, nothing else changed), `sim.shield` on, written as
    /// `sr_crowd`, `cr_crowd`, `timeout_crowd` in `eval.csv`. The layouts stay the training
    /// family's, so no layout of another family is seen before its test.
    #[serde(default, skip_serializing_if = "is_zero_usize")]
    pub crowd_validation: usize,
    /// People on the training layouts, `[min, max]`: each training episode draws its number
    /// uniformly from this range (its own stream of the run's seed, so a run without it keeps
    /// its draws), the training family's pedestrian model otherwise unchanged; validation keeps
    /// the family's own number (absent or `[0, 0]`: off, the family's number everywhere).
    #[serde(default, skip_serializing_if = "is_zero_range")]
    pub crowd_training: [usize; 2],
    /// Probability that a sampled transition is replaced by its mirror image across the
    /// robot's heading (local map rows flipped, bearing sine and ω negated, the action with
    /// the opposite ω): the world's physics and the reward are symmetric, so the mirror is
    /// another valid transition (absent or 0: off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub mirror_probability: f64,
    /// Weight λ of the shield-margin loss (absent or 0: off): each transition stores the
    /// safety filter's verdicts (`sim.shield`, rollouts against the lidar points) on every
    /// action at its observation, and each gradient step adds λ times DQfD's large-margin
    /// loss, `max(0, max_unsafe Q + shield_margin − max_safe Q)`, so that the network's own
    /// greedy action is one the filter would have let through. The verdicts read only the
    /// lidar and the robot's state, as the observation does.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub shield_margin_weight: f64,
    /// The margin of that loss, in Q-value units (absent: 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub shield_margin: f64,
    /// Save the replay buffer with every checkpoint (`checkpoints/replay-epNNNNN.bin`, only the
    /// latest kept), so that `--resume` continues bit for bit as the uninterrupted run
    /// (absent: true). Off: a resumed run refills the buffer from empty.
    #[serde(default = "yes")]
    pub save_replay: bool,
    /// Adam settings (paper: lr 1e-4).
    pub adam: AdamConfig,
    /// Exploration.
    pub epsilon: EpsilonConfig,
    /// The soft actor-critic's settings (`agent = "sac"`; absent: the defaults).
    #[serde(default, skip_serializing_if = "SacSettings::is_default")]
    pub sac: SacSettings,
}

/// `[train]` of the default configuration (`configs/default.toml`, the README's main job; a
/// test of `nav-experiments` keeps the two equal).
impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            agent: AgentKind::Dqn,
            episodes: 1200,
            scenarios: "warehouse".into(),
            replay_capacity: 100_000,
            batch_size: 32,
            gamma: 0.99,
            learning_starts: 2000,
            train_every: 4,
            target_update: 1000,
            tau: 0.005,
            n_step: 3,
            double_dqn: true,
            loss: LossName::Huber,
            grad_clip: 10.0,
            grad_shards: 2,
            eval_every: 50,
            eval_episodes: 100,
            checkpoint_every: 25,
            random_tasks: true,
            shield_acting: false,
            unshielded_validation: true,
            best_by: BestBy::Unshielded,
            crowd_validation: 0,
            crowd_training: [0, 0],
            mirror_probability: 0.0,
            shield_margin_weight: 1.0,
            shield_margin: 1.0,
            save_replay: true,
            adam: AdamConfig {
                lr: 2.5e-4,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
                weight_decay: 0.0,
            },
            epsilon: EpsilonConfig::default(),
            sac: SacSettings::default(),
        }
    }
}

impl TrainConfig {
    /// Range checks; errors name the key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let k = |name: &str| format!("{prefix}.{name}");
        let pos_int = |name: &str, v: u64| {
            if v == 0 {
                Err(cfg_err(k(name), "must be at least 1"))
            } else {
                Ok(())
            }
        };
        pos_int("episodes", self.episodes)?;
        if self.best_by == BestBy::Unshielded && !self.unshielded_validation {
            return Err(cfg_err(
                k("best_by"),
                "\"unshielded\" needs train.unshielded_validation = true",
            ));
        }
        if self.best_by == BestBy::UnshieldedAndCrowd
            && !(self.unshielded_validation && self.crowd_validation > 0)
        {
            return Err(cfg_err(
                k("best_by"),
                "\"unshielded_and_crowd\" needs train.unshielded_validation = true and \
                 train.crowd_validation > 0",
            ));
        }
        let [lo, hi] = self.crowd_training;
        if lo > hi || hi > 500 {
            return Err(cfg_err(
                k("crowd_training"),
                format!("[{lo}, {hi}] must be [min, max] with min <= max <= 500"),
            ));
        }
        if self.crowd_validation > 500 {
            return Err(cfg_err(
                k("crowd_validation"),
                format!(
                    "{} people not in 0..=500 (a scenario's own limit)",
                    self.crowd_validation
                ),
            ));
        }
        if !(self.mirror_probability.is_finite() && (0.0..=1.0).contains(&self.mirror_probability))
        {
            return Err(cfg_err(
                k("mirror_probability"),
                format!("{} not in [0, 1]", self.mirror_probability),
            ));
        }
        for (name, v) in [
            ("shield_margin_weight", self.shield_margin_weight),
            ("shield_margin", self.shield_margin),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(cfg_err(k(name), format!("{v} must be finite and >= 0")));
            }
        }
        pos_int("train_every", self.train_every)?;
        pos_int("checkpoint_every", self.checkpoint_every)?;
        if self.batch_size == 0 || self.batch_size > 4096 {
            return Err(cfg_err(
                k("batch_size"),
                format!("{} not in 1..=4096", self.batch_size),
            ));
        }
        if self.replay_capacity < self.batch_size || self.replay_capacity > 10_000_000 {
            return Err(cfg_err(
                k("replay_capacity"),
                format!(
                    "{} must be at least batch_size ({}) and at most 10,000,000",
                    self.replay_capacity, self.batch_size
                ),
            ));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(cfg_err(k("gamma"), format!("{} not in (0, 1]", self.gamma)));
        }
        if self.target_update == 0 && !(self.tau.is_finite() && self.tau > 0.0 && self.tau <= 1.0) {
            return Err(cfg_err(
                k("tau"),
                format!("{} not in (0, 1] (needed when target_update = 0)", self.tau),
            ));
        }
        if !(self.tau.is_finite() && (0.0..=1.0).contains(&self.tau)) {
            return Err(cfg_err(k("tau"), format!("{} not in [0, 1]", self.tau)));
        }
        if !(self.grad_clip.is_finite() && self.grad_clip >= 0.0) {
            return Err(cfg_err(
                k("grad_clip"),
                format!("{} must be finite and >= 0", self.grad_clip),
            ));
        }
        if self.n_step == 0 || self.n_step > 100 {
            return Err(cfg_err(
                k("n_step"),
                format!("{} not in 1..=100", self.n_step),
            ));
        }
        if self.grad_shards == 0 || self.grad_shards > self.batch_size {
            return Err(cfg_err(
                k("grad_shards"),
                format!(
                    "{} not in 1..=batch_size ({})",
                    self.grad_shards, self.batch_size
                ),
            ));
        }
        if self.eval_every > 0 && self.eval_episodes == 0 {
            return Err(cfg_err(
                k("eval_episodes"),
                "must be at least 1 when eval_every > 0",
            ));
        }
        if self.scenarios.trim().is_empty() {
            return Err(cfg_err(k("scenarios"), "empty family name"));
        }
        let a = &self.adam;
        for (name, v, lo, hi) in [
            ("adam.lr", a.lr, 0.0, 1.0),
            ("adam.beta1", a.beta1, 0.0, 1.0),
            ("adam.beta2", a.beta2, 0.0, 1.0),
        ] {
            if !(v.is_finite() && v > lo && v < hi) {
                return Err(cfg_err(k(name), format!("{v} not in ({lo}, {hi})")));
            }
        }
        if !(a.eps.is_finite() && a.eps > 0.0) {
            return Err(cfg_err(
                k("adam.eps"),
                format!("{} must be positive", a.eps),
            ));
        }
        if !(a.weight_decay.is_finite() && a.weight_decay >= 0.0) {
            return Err(cfg_err(
                k("adam.weight_decay"),
                format!("{} must be >= 0", a.weight_decay),
            ));
        }
        let e = &self.epsilon;
        for (name, v) in [("epsilon.start", e.start), ("epsilon.end", e.end)] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(cfg_err(k(name), format!("{v} not in [0, 1]")));
            }
        }
        let sac = &self.sac;
        for (name, v, lo, hi) in [
            ("sac.tau", sac.tau, 0.0, 1.0 + f64::EPSILON),
            ("sac.lr", sac.lr, 0.0, 1.0),
            ("sac.init_alpha", sac.init_alpha, 0.0, f64::INFINITY),
        ] {
            if !(v.is_finite() && v > lo && v < hi) {
                return Err(cfg_err(k(name), format!("{v} not in ({lo}, {hi})")));
            }
        }
        if !sac.target_entropy.is_finite() {
            return Err(cfg_err(
                k("sac.target_entropy"),
                format!("{} is not finite", sac.target_entropy),
            ));
        }
        Ok(())
    }

    /// The loss as nav-cnn names it.
    pub fn loss_kind(&self) -> LossKind {
        match self.loss {
            LossName::Mse => LossKind::Mse,
            LossName::Huber => LossKind::Huber,
        }
    }
}

fn yes() -> bool {
    true
}

fn is_zero_range(x: &[usize; 2]) -> bool {
    *x == [0, 0]
}

fn is_zero_usize(x: &usize) -> bool {
    *x == 0
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}
