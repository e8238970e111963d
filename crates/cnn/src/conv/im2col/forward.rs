//! Convolution forward: im2col into the caller's scratch, one GEMM per sample, then bias and an
//! optional fused ReLU in the same pass over the output (no second sweep over memory).

use super::im2col;
use crate::conv::ConvShape;
use crate::gemm::{Threads, gemm};

/// `out = conv(x, w) + b`, then `max(0, ·)` if `relu`. `x` is `batch x cin x H x W`, `out` is
/// `batch x cout x oh x ow` with each sample's block written at stride `out_stride` (which lets
/// a branch of a multi-scale block write straight into its channel slice of the concatenation);
/// `col` is scratch of at least [`ConvShape::scratch_len`] values.
#[allow(clippy::too_many_arguments)]
pub fn conv2d_forward(
    shape: &ConvShape,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    batch: usize,
    out: &mut [f32],
    out_stride: usize,
    relu: bool,
    col: &mut [f32],
    threads: Threads,
) {
    assert_eq!(
        x.len(),
        batch * shape.in_len(),
        "conv2d_forward: input for {shape:?} x {batch}"
    );
    assert_eq!(
        w.len(),
        shape.weight_len(),
        "conv2d_forward: weight for {shape:?}"
    );
    assert_eq!(b.len(), shape.cout, "conv2d_forward: bias for {shape:?}");
    let np = shape.out_positions();
    let col = &mut col[..shape.scratch_len()];
    for n in 0..batch {
        im2col(shape, &x[n * shape.in_len()..(n + 1) * shape.in_len()], col);
        let o = &mut out[n * out_stride..n * out_stride + shape.out_len()];
        gemm(
            o,
            w,
            &col[..shape.col_len()],
            (shape.cout, shape.depth(), np),
            false,
            false,
            false,
            threads,
        );
        for (co, row) in o.chunks_exact_mut(np).enumerate() {
            let bias = b[co];
            if relu {
                row.iter_mut().for_each(|v| *v = (*v + bias).max(0.0));
            } else {
                row.iter_mut().for_each(|v| *v += bias);
            }
        }
    }
}
