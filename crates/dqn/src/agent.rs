//! The DQN agent: an online and a target Q-network built from a nav-cnn model description, Adam,
//! and the TD step of paper eq. 7-8 (through `nav_cnn::qstep`, the same code the benchmarks
//! time). Also the greedy policy that `nav eval` runs.

use nav_cnn::qstep::{StepConfig, StepScratch, dqn_step};
use nav_cnn::{Adam, ModelConfig, Network};
use nav_sim::{AUX_LEN, Environment, NavEnv, Policy};

use crate::config::TrainConfig;
use crate::error::{Result, cfg_err};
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
    scratch: StepScratch,
    hard_every: u64,
    tau: f32,
}

impl Agent {
    /// A fresh agent: online network initialised from `seed`, target a copy of it.
    pub fn new(model: &ModelConfig, train: &TrainConfig, seed: u64) -> Result<Self> {
        let model = agent_model(model)?;
        let online = Network::new(&model, seed)?;
        let mut target = Network::new(&model, seed)?;
        target.copy_params_from(&online);
        let adam = Adam::new(train.adam, &online.param_sizes());
        Ok(Self {
            online,
            target,
            adam,
            step_cfg: StepConfig {
                gamma: train.gamma as f32,
                loss: train.loss_kind(),
                grad_clip: (train.grad_clip > 0.0).then_some(train.grad_clip as f32),
                double_dqn: train.double_dqn,
            },
            scratch: StepScratch::default(),
            hard_every: train.target_update,
            tau: train.tau as f32,
        })
    }

    /// The greedy action of the online network for one observation.
    pub fn greedy(&mut self, map: &[f32], aux: &[f32]) -> usize {
        argmax(self.online.forward(map, aux, 1))
    }

    /// One gradient step on `batch`; then the target update due after `grad_steps` steps
    /// (counting this one). Returns the loss.
    pub fn train_step(&mut self, batch: &SampledBatch, grad_steps: u64) -> f32 {
        let loss = dqn_step(
            &mut self.online,
            &mut self.target,
            &mut self.adam,
            &batch.as_batch(),
            &self.step_cfg,
            &mut self.scratch,
        );
        if self.hard_every > 0 {
            if grad_steps.is_multiple_of(self.hard_every) {
                self.target.copy_params_from(&self.online);
            }
        } else {
            self.target.polyak_from(&self.online, self.tau);
        }
        loss
    }
}

/// A Q-network acting greedily (what `nav eval --method dqn` runs).
#[derive(Debug, Clone)]
pub struct GreedyPolicy {
    net: Network,
    name: String,
}

impl GreedyPolicy {
    /// Wraps a trained network; `name` appears in tables.
    pub fn new(net: Network, name: impl Into<String>) -> Self {
        Self {
            net,
            name: name.into(),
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

    fn reset(&mut self, env: &NavEnv) -> nav_sim::Result<()> {
        let (map, aux) = (env.obs_map().len(), env.obs_aux().len());
        let cfg = self.net.config();
        if self.net.input_len() != map || cfg.aux_inputs != aux {
            return Err(nav_sim::SimError::Policy {
                policy: self.name.clone(),
                reason: format!(
                    "the network takes {} map values and {} aux values, the environment gives {map} and {aux}",
                    self.net.input_len(),
                    cfg.aux_inputs
                ),
            });
        }
        if self.net.output_len() != env.num_actions() {
            return Err(nav_sim::SimError::Policy {
                policy: self.name.clone(),
                reason: format!(
                    "the network has {} outputs, the environment {} actions",
                    self.net.output_len(),
                    env.num_actions()
                ),
            });
        }
        Ok(())
    }

    fn act(&mut self, env: &NavEnv) -> usize {
        argmax(self.net.forward(env.obs_map(), env.obs_aux(), 1))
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
