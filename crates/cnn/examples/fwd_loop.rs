//! Profiling aid: the batch-1 forward of the default network in a loop, for `perf record`
//! (`cargo run --release -p nav-cnn --example fwd_loop -- 20000`).

// Example code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

fn main() {
    let cfg = nav_cnn::ModelConfig::paper();
    let mut net = nav_cnn::Network::new(&cfg, 1).unwrap();
    let x: Vec<f32> = (0..net.input_len()).map(|i| (i % 7) as f32 / 7.0).collect();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20000);
    let t = std::time::Instant::now();
    let mut s = 0.0;
    for _ in 0..n {
        s += net.forward(&x, &[], 1)[0];
    }
    println!(
        "{:.1} µs per forward (checksum {s})",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}
