//! Convolution backward, weight and bias: `dw += Σ_n dy_n · col_nᵀ`, `db += Σ_n Σ_p dy_n`.
//! The im2col matrix is rebuilt from the input rather than kept from the forward pass: at
//! batch 128 keeping it would cost 50 MB for the 5x5 branch alone, and rebuilding is cheap.

use super::im2col;
use crate::conv::ConvShape;
use crate::gemm::{Threads, gemm};

/// Accumulates the weight and bias gradients of `batch` samples into `dw` and `db`.
/// `dy` holds each sample's output gradient at stride `dy_stride`.
#[allow(clippy::too_many_arguments)]
pub fn conv2d_backward_weight(
    shape: &ConvShape,
    x: &[f32],
    dy: &[f32],
    dy_stride: usize,
    batch: usize,
    dw: &mut [f32],
    db: &mut [f32],
    col: &mut [f32],
    threads: Threads,
) {
    assert_eq!(
        dw.len(),
        shape.weight_len(),
        "conv2d_backward_weight: dw for {shape:?}"
    );
    assert_eq!(
        db.len(),
        shape.cout,
        "conv2d_backward_weight: db for {shape:?}"
    );
    let np = shape.out_positions();
    let col = &mut col[..shape.scratch_len()];
    for n in 0..batch {
        im2col(shape, &x[n * shape.in_len()..(n + 1) * shape.in_len()], col);
        let g = &dy[n * dy_stride..n * dy_stride + shape.out_len()];
        gemm(
            dw,
            g,
            &col[..shape.col_len()],
            (shape.cout, np, shape.depth()),
            false,
            true,
            true,
            threads,
        );
        for (co, row) in g.chunks_exact(np).enumerate() {
            db[co] += row.iter().sum::<f32>();
        }
    }
}
