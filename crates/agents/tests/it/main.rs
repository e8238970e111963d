//! Integration tests of nav-agents: the terminated/truncated split end to end, the compact
//! replay buffer on real observations, sharded gradients, determinism across thread counts,
//! resume and bad checkpoints.
#![allow(clippy::unwrap_used)]

mod common;
mod learning;
mod learning_sac;
mod lockstep;
mod pipeline;
mod runs;
