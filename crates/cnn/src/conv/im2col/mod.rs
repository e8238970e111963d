//! The im2col path: each sample's im2col matrix in a caller-owned buffer, then one faer GEMM
//! (`forward`, `backward_weight`; `backward_input` multiplies by the transposed weights and
//! adds back with col2im).

mod backward_input;
mod backward_weight;
mod forward;

pub use backward_input::conv2d_backward_input;
pub use backward_weight::conv2d_backward_weight;
pub use forward::conv2d_forward;

use super::ConvShape;

/// Writes the im2col matrix of one sample (`depth x positions`, row `(ci, ky, kx)`) into the
/// first [`ConvShape::col_len`] values of `scratch` (which holds [`ConvShape::scratch_len`]).
///
/// A strided convolution first splits each input plane into `s²` phase planes
/// (`P[py][px][r][c] = in[r·s + py][c·s + px]`); tap `(ky, kx)` then reads one phase plane at a
/// constant offset, so every im2col row is a run of contiguous copies instead of a stride-`s`
/// gather (measured 4x faster on the reference network's first layer).
pub fn im2col(shape: &ConvShape, input: &[f32], scratch: &mut [f32]) {
    debug_assert_eq!(input.len(), shape.in_len());
    let (col, rest) = scratch.split_at_mut(shape.col_len());
    if shape.stride == 1 {
        im2col_direct(shape, input, col, 1);
        return;
    }
    let s = shape.stride;
    let (ih, iw) = (shape.in_h, shape.in_w);
    let (ph, pw) = (ih.div_ceil(s), iw.div_ceil(s));
    let phases = &mut rest[..shape.phase_len()];
    for ci in 0..shape.cin {
        let plane = &input[ci * ih * iw..(ci + 1) * ih * iw];
        for py in 0..s {
            for px in 0..s {
                let dst = &mut phases[((ci * s + py) * s + px) * ph * pw..][..ph * pw];
                for r in 0..ph {
                    let y = r * s + py;
                    let drow = &mut dst[r * pw..(r + 1) * pw];
                    if y >= ih {
                        drow.fill(0.0);
                        continue;
                    }
                    // Columns px, px + s, ... of the row; past the edge, zeros.
                    let src = &plane[(y * iw + px).min((y + 1) * iw)..(y + 1) * iw];
                    let valid = src.len().div_ceil(s);
                    deinterleave(&mut drow[..valid], src, s);
                    drow[valid..].fill(0.0);
                }
            }
        }
    }
    let (oh, ow, p, k) = (
        shape.out_h(),
        shape.out_w(),
        shape.padding as isize,
        shape.kernel,
    );
    let np = oh * ow;
    let (si, phi, pwi) = (s as isize, ph as isize, pw as isize);
    for ci in 0..shape.cin {
        for ky in 0..k {
            let dy = ky as isize - p;
            let (py, ry) = (dy.rem_euclid(si), dy.div_euclid(si));
            // Rows of phase py that come from real input rows.
            let rows_valid = ((ih as isize - py) + si - 1) / si;
            for kx in 0..k {
                let dx = kx as isize - p;
                let (px, rx) = (dx.rem_euclid(si), dx.div_euclid(si));
                let cols_valid = ((iw as isize - px) + si - 1) / si;
                let ph_plane =
                    &phases[((ci * s + py as usize) * s + px as usize) * ph * pw..][..ph * pw];
                let row = &mut col[((ci * k + ky) * k + kx) * np..][..np];
                // Output columns ox with 0 <= ox + rx < cols_valid.
                let lo = (-rx).clamp(0, ow as isize) as usize;
                let hi = (cols_valid - rx).clamp(lo as isize, ow as isize) as usize;
                for oy in 0..oh {
                    let dst = &mut row[oy * ow..(oy + 1) * ow];
                    let r = oy as isize + ry;
                    if r < 0 || r >= rows_valid || r >= phi {
                        dst.fill(0.0);
                        continue;
                    }
                    dst[..lo].fill(0.0);
                    dst[hi..].fill(0.0);
                    if hi > lo {
                        let c0 = (lo as isize + rx) as usize;
                        debug_assert!(c0 + (hi - lo) <= pwi as usize);
                        let src = &ph_plane[r as usize * pw + c0..r as usize * pw + c0 + (hi - lo)];
                        dst[lo..hi].copy_from_slice(src);
                    }
                }
            }
        }
    }
}

fn im2col_direct(shape: &ConvShape, input: &[f32], col: &mut [f32], _s: usize) {
    let (oh, ow, s, p, k) = (
        shape.out_h(),
        shape.out_w(),
        shape.stride,
        shape.padding,
        shape.kernel,
    );
    let (ih, iw) = (shape.in_h, shape.in_w);
    let np = oh * ow;
    for ci in 0..shape.cin {
        let plane = &input[ci * ih * iw..(ci + 1) * ih * iw];
        for ky in 0..k {
            for kx in 0..k {
                let row = &mut col[((ci * k + ky) * k + kx) * np..][..np];
                let (lo, hi) = shape.valid_ox(kx);
                for oy in 0..oh {
                    let dst = &mut row[oy * ow..(oy + 1) * ow];
                    let iy = (oy * s + ky) as isize - p as isize;
                    if iy < 0 || iy >= ih as isize {
                        dst.fill(0.0);
                        continue;
                    }
                    let src = &plane[iy as usize * iw..(iy as usize + 1) * iw];
                    dst[..lo].fill(0.0);
                    dst[hi..].fill(0.0);
                    let x0 = lo * s + kx - p;
                    for (j, d) in dst[lo..hi].iter_mut().enumerate() {
                        *d = src[x0 + j * s];
                    }
                }
            }
        }
    }
}

/// `dst[j] = src[j·s]`. For s = 2 the values move 8 at a time through fixed-size arrays, which
/// compile to vector shuffles instead of one scalar load and store per value (`perf` showed that
/// scalar gather as the hottest instruction of a train step).
#[inline(always)]
fn deinterleave(dst: &mut [f32], src: &[f32], s: usize) {
    let n = dst.len();
    let mut j = 0;
    if s == 2 {
        while j + 8 <= n && 2 * j + 16 <= src.len() {
            let a: [f32; 16] = src[2 * j..2 * j + 16].try_into().expect("16 values");
            let out: [f32; 8] = [a[0], a[2], a[4], a[6], a[8], a[10], a[12], a[14]];
            dst[j..j + 8].copy_from_slice(&out);
            j += 8;
        }
    }
    for (d, k) in dst[j..].iter_mut().zip(j..) {
        *d = src[k * s];
    }
}

/// Adds the im2col-shaped gradient `col` back onto the input gradient `dx` of one sample.
pub fn col2im_add(shape: &ConvShape, col: &[f32], dx: &mut [f32]) {
    let (oh, ow, s, p, k) = (
        shape.out_h(),
        shape.out_w(),
        shape.stride,
        shape.padding,
        shape.kernel,
    );
    let (ih, iw) = (shape.in_h, shape.in_w);
    let np = oh * ow;
    for ci in 0..shape.cin {
        let plane = &mut dx[ci * ih * iw..(ci + 1) * ih * iw];
        for ky in 0..k {
            for kx in 0..k {
                let row = &col[((ci * k + ky) * k + kx) * np..][..np];
                let (lo, hi) = shape.valid_ox(kx);
                for oy in 0..oh {
                    let iy = (oy * s + ky) as isize - p as isize;
                    if iy < 0 || iy >= ih as isize {
                        continue;
                    }
                    let dst = &mut plane[iy as usize * iw..(iy as usize + 1) * iw];
                    let src = &row[oy * ow..(oy + 1) * ow];
                    let x0 = lo * s + kx - p;
                    for j in 0..hi - lo {
                        dst[x0 + j * s] += src[lo + j];
                    }
                }
            }
        }
    }
}
