//! 2D convolution (cross-correlation, as PyTorch's `conv2d`), NCHW, any kernel size, stride and
//! zero padding, by im2col into a caller-owned buffer and one faer GEMM per sample.
//!
//! `out[n, co, oy, ox] = b[co] + Σ_{ci,ky,kx} in[n, ci, oy·s − p + ky, ox·s − p + kx] · w[co, ci, ky, kx]`
//! with taps outside the input reading 0. [`ConvShape`] owns the output-size formula.

mod backward_input;
mod backward_weight;
pub mod direct;
pub mod direct_back;
mod forward;

pub use backward_input::conv2d_backward_input;
pub use backward_weight::conv2d_backward_weight;
pub use forward::conv2d_forward;

/// The geometry of one convolution: channels, kernel, stride, padding and input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvShape {
    /// Input channels.
    pub cin: usize,
    /// Output channels.
    pub cout: usize,
    /// Kernel height and width (square kernels: equal).
    pub kernel: usize,
    /// Stride (both axes).
    pub stride: usize,
    /// Zero padding on all four sides.
    pub padding: usize,
    /// Input height.
    pub in_h: usize,
    /// Input width.
    pub in_w: usize,
}

impl ConvShape {
    /// Output height, `(H + 2p − k) / s + 1` (0 if the kernel does not fit).
    pub fn out_h(&self) -> usize {
        (self.in_h + 2 * self.padding)
            .checked_sub(self.kernel)
            .map_or(0, |d| d / self.stride + 1)
    }
    /// Output width.
    pub fn out_w(&self) -> usize {
        (self.in_w + 2 * self.padding)
            .checked_sub(self.kernel)
            .map_or(0, |d| d / self.stride + 1)
    }
    /// Output positions per channel.
    pub fn out_positions(&self) -> usize {
        self.out_h() * self.out_w()
    }
    /// GEMM depth: `cin · k · k`.
    pub fn depth(&self) -> usize {
        self.cin * self.kernel * self.kernel
    }
    /// Values of one input sample.
    pub fn in_len(&self) -> usize {
        self.cin * self.in_h * self.in_w
    }
    /// Values of one output sample.
    pub fn out_len(&self) -> usize {
        self.cout * self.out_positions()
    }
    /// Weight values `cout · cin · k · k`.
    pub fn weight_len(&self) -> usize {
        self.cout * self.depth()
    }
    /// Size of the im2col matrix of one sample (`depth · out_positions`).
    pub fn col_len(&self) -> usize {
        self.depth() * self.out_positions()
    }
    /// Size of the scratch buffer the kernels take: the im2col matrix plus, for strided
    /// convolutions, the input split into `stride²` phase planes.
    pub fn scratch_len(&self) -> usize {
        self.col_len() + if self.stride > 1 { self.phase_len() } else { 0 }
    }
    fn phase_len(&self) -> usize {
        let (ph, pw) = (
            self.in_h.div_ceil(self.stride),
            self.in_w.div_ceil(self.stride),
        );
        self.cin * self.stride * self.stride * ph * pw
    }
    /// Forward FLOPs per sample (2 per multiply-add).
    pub fn flops(&self) -> u64 {
        2 * (self.cout * self.depth() * self.out_positions()) as u64
    }

    /// The range of output columns `ox` whose tap `kx` lands inside the input.
    #[inline]
    fn valid_ox(&self, kx: usize) -> (usize, usize) {
        let (s, p, ow) = (self.stride, self.padding, self.out_w());
        // ix = ox·s + kx − p must satisfy 0 <= ix < in_w.
        let lo = if kx >= p { 0 } else { (p - kx).div_ceil(s) };
        let hi = if self.in_w + p > kx {
            ((self.in_w + p - kx - 1) / s + 1).min(ow)
        } else {
            0
        };
        (lo.min(hi), hi)
    }
}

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
