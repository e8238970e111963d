//! One DQN gradient step on a batch of transitions (paper eq. 7-8): the target network's
//! forward on the next observations, TD targets, the online forward, the loss at the taken
//! actions, backward, optional gradient clipping and an Adam step. The agent crate and the
//! benchmarks share this function, so the benchmarked step is the trained step.

use crate::loss::{LossKind, q_loss, td_targets};
use crate::model::Network;
use crate::optim::Adam;

/// A batch of transitions, flattened: observations `batch x C x H x W`, aux `batch x A`.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// Observations.
    pub obs: &'a [f32],
    /// Low-dimensional inputs of the observations.
    pub obs_aux: &'a [f32],
    /// Next observations.
    pub next_obs: &'a [f32],
    /// Low-dimensional inputs of the next observations.
    pub next_aux: &'a [f32],
    /// Actions taken.
    pub actions: &'a [usize],
    /// Rewards.
    pub rewards: &'a [f32],
    /// True only for real terminal states (success, collision), never for timeouts.
    pub terminated: &'a [bool],
}

/// Settings of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepConfig {
    /// Discount γ.
    pub gamma: f32,
    /// Loss of the TD error.
    pub loss: LossKind,
    /// Clip the global gradient norm to this (None: no clipping).
    pub grad_clip: Option<f32>,
    /// Double DQN: the online network picks the next action, the target network scores it.
    pub double_dqn: bool,
}

/// Reusable buffers of [`dqn_step`].
#[derive(Debug, Default, Clone)]
pub struct StepScratch {
    q_next: Vec<f32>,
    q_next_online: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
}

/// Runs one step and returns the loss. `target` is not modified.
pub fn dqn_step(
    online: &mut Network,
    target: &mut Network,
    adam: &mut Adam,
    b: &Batch<'_>,
    cfg: &StepConfig,
    s: &mut StepScratch,
) -> f32 {
    let n = b.actions.len();
    let na = online.output_len();
    s.q_next.clear();
    s.q_next
        .extend_from_slice(target.infer(b.next_obs, b.next_aux, n));
    s.y.resize(n, 0.0);
    if cfg.double_dqn {
        s.q_next_online.clear();
        s.q_next_online
            .extend_from_slice(online.infer(b.next_obs, b.next_aux, n));
        // Score the online network's greedy action with the target network.
        for i in 0..n {
            let row = &s.q_next_online[i * na..(i + 1) * na];
            let a = (0..na).fold(0, |best, j| if row[j] > row[best] { j } else { best });
            let q = s.q_next[i * na + a];
            s.y[i] = b.rewards[i] + if b.terminated[i] { 0.0 } else { cfg.gamma * q };
        }
    } else {
        td_targets(b.rewards, &s.q_next, b.terminated, cfg.gamma, na, &mut s.y);
    }
    let q = online.forward(b.obs, b.obs_aux, n);
    s.dq.resize(q.len(), 0.0);
    let loss = q_loss(q, b.actions, &s.y, na, cfg.loss, &mut s.dq);
    online.backward_fresh(&s.dq);
    if let Some(c) = cfg.grad_clip {
        online.clip_grad_norm(c);
    }
    online.adam_step(adam);
    loss
}
