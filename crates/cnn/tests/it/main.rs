//! Integration tests of `nav-cnn`: PyTorch reference vectors (`shared/vectors`), gradient and
//! naive-reference property tests of every kernel, the reference network's shape, batch
//! invariance, and checkpoints (round trip, corrupt and mismatched files).

// Test code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

mod checkpoint;
mod kernels;
mod network;
mod vectors;

/// The reference CNN-DQN of `shared/anchors.md` (279,199 parameters, 6.30 MFLOP per sample):
/// the paper's network as `nav-cnn` ships it.
pub const REFERENCE: &str = nav_cnn::model::PAPER_MODEL_TOML;

/// A deterministic pseudo-random vector in [-1, 1).
pub fn rand_vec(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) as f32
        })
        .collect()
}
