//! Fully connected layer, `y = x · Wᵀ + b` with `W` stored `[out, in]` (PyTorch's layout).

use crate::gemm::{Threads, gemm};

/// Largest batch computed as one matrix-vector product per sample (each streams the weights
/// once; from here on a GEMM's reuse of the weights wins).
pub const GEMV_MAX_BATCH: usize = 4;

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
    if batch <= GEMV_MAX_BATCH {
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
