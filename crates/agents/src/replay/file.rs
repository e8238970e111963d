//! The buffer on disk (format `NAVRPL03`; `NAVRPL02` and `NAVRPL01` still read), saved with every
//! checkpoint when `train.save_replay` is on, so a resumed run continues bit for bit.

use super::*;

impl ReplayBuffer {
    /// Writes the buffer to `w` (format `NAVRPL03`: a header of sizes and counters, then the
    /// used part of every array, little-endian, the safety filter's verdicts and the continuous
    /// commands last, then an end marker; `NAVRPL02` files, without the commands, are read
    /// with zero commands, `NAVRPL01` files, without the verdicts either, with zero verdicts
    /// too), tagged with `tag` (the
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
        put!(&self.unsafe_actions[..nt]);
        put!(self.command[..nt].iter().flatten());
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
        let (labelled, commands) = match &magic {
            m if m == REPLAY_MAGIC => (true, true),
            m if m == REPLAY_MAGIC_V2 => (true, false),
            m if m == REPLAY_MAGIC_V1 => (false, false),
            _ => {
                return Err(
                    "not a replay buffer file (expected NAVRPL03, NAVRPL02 or NAVRPL01)".into(),
                );
            }
        };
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
        if labelled {
            get!(&mut b.unsafe_actions[..nt], u64, "unsafe actions");
        }
        if commands {
            let mut flat = vec![0f32; 2 * nt];
            get!(&mut flat[..], f32, "commands");
            for (c, f) in b.command[..nt].iter_mut().zip(flat.chunks_exact(2)) {
                *c = [f[0], f[1]];
            }
        }
        let mut end = [0u8; 8];
        r.read_exact(&mut end).map_err(e("end marker"))?;
        if &end != REPLAY_END {
            return Err("missing end marker (truncated or corrupt)".into());
        }
        Ok((b, tag))
    }
}

const REPLAY_MAGIC: &[u8; 8] = b"NAVRPL03";
/// The format before the continuous commands were stored.
const REPLAY_MAGIC_V2: &[u8; 8] = b"NAVRPL02";
/// The format before the safety filter's verdicts were stored.
const REPLAY_MAGIC_V1: &[u8; 8] = b"NAVRPL01";
const REPLAY_END: &[u8; 8] = b"NAVRPEND";
