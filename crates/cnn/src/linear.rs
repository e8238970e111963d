//! Fully connected layer, `y = x · Wᵀ + b` with `W` stored `[out, in]` (PyTorch's layout).

use crate::gemm::{Threads, gemm};

/// Largest batch computed as one matrix-vector product per sample (each streams the weights
/// once; from here on a GEMM's reuse of the weights wins).
pub const GEMV_MAX_BATCH: usize = 4;

/// Inputs from which a layer is computed as matrix-vector products at every batch size: a
/// GEMM library packs (transposes) the whole `[out, in]` weight matrix for each product, and
/// for the standard DQN's 16,384 -> 256 layer at batch 16 (a shard of its training batch)
/// that made faer's product 3.4-3.6 ms against 2.4-2.6 ms for [`crate::gemv::gemv_rows`] on
/// the AVX2 machine (`cargo run --release -p nav-cnn --features bench-fixtures --example
/// wide_linear`). Below it, at the default CNN's 2,048 -> 128 layer at batch 64, faer is as
/// fast or faster (0.42-0.49 against 0.50-0.51 ms), and moving it would change the CNN's bits.
pub const GEMV_MIN_INPUTS: usize = 8192;

/// `y (batch x out) = x (batch x inp) · wᵀ + b`, then `max(0, ·)` if `relu`.
#[allow(clippy::too_many_arguments)]
pub fn linear_forward(
    x: &[f32],
    w: &[f32],
    b: &[f32],
    (batch, inp, out): (usize, usize, usize),
    y: &mut [f32],
    relu: bool,
    threads: Threads,
) {
    assert_eq!(
        b.len(),
        out,
        "linear_forward: bias has {} values for {out} outputs",
        b.len()
    );
    if batch <= GEMV_MAX_BATCH || inp >= GEMV_MIN_INPUTS {
        // Row by row the bits of a batch-1 product, each weight read once for all rows.
        let (x, y) = (&x[..batch * inp], &mut y[..batch * out]);
        crate::gemv::gemv_rows(crate::simd::isa(), w, x, inp, b, y, relu);
        return;
    }
    gemm(y, x, w, (batch, inp, out), false, true, false, threads);
    for row in y.chunks_exact_mut(out) {
        for (v, &bias) in row.iter_mut().zip(b) {
            *v = if relu {
                (*v + bias).max(0.0)
            } else {
                *v + bias
            };
        }
    }
}

/// Accumulates `dw += dyᵀ · x`, `db += Σ dy`, and writes `dx = dy · w` when given.
#[allow(clippy::too_many_arguments)]
pub fn linear_backward(
    x: &[f32],
    w: &[f32],
    dy: &[f32],
    (batch, inp, out): (usize, usize, usize),
    dw: &mut [f32],
    db: &mut [f32],
    dx: Option<&mut [f32]>,
    threads: Threads,
) {
    linear_backward_into(x, w, dy, (batch, inp, out), (dw, db), dx, true, threads);
}

/// [`linear_backward`], or with `accumulate` false `dw = dyᵀ · x` written over whatever `dw`
/// held (the same bits as accumulating into zeros: the GEMM adds its product to 0 exactly),
/// `db` still accumulated.
#[allow(clippy::too_many_arguments)]
pub fn linear_backward_into(
    x: &[f32],
    w: &[f32],
    dy: &[f32],
    (batch, inp, out): (usize, usize, usize),
    (dw, db): (&mut [f32], &mut [f32]),
    dx: Option<&mut [f32]>,
    accumulate: bool,
    threads: Threads,
) {
    gemm(
        dw,
        dy,
        x,
        (out, batch, inp),
        true,
        false,
        accumulate,
        threads,
    );
    for row in dy.chunks_exact(out) {
        for (d, &g) in db.iter_mut().zip(row) {
            *d += g;
        }
    }
    if let Some(dx) = dx {
        gemm(dx, dy, w, (batch, out, inp), false, false, false, threads);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A layer at least `GEMV_MIN_INPUTS` wide gives every row of a batch the bits of its
    /// batch-1 product, at batch sizes on both sides of `GEMV_MAX_BATCH`, and values within
    /// rounding of the f64 product.
    #[test]
    fn wide_layer_rows_have_batch_one_bits() {
        let (inp, out) = (GEMV_MIN_INPUTS + 3, 5);
        let w: Vec<f32> = (0..inp * out)
            .map(|i| (i as f32 * 0.37).sin() * 0.1)
            .collect();
        let b: Vec<f32> = (0..out).map(|i| i as f32 * 0.1 - 0.2).collect();
        for batch in [2, 5, 16] {
            let x: Vec<f32> = (0..batch * inp).map(|i| (i as f32 * 0.11).cos()).collect();
            let mut y = vec![f32::NAN; batch * out];
            linear_forward(&x, &w, &b, (batch, inp, out), &mut y, true, Threads::Seq);
            for k in 0..batch {
                let mut y1 = vec![f32::NAN; out];
                let xk = &x[k * inp..(k + 1) * inp];
                linear_forward(xk, &w, &b, (1, inp, out), &mut y1, true, Threads::Seq);
                for o in 0..out {
                    assert_eq!(
                        y[k * out + o].to_bits(),
                        y1[o].to_bits(),
                        "batch {batch} row {k}"
                    );
                    let want = (0..inp).fold(f64::from(b[o]), |s, i| {
                        s + f64::from(w[o * inp + i]) * f64::from(xk[i])
                    });
                    let want = want.max(0.0);
                    assert!((f64::from(y1[o]) - want).abs() < 1e-3 * (1.0 + want.abs()));
                }
            }
        }
    }
}
