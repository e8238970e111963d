//! Measures a fully connected layer's forward two ways, interleaved, on one thread: faer's
//! GEMM on the `[out, in]` weights (which it packs for every product) against the
//! matrix-vector rows of `nav_cnn::gemv::gemv_rows`, at the shapes that decide
//! `nav_cnn::linear::GEMV_MIN_INPUTS`. Medians of 21 rounds.
//!
//! `cargo run --release -p nav-cnn --features bench-fixtures --example wide_linear`

use nav_cnn::Threads;
use nav_cnn::bench_fixtures::inputs;
use nav_cnn::gemm::gemm;
use std::time::Instant;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let isa = nav_cnn::simd::isa();
    println!("kernels: {isa:?}");
    println!("| batch x in -> out | faer GEMM ms | gemv rows ms | ratio |");
    println!("|---|---|---|---|");
    for (batch, inp, out) in [
        (1, 16384, 256),
        (5, 16384, 256),
        (16, 16384, 256),
        (32, 16384, 256),
        (100, 16384, 256),
        (16, 2048, 128),
        (64, 2048, 128),
        (16, 256, 256),
    ] {
        let x = inputs(batch * inp, 1);
        let w = inputs(out * inp, 2);
        let bias = vec![0.0f32; out];
        let (mut y1, mut y2) = (vec![0.0f32; batch * out], vec![0.0f32; batch * out]);
        let (mut t1, mut t2) = (Vec::new(), Vec::new());
        for _ in 0..21 {
            let s = Instant::now();
            gemm(
                &mut y1,
                &x,
                &w,
                (batch, inp, out),
                false,
                true,
                false,
                Threads::Seq,
            );
            t1.push(s.elapsed().as_secs_f64() * 1e3);
            let s = Instant::now();
            nav_cnn::gemv::gemv_rows(isa, &w, &x, inp, &bias, &mut y2, false);
            t2.push(s.elapsed().as_secs_f64() * 1e3);
        }
        let (a, b) = (median(t1), median(t2));
        println!(
            "| {batch} x {inp} -> {out} | {a:.3} | {b:.3} | {:.2} |",
            b / a
        );
    }
}
