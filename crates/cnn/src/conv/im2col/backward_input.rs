//! Convolution backward, input: `dx_n += col2im(wᵀ · dy_n)`.

use super::col2im_add;
use crate::conv::ConvShape;
use crate::gemm::{Threads, gemm};

/// Accumulates the input gradient of `batch` samples into `dx` (`batch x cin x H x W`; callers
/// zero it first, or not, to sum over the branches of a multi-scale block).
#[allow(clippy::too_many_arguments)]
pub fn conv2d_backward_input(
    shape: &ConvShape,
    w: &[f32],
    dy: &[f32],
    dy_stride: usize,
    batch: usize,
    dx: &mut [f32],
    col: &mut [f32],
    threads: Threads,
) {
    assert_eq!(
        dx.len(),
        batch * shape.in_len(),
        "conv2d_backward_input: dx for {shape:?} x {batch}"
    );
    let np = shape.out_positions();
    let col = &mut col[..shape.scratch_len()];
    for n in 0..batch {
        let g = &dy[n * dy_stride..n * dy_stride + shape.out_len()];
        gemm(
            &mut col[..shape.col_len()],
            w,
            g,
            (shape.depth(), shape.cout, np),
            true,
            false,
            false,
            threads,
        );
        col2im_add(
            shape,
            &col[..shape.col_len()],
            &mut dx[n * shape.in_len()..(n + 1) * shape.in_len()],
        );
    }
}
