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

use nav_grid::{Channel, LocalMapConfig};
use rand::Rng;

/// How one channel plane is stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlaneCodec {
    /// 2 bits per cell: exactly 0, exactly 1, or anything else stored as `unknown`.
    Tri {
        /// The value decoded for the third state.
        unknown: f32,
    },
    /// 1 bit per cell: value ≥ 0.5 is 1, else 0.
    Bit,
    /// 8 bits per cell: `round(clamp(v, 0, 1) · 255)`.
    U8,
}

impl PlaneCodec {
    fn bytes(&self, cells: usize) -> usize {
        match self {
            PlaneCodec::Tri { .. } => cells.div_ceil(4),
            PlaneCodec::Bit => cells.div_ceil(8),
            PlaneCodec::U8 => cells,
        }
    }

    fn encode(&self, x: &[f32], out: &mut [u8]) {
        match *self {
            PlaneCodec::Tri { .. } => {
                out.fill(0);
                for (i, &v) in x.iter().enumerate() {
                    let code = if v == 0.0 {
                        0u8
                    } else if v == 1.0 {
                        1
                    } else {
                        2
                    };
                    out[i / 4] |= code << (2 * (i % 4));
                }
            }
            PlaneCodec::Bit => {
                out.fill(0);
                for (i, &v) in x.iter().enumerate() {
                    out[i / 8] |= u8::from(v >= 0.5) << (i % 8);
                }
            }
            PlaneCodec::U8 => {
                for (o, &v) in out.iter_mut().zip(x) {
                    *o = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            }
        }
    }

    fn decode(&self, b: &[u8], out: &mut [f32]) {
        match *self {
            PlaneCodec::Tri { unknown } => {
                let lut = [0.0, 1.0, unknown, unknown];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = lut[((b[i / 4] >> (2 * (i % 4))) & 3) as usize];
                }
            }
            PlaneCodec::Bit => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f32::from((b[i / 8] >> (i % 8)) & 1);
                }
            }
            PlaneCodec::U8 => {
                for (o, &v) in out.iter_mut().zip(b) {
                    *o = f32::from(v) * (1.0 / 255.0);
                }
            }
        }
    }
}

/// How one observation (C planes of `cells` values, plus the low-dimensional state) is stored.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsCodec {
    planes: Vec<PlaneCodec>,
    cells: usize,
    offsets: Vec<usize>,
    bytes: usize,
}

impl ObsCodec {
    /// A codec for planes of `cells` values each.
    pub fn new(planes: Vec<PlaneCodec>, cells: usize) -> Self {
        let mut offsets = Vec::with_capacity(planes.len());
        let mut bytes = 0;
        for p in &planes {
            offsets.push(bytes);
            bytes += p.bytes(cells);
        }
        Self {
            planes,
            cells,
            offsets,
            bytes,
        }
    }

    /// The codec matching a local-map configuration's channels.
    pub fn for_local_map(cfg: &LocalMapConfig) -> Self {
        let planes = cfg
            .channels
            .iter()
            .map(|c| match c {
                Channel::Occupancy => PlaneCodec::Tri {
                    unknown: cfg.unknown_value,
                },
                Channel::PreviousOccupancy | Channel::Robot => PlaneCodec::Bit,
                Channel::Goal => PlaneCodec::U8,
            })
            .collect();
        Self::new(planes, cfg.size * cfg.size)
    }

    /// f32 values of one observation map.
    pub fn map_len(&self) -> usize {
        self.planes.len() * self.cells
    }

    /// Bytes one observation map takes.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// Encodes `map` (length [`ObsCodec::map_len`]) into `out` (length [`ObsCodec::bytes`]).
    pub fn encode(&self, map: &[f32], out: &mut [u8]) {
        let n = self.cells;
        for (k, p) in self.planes.iter().enumerate() {
            let end = self.offsets.get(k + 1).copied().unwrap_or(self.bytes);
            p.encode(&map[k * n..(k + 1) * n], &mut out[self.offsets[k]..end]);
        }
    }

    /// Decodes into `out` (length [`ObsCodec::map_len`]).
    pub fn decode(&self, bytes: &[u8], out: &mut [f32]) {
        let n = self.cells;
        for (k, p) in self.planes.iter().enumerate() {
            let end = self.offsets.get(k + 1).copied().unwrap_or(self.bytes);
            p.decode(&bytes[self.offsets[k]..end], &mut out[k * n..(k + 1) * n]);
        }
    }
}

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
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Real terminal states only (success, collision): the TD target does not bootstrap.
    pub terminated: Vec<bool>,
    /// Timeouts (kept for inspection; they do bootstrap).
    pub truncated: Vec<bool>,
    /// Discount of the bootstrap term per sample: γ^m after an m-step return, 0 when the
    /// return ended in a terminal state. The TD target is `reward + discount · max Q(next)`.
    pub discount: Vec<f32>,
}

impl SampledBatch {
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
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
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
            reward: vec![0.0; capacity],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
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
        self.frames.len() + self.frame_aux.len() * 4 + self.cap * (8 + 8 + 4 + 4 + 1 + 1)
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
        let obs = self.current.expect("replay: begin_episode() before push()");
        let next = self.put_frame(next_map, next_aux);
        let i = (self.written % self.cap as u64) as usize;
        if self.written - self.start == self.cap as u64 {
            self.start += 1;
        }
        self.obs_frame[i] = obs;
        self.next_frame[i] = next;
        self.action[i] = action as u32;
        self.reward[i] = reward;
        self.terminated[i] = terminated;
        self.truncated[i] = truncated;
        self.written += 1;
        self.current = if terminated || truncated {
            None
        } else {
            Some(next)
        };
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

    /// Writes the buffer to `w` (format `NAVRPL01`: a header of sizes and counters, then the
    /// used part of every array, little-endian, then an end marker), tagged with `tag` (the
    /// training loop's env-step count, checked on load). Only frames and transitions written
    /// so far are stored: a full default buffer is ~0.7 GB, an early one much less.
    pub fn write_to(&self, tag: u64, w: &mut impl std::io::Write) -> std::io::Result<()> {
        let nf = (self.frames_written.min(self.frame_cap as u64)) as usize;
        let nt = (self.written.min(self.cap as u64)) as usize;
        w.write_all(REPLAY_MAGIC)?;
        for v in [
            self.cap as u64,
            self.frame_cap as u64,
            self.codec.bytes() as u64,
            self.aux_len as u64,
            self.frames_written,
            self.written,
            self.start,
            self.current.map_or(0, |c| c + 1),
            tag,
        ] {
            w.write_all(&v.to_le_bytes())?;
        }
        w.write_all(&self.frames[..nf * self.codec.bytes()])?;
        let mut buf = Vec::with_capacity(1 << 16);
        let flush = |buf: &mut Vec<u8>, w: &mut dyn std::io::Write| -> std::io::Result<()> {
            w.write_all(buf)?;
            buf.clear();
            Ok(())
        };
        macro_rules! put {
            ($xs:expr) => {
                for x in $xs {
                    buf.extend_from_slice(&x.to_le_bytes());
                    if buf.len() >= 1 << 16 {
                        flush(&mut buf, w)?;
                    }
                }
                flush(&mut buf, w)?;
            };
        }
        put!(&self.frame_aux[..nf * self.aux_len]);
        put!(&self.obs_frame[..nt]);
        put!(&self.next_frame[..nt]);
        put!(&self.action[..nt]);
        put!(&self.reward[..nt]);
        let flags: Vec<u8> = (0..nt)
            .map(|i| u8::from(self.terminated[i]) | (u8::from(self.truncated[i]) << 1))
            .collect();
        w.write_all(&flags)?;
        w.write_all(REPLAY_END)
    }

    /// Reads a buffer written by [`ReplayBuffer::write_to`] into a new buffer with this codec,
    /// aux length and capacity; returns it with its tag. Any mismatch or truncation is an
    /// error message (the caller names the file).
    pub fn read_from(
        codec: ObsCodec,
        aux_len: usize,
        capacity: usize,
        r: &mut impl std::io::Read,
    ) -> std::result::Result<(Self, u64), String> {
        let mut b = Self::new(codec, aux_len, capacity);
        let e = |what: &'static str| move |err: std::io::Error| format!("{what}: {err}");
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic).map_err(e("header"))?;
        if &magic != REPLAY_MAGIC {
            return Err("not a replay buffer file (expected NAVRPL01)".into());
        }
        let mut h = [0u64; 9];
        for v in &mut h {
            let mut x = [0u8; 8];
            r.read_exact(&mut x).map_err(e("header"))?;
            *v = u64::from_le_bytes(x);
        }
        let [
            cap,
            frame_cap,
            bytes,
            aux,
            frames_written,
            written,
            start,
            current,
            tag,
        ] = h;
        let expect = [
            (cap, b.cap as u64, "capacity"),
            (frame_cap, b.frame_cap as u64, "frame capacity"),
            (bytes, b.codec.bytes() as u64, "bytes per observation"),
            (aux, aux_len as u64, "aux length"),
        ];
        for (got, want, what) in expect {
            if got != want {
                return Err(format!(
                    "{what} {got} in the file, {want} in this configuration"
                ));
            }
        }
        if start > written || current > frames_written {
            return Err("inconsistent counters".into());
        }
        b.frames_written = frames_written;
        b.written = written;
        b.start = start;
        b.current = current.checked_sub(1);
        let nf = (frames_written.min(frame_cap)) as usize;
        let nt = (written.min(cap)) as usize;
        r.read_exact(&mut b.frames[..nf * b.codec.bytes()])
            .map_err(e("frames"))?;
        let mut chunk = vec![0u8; 1 << 16];
        macro_rules! get {
            ($xs:expr, $t:ty, $what:expr) => {{
                const W: usize = std::mem::size_of::<$t>();
                let xs = $xs;
                let mut done = 0;
                while done < xs.len() {
                    let k = (xs.len() - done).min(chunk.len() / W);
                    r.read_exact(&mut chunk[..k * W]).map_err(e($what))?;
                    for (x, c) in xs[done..done + k].iter_mut().zip(chunk.chunks_exact(W)) {
                        *x = <$t>::from_le_bytes(c.try_into().expect("width"));
                    }
                    done += k;
                }
            }};
        }
        get!(&mut b.frame_aux[..nf * aux_len], f32, "frame aux");
        get!(&mut b.obs_frame[..nt], u64, "observations");
        get!(&mut b.next_frame[..nt], u64, "next observations");
        get!(&mut b.action[..nt], u32, "actions");
        get!(&mut b.reward[..nt], f32, "rewards");
        let mut flags = vec![0u8; nt];
        r.read_exact(&mut flags).map_err(e("flags"))?;
        for (i, f) in flags.iter().enumerate() {
            b.terminated[i] = f & 1 != 0;
            b.truncated[i] = f & 2 != 0;
        }
        let mut end = [0u8; 8];
        r.read_exact(&mut end).map_err(e("end marker"))?;
        if &end != REPLAY_END {
            return Err("missing end marker (truncated or corrupt)".into());
        }
        Ok((b, tag))
    }
}

const REPLAY_MAGIC: &[u8; 8] = b"NAVRPL01";
const REPLAY_END: &[u8; 8] = b"NAVRPEND";

#[cfg(test)]
mod tests {
    use super::*;

    fn codec() -> ObsCodec {
        ObsCodec::new(
            vec![
                PlaneCodec::Tri { unknown: 0.5 },
                PlaneCodec::Bit,
                PlaneCodec::U8,
            ],
            10,
        )
    }

    #[test]
    fn codec_round_trip() {
        let c = codec();
        let mut map = vec![0.0f32; 30];
        for i in 0..10 {
            map[i] = [0.0, 1.0, 0.5][i % 3];
            map[10 + i] = (i % 2) as f32;
            map[20 + i] = i as f32 / 9.0;
        }
        let mut b = vec![0u8; c.bytes()];
        assert_eq!(c.bytes(), 3 + 2 + 10);
        c.encode(&map, &mut b);
        let mut out = vec![0.0f32; 30];
        c.decode(&b, &mut out);
        assert_eq!(out[..20], map[..20]);
        for i in 20..30 {
            assert!((out[i] - map[i]).abs() <= 0.5 / 255.0 + 1e-7);
        }
    }

    fn frame(v: f32) -> Vec<f32> {
        let mut m = vec![0.0f32; 30];
        m[20] = v;
        m
    }

    #[test]
    fn frames_shared_and_flags_kept_apart() {
        let mut r = ReplayBuffer::new(codec(), 1, 8);
        r.begin_episode(&frame(0.0), &[0.0]);
        r.push(1, 1.0, false, false, &frame(0.2), &[1.0]);
        r.push(2, 2.0, false, true, &frame(0.4), &[2.0]);
        r.begin_episode(&frame(0.6), &[3.0]);
        r.push(3, 3.0, true, false, &frame(0.8), &[4.0]);
        assert_eq!(r.len(), 3);
        let mut b = SampledBatch::default();
        r.get(1, &mut b);
        assert_eq!((b.actions[0], b.rewards[0]), (2, 2.0));
        assert_eq!((b.obs_aux[0], b.next_aux[0]), (1.0, 2.0));
        assert!(
            !b.terminated[0] && b.truncated[0],
            "a timeout must not mask the bootstrap"
        );
        r.get(2, &mut b);
        assert_eq!((b.obs_aux[0], b.next_aux[0]), (3.0, 4.0));
        assert!(b.terminated[0] && !b.truncated[0]);
    }

    #[test]
    fn n_step_returns_stop_at_episode_ends() {
        let mut r = ReplayBuffer::new(codec(), 1, 16);
        r.begin_episode(&frame(0.0), &[0.0]);
        r.push(0, 1.0, false, false, &frame(0.0), &[1.0]);
        r.push(0, 2.0, false, false, &frame(0.0), &[2.0]);
        r.push(0, 4.0, false, true, &frame(0.0), &[3.0]);
        r.begin_episode(&frame(0.0), &[10.0]);
        r.push(0, 8.0, true, false, &frame(0.0), &[11.0]);
        let mut b = SampledBatch::default();
        r.get_n(0, 3, 0.5, &mut b);
        assert_eq!(b.rewards[0], 1.0 + 0.5 * 2.0 + 0.25 * 4.0);
        assert_eq!((b.next_aux[0], b.discount[0]), (3.0, 0.125));
        assert!(
            b.truncated[0] && !b.terminated[0],
            "the timeout still bootstraps"
        );
        // Starting at the second transition, the window ends at the timeout (2 steps).
        r.get_n(1, 3, 0.5, &mut b);
        assert_eq!((b.rewards[0], b.discount[0]), (2.0 + 0.5 * 4.0, 0.25));
        // It never crosses into the next episode, and a terminal state has no bootstrap.
        r.get_n(2, 3, 0.5, &mut b);
        assert_eq!((b.rewards[0], b.next_aux[0]), (4.0, 3.0));
        r.get_n(3, 3, 0.5, &mut b);
        assert_eq!((b.rewards[0], b.discount[0]), (8.0, 0.0));
        assert!(b.terminated[0]);
    }

    #[test]
    fn ring_wraps_and_drops_oldest() {
        let mut r = ReplayBuffer::new(codec(), 1, 4);
        r.begin_episode(&frame(0.0), &[0.0]);
        for i in 1..=10 {
            r.push(i, i as f32, false, false, &frame(0.0), &[i as f32]);
        }
        assert_eq!(r.len(), 4);
        let mut b = SampledBatch::default();
        for k in 0..4 {
            r.get(k, &mut b);
            assert_eq!(b.actions[0], 7 + k);
            assert_eq!(b.obs_aux[0], (6 + k) as f32);
            assert_eq!(b.next_aux[0], (7 + k) as f32);
        }
    }

    #[test]
    fn short_episodes_evict_transitions_without_frames() {
        // One-step episodes need two frames per transition; the frame ring (4 + 0 + 2 = 6)
        // holds three such transitions, so the buffer keeps three, all intact.
        let mut r = ReplayBuffer::new(codec(), 1, 4);
        for i in 0..10 {
            r.begin_episode(&frame(0.0), &[i as f32]);
            r.push(i, 0.0, true, false, &frame(0.0), &[100.0 + i as f32]);
        }
        assert_eq!(r.len(), 3);
        let mut b = SampledBatch::default();
        for k in 0..3 {
            r.get(k, &mut b);
            assert_eq!(b.obs_aux[0], (7 + k) as f32);
            assert_eq!(b.next_aux[0], (107 + k) as f32);
        }
    }

    #[test]
    fn file_round_trip_is_exact_and_damage_is_an_error() {
        // Partly filled, then wrapped: both round-trip to the same bytes and the same batches.
        for pushes in [5usize, 23] {
            let mut r = ReplayBuffer::new(codec(), 2, 8);
            r.begin_episode(&frame(0.25), &[0.0, 1.0]);
            for i in 1..=pushes {
                let end = i % 7 == 0;
                let cut = !end && i % 11 == 0;
                let v = (i % 5) as f32 / 4.0;
                r.push(
                    i % 3,
                    i as f32 * 0.5,
                    end,
                    cut,
                    &frame(v),
                    &[i as f32, -1.0],
                );
                if end || cut {
                    r.begin_episode(&frame(v), &[i as f32, 0.0]);
                }
            }
            let mut bytes = Vec::new();
            r.write_to(77, &mut bytes).unwrap();
            let (back, tag) =
                ReplayBuffer::read_from(codec(), 2, 8, &mut bytes.as_slice()).unwrap();
            assert_eq!(tag, 77);
            let mut again = Vec::new();
            back.write_to(77, &mut again).unwrap();
            assert_eq!(again, bytes);
            assert_eq!(back.len(), r.len());
            let (mut a, mut b) = (SampledBatch::default(), SampledBatch::default());
            for k in 0..r.len() {
                r.get_n(k, 3, 0.9, &mut a);
                back.get_n(k, 3, 0.9, &mut b);
                assert_eq!(
                    (&a.obs, &a.next_obs, &a.next_aux),
                    (&b.obs, &b.next_obs, &b.next_aux)
                );
                assert_eq!(a.rewards, b.rewards);
                assert_eq!(a.terminated, b.terminated);
            }
            // Truncated, another capacity, not a buffer: errors, not panics.
            let cut = &bytes[..bytes.len() - 3];
            assert!(ReplayBuffer::read_from(codec(), 2, 8, &mut &cut[..]).is_err());
            let e = ReplayBuffer::read_from(codec(), 2, 9, &mut bytes.as_slice()).unwrap_err();
            assert!(e.contains("capacity"), "{e}");
            assert!(ReplayBuffer::read_from(codec(), 2, 8, &mut &b"junk"[..]).is_err());
        }
    }
}
