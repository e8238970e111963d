//! `nav-agents`: the learning agents for `nav-sim` environments, their replay and their
//! training loop. The crate was `nav-dqn` until a continuous-action agent (soft actor-critic,
//! issue 38) was planned beside the DQN; the name says what it holds (DESIGN.md, "Where new
//! parts live"). Today it holds the Deep Q-Network agents (paper §3.5): Q-networks built
//! from `nav-cnn` model descriptions (the multi-scale CNN-DQN, the MLP "standard DQN",
//! single-scale variants), a compact preallocated replay buffer, hard or Polyak target
//! updates, Double-DQN and Huber options, and a deterministic, resumable training loop that
//! writes a run folder (`metrics.csv`, `eval.csv`, safetensors checkpoints). Beside it,
//! [`sac`]: the soft actor-critic update on the same networks, for continuous (v, ω)
//! commands, and its resumable training loop ([`train_sac`], `nav train --agent sac`).
//!
//! Built on our own crates only, plus `rand_chacha` (seeded streams), `safetensors` (the
//! training state beside the nav-cnn checkpoints) and `rayon` (validation episodes in
//! parallel; a large network's in lockstep, [`lockstep`]). `terminated` and `truncated` stay
//! apart from the environment to the TD target: a timeout bootstraps, a collision or success
//! does not.
//!
//! # Quick start
//!
//! A run is [`train()`] on a [`RunSpec`] (simulator, lidar, local map, model and training
//! settings, each crate's `Default` being the toolkit's default); `crates/agents/examples/
//! train_tiny.rs` trains a tiny agent and runs it greedily (`cargo run --release -p nav-agents
//! --example train_tiny`), and the workspace README has the same as a tested snippet.
//!
//! ```
//! let train = nav_agents::TrainConfig::default(); // the README's main job
//! assert_eq!((train.episodes, train.batch_size, train.gamma), (1200, 32, 0.99));
//! ```

pub mod agent;
pub mod config;
pub mod error;
pub mod lock;
pub mod lockstep;
pub mod replay;
pub mod sac;
pub mod state;
pub mod train;

pub use agent::{Agent, GreedyPolicy, agent_model, argmax};
pub use config::{
    AgentKind, BestBy, EpsilonConfig, EpsilonSchedule, LossName, SacSettings, TrainConfig,
};
pub use error::{AgentError, Divergence, Result};
pub use lockstep::{LOCKSTEP_MIN_PARAMS, LOCKSTEP_WIDTH, evaluate_greedy_lockstep, lockstep_width};
pub use replay::{ObsCodec, PlaneCodec, ReplayBuffer, SampledBatch};
pub use sac::{
    ACTION_DIM, ActionScale, SAC_AGENT_META, Sac, SacBatch, SacConfig, SacPolicy, SacStats,
    is_sac_actor,
};
pub use state::Counters;
pub use train::quality::{Quality, Reached, time_to_quality};
pub use train::sac::train_sac;
pub use train::{
    EpisodeRow, EvalRow, Progress, RunSpec, Silent, TrainSummary, evaluate_greedy,
    evaluate_greedy_tasks, train,
};
