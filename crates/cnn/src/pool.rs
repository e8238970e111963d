//! Max pooling (no padding), with the argmax kept for the backward pass.

/// Geometry of a max pool over `c` planes of `h x w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolShape {
    /// Channels.
    pub c: usize,
    /// Input height.
    pub in_h: usize,
    /// Input width.
    pub in_w: usize,
    /// Window side.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
}

impl PoolShape {
    /// Output height `(H − k) / s + 1` (0 if the window does not fit).
    pub fn out_h(&self) -> usize {
        self.in_h
            .checked_sub(self.kernel)
            .map_or(0, |d| d / self.stride + 1)
    }
    /// Output width.
    pub fn out_w(&self) -> usize {
        self.in_w
            .checked_sub(self.kernel)
            .map_or(0, |d| d / self.stride + 1)
    }
    /// Values of one input sample.
    pub fn in_len(&self) -> usize {
        self.c * self.in_h * self.in_w
    }
    /// Values of one output sample.
    pub fn out_len(&self) -> usize {
        self.c * self.out_h() * self.out_w()
    }
}

/// Forward over `batch` samples; `argmax[i]` receives the input index (within the sample) of
/// output `i`'s maximum (the first one on ties, as PyTorch).
pub fn maxpool_forward(sh: &PoolShape, x: &[f32], batch: usize, y: &mut [f32], argmax: &mut [u32]) {
    let (oh, ow) = (sh.out_h(), sh.out_w());
    for n in 0..batch {
        let xs = &x[n * sh.in_len()..(n + 1) * sh.in_len()];
        for c in 0..sh.c {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut best = f32::NEG_INFINITY;
                    let mut at = 0usize;
                    for ky in 0..sh.kernel {
                        for kx in 0..sh.kernel {
                            let i =
                                (c * sh.in_h + oy * sh.stride + ky) * sh.in_w + ox * sh.stride + kx;
                            if xs[i] > best || (ky == 0 && kx == 0) {
                                best = xs[i];
                                at = i;
                            }
                        }
                    }
                    let o = n * sh.out_len() + (c * oh + oy) * ow + ox;
                    y[o] = best;
                    argmax[o] = at as u32;
                }
            }
        }
    }
}

/// Backward: `dx` (zeroed here) receives each output gradient at its argmax.
pub fn maxpool_backward(sh: &PoolShape, dy: &[f32], argmax: &[u32], batch: usize, dx: &mut [f32]) {
    dx.fill(0.0);
    for n in 0..batch {
        for o in 0..sh.out_len() {
            let k = n * sh.out_len() + o;
            dx[n * sh.in_len() + argmax[k] as usize] += dy[k];
        }
    }
}
