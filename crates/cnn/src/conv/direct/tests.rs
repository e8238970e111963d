//! Kernel tests shared by the passes: every instruction set against im2col and naive sums.

use super::*;
use crate::conv::ConvShape;
use crate::conv::conv2d_forward;
use crate::gemm::Threads;
use crate::simd::Isa;

/// Deterministic test values.
pub(crate) fn data(n: usize, k: f32) -> Vec<f32> {
    (0..n).map(|i| ((i as f32) * k).sin()).collect()
}

/// Convolution ops (branch lists) the kernel tests run over.
pub(crate) fn shapes() -> Vec<Vec<ConvShape>> {
    let c = |cin, cout, kernel, stride, padding, in_h, in_w| ConvShape {
        cin,
        cout,
        kernel,
        stride,
        padding,
        in_h,
        in_w,
    };
    vec![
        // The reference network's layers (multi-scale first layer as one op).
        vec![c(4, 8, 3, 2, 1, 64, 64), c(4, 8, 5, 2, 2, 64, 64)],
        vec![c(16, 32, 3, 2, 1, 32, 32)],
        vec![c(32, 32, 3, 2, 1, 16, 16)],
        // Odd sizes, stride 1 and 3, no padding, channel counts off the tiles.
        vec![c(3, 5, 3, 1, 1, 7, 9), c(3, 2, 5, 1, 2, 7, 9)],
        vec![c(2, 11, 4, 3, 0, 13, 20)],
        vec![c(1, 3, 1, 1, 0, 5, 5)],
        vec![c(5, 9, 3, 2, 0, 9, 40)],
        // Channel-major on AVX-512 (rows of at most 8), a partial block of channels.
        vec![c(3, 20, 3, 1, 1, 5, 7)],
        vec![c(20, 6, 3, 2, 1, 12, 12)],
        vec![c(3, 4, 2, 2, 0, 7, 7)],
        vec![c(40, 3, 3, 1, 1, 6, 5)],
    ]
}

/// Calls `f(isa, layout, planes, branches)` for every case of [`shapes`] on every level the
/// CPU has, with the phase planes of an input made by [`data`] with factor `k`.
fn each_case(k: f32, mut f: impl FnMut(Isa, &PhaseGeom, &[f32], &[f32], &[ConvShape])) {
    for branches in shapes() {
        let x = data(branches[0].in_len(), k);
        for isa in Isa::available() {
            let g = PhaseGeom::new(&branches, isa).expect("compatible branches");
            let mut planes = g.new_planes();
            g.build(isa, &x, &mut planes);
            f(isa, &g, &planes, &x, &branches);
        }
    }
}

#[test]
fn forward_matches_im2col_on_every_isa() {
    each_case(0.37, |isa, g, planes, x, branches| {
        for (bi, s) in branches.iter().enumerate() {
            let w = data(s.weight_len(), 0.11 + bi as f32);
            let b = data(s.cout, 0.7);
            let mut want = vec![0.0; s.out_len()];
            let mut col = vec![0.0; s.scratch_len()];
            conv2d_forward(
                s,
                x,
                &w,
                &b,
                1,
                &mut want,
                s.out_len(),
                true,
                &mut col,
                Threads::Seq,
            );
            let mut got = vec![f32::NAN; s.out_len()];
            let taps = g.tap_offsets(s);
            let mut wpk = Vec::new();
            pack_weights(isa, g, &w, s.cout, &mut wpk);
            forward_sample(isa, g, planes, &taps, &wpk, &b, &mut got, true);
            for (i, (a, e)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (a - e).abs() <= 1e-4 * (1.0 + e.abs()),
                    "{isa:?} {s:?} output {i}: {a} vs {e}"
                );
            }
        }
    });
}

#[test]
fn weight_grad_matches_naive_on_every_isa() {
    each_case(0.29, |isa, g, planes, x, branches| {
        for s in branches {
            let (oh, ow, k) = (s.out_h(), s.out_w(), s.kernel);
            let dy = data(s.out_len(), 0.53);
            let dys = g.owv();
            let mut dyp = vec![0.0; s.cout * oh * dys];
            for co in 0..s.cout {
                for oy in 0..oh {
                    dyp[(co * oh + oy) * dys..][..ow]
                        .copy_from_slice(&dy[(co * oh + oy) * ow..][..ow]);
                }
            }
            let taps = g.tap_offsets(s);
            let mut dwv = vec![0.0; s.weight_len() * g.lanes];
            weight_grad_sample(isa, g, planes, &taps, &dyp, dys, s.cout, &mut dwv);
            let mut got = vec![0.0; s.weight_len()];
            reduce_lanes(&dwv, g.lanes, &mut got);
            for co in 0..s.cout {
                for ci in 0..s.cin {
                    for ky in 0..k {
                        for kx in 0..k {
                            let mut want = 0.0f64;
                            for oy in 0..oh {
                                for ox in 0..ow {
                                    let iy = (oy * s.stride + ky) as isize - s.padding as isize;
                                    let ix = (ox * s.stride + kx) as isize - s.padding as isize;
                                    if iy < 0
                                        || ix < 0
                                        || iy >= s.in_h as isize
                                        || ix >= s.in_w as isize
                                    {
                                        continue;
                                    }
                                    want += dy[(co * oh + oy) * ow + ox] as f64
                                        * x[(ci * s.in_h + iy as usize) * s.in_w + ix as usize]
                                            as f64;
                                }
                            }
                            let i = ((co * s.cin + ci) * k + ky) * k + kx;
                            assert!(
                                (got[i] as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()),
                                "{isa:?} {s:?} dw {i}: {} vs {want}",
                                got[i]
                            );
                        }
                    }
                }
            }
        }
    });
}
