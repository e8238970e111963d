//! Inputs shared by the benchmarks (`cargo bench -p nav-cnn` and `nav bench cnn`), so both
//! time the network on the same data.

/// `n` deterministic pseudo-random values in [0, 1) (local-map-like), from `seed` (xorshift).
pub fn inputs(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        })
        .collect()
}
