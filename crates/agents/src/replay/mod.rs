//! The replay buffer: a preallocated ring of transitions whose observations are stored once
//! each, compactly, and decoded only when a mini-batch is sampled.
//!
//! Layout. Every observation ("frame") goes once into a frame ring; a transition holds the
//! serial numbers of its observation and next observation, its action, reward and the two
//! end flags. Consecutive transitions of an episode share frames, so an episode of T steps
//! stores T + 1 frames, not 2T. The frame ring holds `capacity + capacity/10 + 2` frames: when
//! episodes average fewer than ten steps the oldest transitions lose their frames early and
//! are dropped (the buffer then holds fewer than `capacity` transitions; `len` tells).
//!
//! Compression, per local-map channel ([`PlaneCodec`]): occupancy is tri-state (free,
//! occupied, unknown) and takes 2 bits per cell, the previous scan's end points and the robot
//! footprint 1 bit, the goal channel (a continuous Gaussian) 8 bits. The default 4 x 64 x 64
//! observation takes 6,656 bytes instead of 65,536 as f32, so 100,000 transitions need about
//! 0.73 GB (`nav train` logs the figure). Decoding is exact for the tri-state and binary
//! channels and within 1/510 for the goal channel.
//!
//! `terminated` (success, collision) and `truncated` (timeout) are kept apart: the sampled
//! batch carries only `terminated`, which is what masks the bootstrap in the TD target, so a
//! timed-out transition still bootstraps from its next observation.

mod codec;
mod file;
pub mod mirror;
#[cfg(test)]
mod tests;

pub use codec::{ObsCodec, PlaneCodec};
pub use mirror::Mirror;

use rand::Rng;

/// A sampled mini-batch, decoded to f32 (buffers reused between samples).
#[derive(Debug, Default, Clone)]
pub struct SampledBatch {
    /// Observations, `batch x map_len`.
    pub obs: Vec<f32>,
    /// Low-dimensional state of the observations, `batch x aux_len`.
    pub obs_aux: Vec<f32>,
    /// Next observations.
    pub next_obs: Vec<f32>,
    /// Low-dimensional state of the next observations.
    pub next_aux: Vec<f32>,
    /// Actions.
    pub actions: Vec<usize>,
    /// Continuous actions, `batch x 2` in [−1, 1] (a soft actor-critic's, [`ReplayBuffer::push_command`];
    /// 0 for transitions pushed with a discrete action).
    pub commands: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Real terminal states only (success, collision): the TD target does not bootstrap.
    pub terminated: Vec<bool>,
    /// Timeouts (kept for inspection; they do bootstrap).
    pub truncated: Vec<bool>,
    /// The safety filter's verdicts at each observation (bit `a`: action `a`'s rollout comes
    /// too near a lidar point, [`nav_sim::Shield::unsafe_actions`]); 0 where none was stored.
    pub unsafe_actions: Vec<u64>,
    /// Discount of the bootstrap term per sample: γ^m after an m-step return, 0 when the
    /// return ended in a terminal state. The TD target is `reward + discount · max Q(next)`.
    pub discount: Vec<f32>,
}

impl SampledBatch {
    /// The batch as a soft actor-critic's update reads it (its continuous actions).
    pub fn as_sac_batch(&self) -> crate::sac::SacBatch<'_> {
        crate::sac::SacBatch {
            obs: &self.obs,
            obs_aux: &self.obs_aux,
            next_obs: &self.next_obs,
            next_aux: &self.next_aux,
            actions: &self.commands,
            rewards: &self.rewards,
            discount: &self.discount,
        }
    }

    /// The batch as the DQN step reads it.
    pub fn as_batch(&self) -> nav_cnn::qstep::Batch<'_> {
        nav_cnn::qstep::Batch {
            obs: &self.obs,
            obs_aux: &self.obs_aux,
            next_obs: &self.next_obs,
            next_aux: &self.next_aux,
            actions: &self.actions,
            rewards: &self.rewards,
            terminated: &self.terminated,
        }
    }
}

/// The replay ring (see the module docs).
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    codec: ObsCodec,
    aux_len: usize,
    frame_cap: usize,
    frames: Vec<u8>,
    frame_aux: Vec<f32>,
    frames_written: u64,
    cap: usize,
    obs_frame: Vec<u64>,
    next_frame: Vec<u64>,
    action: Vec<u32>,
    command: Vec<[f32; 2]>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    unsafe_actions: Vec<u64>,
    written: u64,
    start: u64,
    current: Option<u64>,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions, all memory allocated now.
    pub fn new(codec: ObsCodec, aux_len: usize, capacity: usize) -> Self {
        let frame_cap = capacity + capacity / 10 + 2;
        Self {
            frames: vec![0; frame_cap * codec.bytes()],
            frame_aux: vec![0.0; frame_cap * aux_len],
            codec,
            aux_len,
            frame_cap,
            frames_written: 0,
            cap: capacity,
            obs_frame: vec![0; capacity],
            next_frame: vec![0; capacity],
            action: vec![0; capacity],
            command: vec![[0.0; 2]; capacity],
            reward: vec![0.0; capacity],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
            unsafe_actions: vec![0; capacity],
            written: 0,
            start: 0,
            current: None,
        }
    }

    /// Transitions that can be sampled.
    pub fn len(&self) -> usize {
        (self.written - self.start) as usize
    }

    /// Whether nothing can be sampled yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Bytes held by the buffer's arrays.
    pub fn memory_bytes(&self) -> usize {
        self.frames.len() + self.frame_aux.len() * 4 + self.cap * (8 + 8 + 4 + 4 + 1 + 1 + 8)
    }

    fn put_frame(&mut self, map: &[f32], aux: &[f32]) -> u64 {
        assert_eq!(
            map.len(),
            self.codec.map_len(),
            "replay: observation length"
        );
        assert_eq!(aux.len(), self.aux_len, "replay: aux length");
        let f = self.frames_written;
        let slot = (f % self.frame_cap as u64) as usize;
        let b = self.codec.bytes();
        self.codec
            .encode(map, &mut self.frames[slot * b..(slot + 1) * b]);
        self.frame_aux[slot * self.aux_len..(slot + 1) * self.aux_len].copy_from_slice(aux);
        self.frames_written += 1;
        // Drop the transitions whose observation was just overwritten (always the oldest).
        while self.start < self.written {
            let i = (self.start % self.cap as u64) as usize;
            if self.obs_frame[i] + self.frame_cap as u64 <= f {
                self.start += 1;
            } else {
                break;
            }
        }
        f
    }

    /// Starts an episode with its first observation.
    pub fn begin_episode(&mut self, map: &[f32], aux: &[f32]) {
        let f = self.put_frame(map, aux);
        self.current = Some(f);
    }

    /// Adds the transition from the current observation by `action` to `(next_map, next_aux)`,
    /// which becomes the current observation.
    ///
    /// # Panics
    /// Before [`ReplayBuffer::begin_episode`].
    pub fn push(
        &mut self,
        action: usize,
        reward: f32,
        terminated: bool,
        truncated: bool,
        next_map: &[f32],
        next_aux: &[f32],
    ) {
        self.push_labelled(action, reward, terminated, truncated, 0, next_map, next_aux);
    }

    /// [`ReplayBuffer::push`] with the safety filter's verdicts on every action at the
    /// current observation (bit `a` set: action `a` unsafe; see
    /// [`SampledBatch::unsafe_actions`]).
    #[allow(clippy::too_many_arguments)]
    pub fn push_labelled(
        &mut self,
        action: usize,
        reward: f32,
        terminated: bool,
        truncated: bool,
        unsafe_actions: u64,
        next_map: &[f32],
        next_aux: &[f32],
    ) {
        let obs = self.current.expect("replay: begin_episode() before push()");
        let next = self.put_frame(next_map, next_aux);
        let i = (self.written % self.cap as u64) as usize;
        if self.written - self.start == self.cap as u64 {
            self.start += 1;
        }
        self.obs_frame[i] = obs;
        self.next_frame[i] = next;
        self.action[i] = action as u32;
        self.command[i] = [0.0; 2];
        self.reward[i] = reward;
        self.terminated[i] = terminated;
        self.truncated[i] = truncated;
        self.unsafe_actions[i] = unsafe_actions;
        self.written += 1;
        self.current = if terminated || truncated {
            None
        } else {
            Some(next)
        };
    }

    /// Adds a transition by the continuous action `command` (two values in [−1, 1]; a soft
    /// actor-critic's squashed action) from the current observation to `(next_map,
    /// next_aux)`. Its discrete action is stored as 0. The replay file keeps the command
    /// ([`ReplayBuffer::write_to`]).
    ///
    /// # Panics
    /// Before [`ReplayBuffer::begin_episode`].
    pub fn push_command(
        &mut self,
        command: [f32; 2],
        reward: f32,
        terminated: bool,
        truncated: bool,
        next_map: &[f32],
        next_aux: &[f32],
    ) {
        let i = (self.written % self.cap as u64) as usize;
        self.push_labelled(0, reward, terminated, truncated, 0, next_map, next_aux);
        self.command[i] = command;
    }

    fn decode_frame(&self, f: u64, map: &mut [f32], aux: &mut [f32]) {
        let slot = (f % self.frame_cap as u64) as usize;
        let b = self.codec.bytes();
        self.codec
            .decode(&self.frames[slot * b..(slot + 1) * b], map);
        aux.copy_from_slice(&self.frame_aux[slot * self.aux_len..(slot + 1) * self.aux_len]);
    }

    /// Transition `k` (0 = oldest held) decoded into row `row` of `out`, as an `n`-step
    /// return: the rewards of up to `n` consecutive transitions of the same episode
    /// discounted by `gamma`, bootstrapping from the last one's next observation.
    fn fill_row(&self, k: usize, row: usize, n: usize, gamma: f32, out: &mut SampledBatch) {
        let serial = self.start + k as u64;
        let i = (serial % self.cap as u64) as usize;
        let (m, a) = (self.codec.map_len(), self.aux_len);
        self.decode_frame(
            self.obs_frame[i],
            &mut out.obs[row * m..(row + 1) * m],
            &mut out.obs_aux[row * a..(row + 1) * a],
        );
        let (mut ret, mut disc, mut last) = (0.0f32, 1.0f32, i);
        for step in 0..n.max(1) {
            let s = serial + step as u64;
            if s >= self.written {
                break;
            }
            let j = (s % self.cap as u64) as usize;
            // Consecutive transitions of one episode share the frame between them.
            if step > 0 && self.obs_frame[j] != self.next_frame[last] {
                break;
            }
            ret += disc * self.reward[j];
            disc *= gamma;
            last = j;
            if self.terminated[j] || self.truncated[j] {
                break;
            }
        }
        self.decode_frame(
            self.next_frame[last],
            &mut out.next_obs[row * m..(row + 1) * m],
            &mut out.next_aux[row * a..(row + 1) * a],
        );
        out.actions[row] = self.action[i] as usize;
        out.commands[2 * row..2 * row + 2].copy_from_slice(&self.command[i]);
        out.unsafe_actions[row] = self.unsafe_actions[i];
        out.rewards[row] = ret;
        out.terminated[row] = self.terminated[last];
        out.truncated[row] = self.truncated[last];
        out.discount[row] = if self.terminated[last] { 0.0 } else { disc };
    }

    fn resize(&self, batch: usize, out: &mut SampledBatch) {
        let (m, a) = (self.codec.map_len(), self.aux_len);
        out.obs.resize(batch * m, 0.0);
        out.next_obs.resize(batch * m, 0.0);
        out.obs_aux.resize(batch * a, 0.0);
        out.next_aux.resize(batch * a, 0.0);
        out.actions.resize(batch, 0);
        out.commands.resize(2 * batch, 0.0);
        out.unsafe_actions.resize(batch, 0);
        out.rewards.resize(batch, 0.0);
        out.terminated.resize(batch, false);
        out.truncated.resize(batch, false);
        out.discount.resize(batch, 0.0);
    }

    /// Samples `batch` transitions uniformly (with replacement) into `out`, each as an
    /// `n_step` return discounted by `gamma` (1: the plain one-step transition).
    ///
    /// # Panics
    /// When the buffer is empty.
    pub fn sample(
        &self,
        rng: &mut impl Rng,
        batch: usize,
        n_step: usize,
        gamma: f32,
        out: &mut SampledBatch,
    ) {
        assert!(!self.is_empty(), "replay: sample() from an empty buffer");
        self.resize(batch, out);
        let n = self.len();
        for row in 0..batch {
            let k = rng.random_range(0..n);
            self.fill_row(k, row, n_step, gamma, out);
        }
    }

    /// The `k`-th held transition (0 = oldest) as a one-step batch of one (tests and tools).
    pub fn get(&self, k: usize, out: &mut SampledBatch) {
        self.get_n(k, 1, 1.0, out);
    }

    /// The `k`-th held transition as an `n`-step return with discount `gamma`.
    pub fn get_n(&self, k: usize, n: usize, gamma: f32, out: &mut SampledBatch) {
        assert!(k < self.len(), "replay: index {k} out of {}", self.len());
        self.resize(1, out);
        self.fill_row(k, 0, n, gamma, out);
    }
}
