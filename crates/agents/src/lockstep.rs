//! Greedy evaluation of many episodes in lockstep: at each control step the observations of
//! every running episode go through the network as one batch, so a wide first layer (the
//! standard DQN's 16,384 -> 256, 16 MiB) is read from memory once per step for all of them
//! instead of once per episode. Each row's Q-values carry the bits of a batch-1 forward
//! ([`Network::infer_rows_into`]), so the episodes are those of [`crate::evaluate_greedy_tasks`]
//! step for step; only the measured decision times differ.

use std::time::Instant;

use nav_cnn::Network;
use nav_sim::{Environment, EpisodeRecord, NavEnv, Shield};

use crate::agent::{argmax, fits};
use crate::error::Result;

/// Episodes one thread of [`evaluate_greedy_lockstep`] runs side by side when it pays.
pub const LOCKSTEP_WIDTH: usize = 16;

/// Parameters from which a network's batch-1 forward is bound by reading its weights from
/// memory (4 MiB of `f32`, twice this machine's per-core L2).
pub const LOCKSTEP_MIN_PARAMS: usize = 1 << 20;

/// The lockstep width `nav train` validates `net` with: [`LOCKSTEP_WIDTH`] for a network of at
/// least [`LOCKSTEP_MIN_PARAMS`] parameters, else 1 (one episode at a time). Measured with
/// `nav bench eval` (16 validation episodes of an untrained network, one thread): the standard
/// DQN (4.2 M parameters) took 0.36x the sequential time at width 16, the CNN-DQN (279 k,
/// cache-resident) 1.09x, its environments' state then competing for the cache.
pub fn lockstep_width(net: &Network) -> usize {
    if net.param_count() >= LOCKSTEP_MIN_PARAMS {
        LOCKSTEP_WIDTH
    } else {
        1
    }
}

/// [`crate::evaluate_greedy_tasks`] with each thread's share of the (layout seed, task variant)
/// units run `width` episodes at a time in lockstep (see the module docs). The records equal
/// that function's in every field but `decision_ms`, which here is the batch's forward time
/// shared equally among its rows, plus the action choice and the episode's own observation
/// time: where decision latency is the measurement (PL), use the sequential evaluator. The
/// records come back in unit order and do not depend on the thread count or `width`.
pub fn evaluate_greedy_lockstep(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    units: &[(u64, Option<u64>)],
    width: usize,
) -> Result<Vec<EpisodeRecord>> {
    use rayon::prelude::*;
    let chunk = units
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let parts: Vec<Result<Vec<EpisodeRecord>>> = units
        .par_chunks(chunk)
        .map(|part| lockstep_chunk(net, make_env, part, width))
        .collect();
    let mut out = Vec::with_capacity(units.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}

/// One running episode: its environment, safety filter, unit index and record so far.
struct Slot {
    env: NavEnv,
    shield: Shield,
    unit: usize,
    rec: Option<EpisodeRecord>,
    observe_ms: f64,
}

impl Slot {
    /// Resets the slot's environment to `units[unit]` and starts its record.
    fn start(
        &mut self,
        net: &Network,
        units: &[(u64, Option<u64>)],
        unit: usize,
    ) -> nav_sim::Result<()> {
        let (seed, task) = units[unit];
        self.env.reset_task(seed, task)?;
        let t = Instant::now();
        fits(net, "dqn", &self.env)?;
        if self.shield.config() != &self.env.config().shield {
            self.shield = Shield::new(self.env.config().shield.clone());
        }
        self.unit = unit;
        self.rec = Some(EpisodeRecord::begin(&self.env, seed));
        self.observe_ms = self.env.last_observe_ms() + t.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }
}

fn lockstep_chunk(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    units: &[(u64, Option<u64>)],
    width: usize,
) -> Result<Vec<EpisodeRecord>> {
    let mut net = net.clone();
    let width = width.max(1).min(units.len());
    let mut slots = Vec::with_capacity(width);
    for unit in 0..width {
        let env = make_env()?;
        let shield = Shield::new(env.config().shield.clone());
        let mut slot = Slot {
            env,
            shield,
            unit,
            rec: None,
            observe_ms: 0.0,
        };
        slot.start(&net, units, unit)?;
        slots.push(slot);
    }
    let mut next = width;
    let mut done: Vec<Option<EpisodeRecord>> = vec![None; units.len()];
    let (l, a, o) = (net.input_len(), net.config().aux_inputs, net.output_len());
    let (mut xb, mut ab, mut q) = (Vec::new(), Vec::new(), Vec::new());
    let mut active: Vec<usize> = (0..slots.len()).collect();
    while !active.is_empty() {
        xb.clear();
        ab.clear();
        for &k in &active {
            xb.extend_from_slice(slots[k].env.obs_map());
            ab.extend_from_slice(slots[k].env.obs_aux());
        }
        debug_assert_eq!((xb.len(), ab.len()), (active.len() * l, active.len() * a));
        let t0 = Instant::now();
        net.infer_rows_into(&xb, &ab, active.len(), &mut q);
        let share_ms = t0.elapsed().as_secs_f64() * 1e3 / active.len() as f64;
        let mut still = Vec::with_capacity(active.len());
        for (j, &k) in active.iter().enumerate() {
            let slot = &mut slots[k];
            let qk = &q[j * o..(j + 1) * o];
            let t1 = Instant::now();
            let action = if slot.shield.config().enabled() {
                slot.shield.choose(&slot.env, qk)
            } else {
                argmax(qk)
            };
            let ms = share_ms + t1.elapsed().as_secs_f64() * 1e3 + slot.observe_ms;
            let step = slot.env.step(action);
            let rec = slot.rec.as_mut().expect("a running slot has a record");
            let ended = rec.push_step(&step, ms);
            slot.observe_ms = slot.env.last_observe_ms();
            if !ended {
                still.push(k);
                continue;
            }
            done[slot.unit] = slot.rec.take();
            if next < units.len() {
                slot.start(&net, units, next)?;
                next += 1;
                still.push(k);
            }
        }
        active = still;
    }
    Ok(done
        .into_iter()
        .map(|r| r.expect("every unit ran"))
        .collect())
}
