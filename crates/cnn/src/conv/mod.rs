//! 2D convolution (cross-correlation, as PyTorch's `conv2d`), NCHW, any kernel size, stride and
//! zero padding, two ways: [`direct`], SIMD kernels on phase planes (the forward pass, the
//! weight and the input gradients; what a [`crate::Network`] runs by default), and
//! [`im2col`], an im2col matrix in a caller-owned buffer and one faer GEMM per sample (the
//! plain method: the benchmarks' baseline and the tests' cross-check).
//!
//! `out[n, co, oy, ox] = b[co] + Σ_{ci,ky,kx} in[n, ci, oy·s − p + ky, ox·s − p + kx] · w[co, ci, ky, kx]`
//! with taps outside the input reading 0. [`ConvShape`] owns the output-size formula.

pub mod direct;
pub mod im2col;

pub use im2col::{conv2d_backward_input, conv2d_backward_weight, conv2d_forward};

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
