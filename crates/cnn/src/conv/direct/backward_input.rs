//! Input gradient of a convolution by the direct kernels, without im2col or col2im.
//!
//! In the phase-plane view (`conv::direct`) the forward pass reads plane `(py, px)` only through
//! the taps `(ky, kx)` of that phase, at row/column offsets `(ry, rx) = ((ky + shift) / s,
//! (kx + shift) / s)`. So the gradient of phase plane `(py, px)` is a stride-1 correlation of
//! the output gradient, zero-padded, with those taps: `dP[ci][r][c] = Σ_co Σ_(ky,kx) w[co][ci][ky]
//! [kx] · dy[co][r − ry][c − rx]`. Each phase is therefore one call of the forward kernel, with
//! the output gradient's channels as its input and the input's channels as its output, and the
//! phase planes then interleave back into the input gradient (stride 2: even and odd columns
//! merged 8 or 16 at a time). Only the real taps of each phase are computed: for a 3x3 stride-2
//! kernel the four phases have 4, 2, 2 and 1 taps, 9 in all, as many as the forward pass.

use super::forward::{forward_sample, pack_weights};
use super::planes::{PhaseGeom, phase_span};
use crate::conv::ConvShape;
use crate::simd::{Isa, Level};

#[derive(Debug, Clone)]
struct BackPhase {
    /// First input row and column of this phase.
    y0: usize,
    x0: usize,
    /// The forward-kernel geometry: output `nr x nc`, input planes = the padded gradient.
    geom: PhaseGeom,
    /// Tap offsets into the padded gradient planes, and each tap's weight index for `ci = 0`
    /// (`co · cin · k² + ky · k + kx`; add `ci · k²`).
    taps: Vec<usize>,
    wsel: Vec<usize>,
    /// Offset of this phase's output in the scratch.
    out_at: usize,
}

/// The plan of one branch's input gradient: the padded-gradient layout and the phases.
#[derive(Debug, Clone)]
pub struct BackInput {
    shape: ConvShape,
    /// Rows and columns of zero padding above and left of the gradient in its planes.
    top: usize,
    /// Rows and columns of each padded gradient plane.
    dph: usize,
    dpw: usize,
    phases: Vec<BackPhase>,
    scratch: usize,
}

impl BackInput {
    /// The plan for branch `shape` of the convolution laid out as `g`.
    pub fn new(g: &PhaseGeom, shape: &ConvShape, isa: Isa) -> Self {
        let s = g.stride;
        let shift = g.pad - shape.padding;
        let k = shape.kernel;
        let (oh, ow) = (g.oh, g.ow);
        let reach = (shift + k - 1) / s;
        let top = reach;
        let mut spans = Vec::new();
        let (mut dph, mut dpw) = (top + oh, top + ow);
        for py in 0..s {
            for px in 0..s {
                let (y0, r0, nr) = phase_span(g.pad, s, g.in_h, g.ph, py);
                let (x0, c0, nc) = phase_span(g.pad, s, g.in_w, g.pw, px);
                let lanes = if isa.level() == Level::Avx512 && nc > 8 {
                    16
                } else {
                    8
                };
                let ncv = nc.div_ceil(lanes) * lanes;
                dph = dph.max(top + r0 + nr);
                dpw = dpw.max(top + c0 + ncv);
                spans.push((py, px, y0, r0, nr, x0, c0, nc, lanes));
            }
        }
        let mut phases = Vec::new();
        let mut out_at = 0;
        for (py, px, y0, r0, nr, x0, c0, nc, lanes) in spans {
            if nr == 0 || nc == 0 {
                continue;
            }
            let mut taps = Vec::new();
            let mut wsel = Vec::new();
            for co in 0..shape.cout {
                for ky in 0..k {
                    for kx in 0..k {
                        let (y, x) = (ky + shift, kx + shift);
                        if y % s != py || x % s != px {
                            continue;
                        }
                        let (ry, rx) = (y / s, x / s);
                        taps.push(co * dph * dpw + (r0 + top - ry) * dpw + (c0 + top - rx));
                        wsel.push(co * shape.cin * k * k + ky * k + kx);
                    }
                }
            }
            if taps.is_empty() {
                continue;
            }
            let geom = PhaseGeom {
                cin: shape.cout,
                in_h: oh,
                in_w: ow,
                stride: 1,
                pad: top,
                oh: nr,
                ow: nc,
                lanes,
                ph: dph,
                pw: dpw,
            };
            phases.push(BackPhase {
                y0,
                x0,
                geom,
                taps,
                wsel,
                out_at,
            });
            out_at += shape.cin * nr * nc;
        }
        Self {
            shape: *shape,
            top,
            dph,
            dpw,
            phases,
            scratch: out_at,
        }
    }

    /// A zeroed buffer for the padded gradient planes (only the interior is ever written).
    pub fn new_planes(&self) -> Vec<f32> {
        vec![0.0; self.shape.cout * self.dph * self.dpw]
    }

    /// Scratch values [`BackInput::sample`] needs for the phases' outputs.
    pub fn scratch_len(&self) -> usize {
        self.scratch
    }

    /// The weights of each phase, packed for the forward kernel (`packed[phase]`); repack
    /// whenever the weights change.
    pub fn pack(&self, isa: Isa, w: &[f32], packed: &mut Vec<Vec<f32>>, tmp: &mut Vec<f32>) {
        let (cin, kk) = (self.shape.cin, self.shape.kernel * self.shape.kernel);
        packed.resize(self.phases.len(), Vec::new());
        for (ph, pk) in self.phases.iter().zip(packed.iter_mut()) {
            let n = ph.wsel.len();
            tmp.clear();
            tmp.resize(cin * n, 0.0);
            for ci in 0..cin {
                for (t, &sel) in ph.wsel.iter().enumerate() {
                    tmp[ci * n + t] = w[sel + ci * kk];
                }
            }
            pack_weights(isa, &ph.geom, tmp, cin, pk);
        }
    }

    /// `dx += ∂L/∂x` of one sample from its output gradient `dy` (`cout x oh x ow`); `dx` is
    /// `cin x in_h x in_w`. `planes` comes from [`BackInput::new_planes`], `scratch` holds
    /// [`BackInput::scratch_len`] values, `zeros` at least `cin` zeros.
    #[allow(clippy::too_many_arguments)]
    pub fn sample(
        &self,
        isa: Isa,
        dy: &[f32],
        packed: &[Vec<f32>],
        planes: &mut [f32],
        scratch: &mut [f32],
        zeros: &[f32],
        dx: &mut [f32],
    ) {
        let sh = &self.shape;
        let (oh, ow) = (sh.out_h(), sh.out_w());
        assert_eq!(dy.len(), sh.cout * oh * ow, "direct conv backward: dy size");
        assert_eq!(dx.len(), sh.in_len(), "direct conv backward: dx size");
        for (co, src) in dy.chunks_exact(oh * ow).enumerate() {
            let plane = &mut planes[co * self.dph * self.dpw..][..self.dph * self.dpw];
            for (oy, row) in src.chunks_exact(ow).enumerate() {
                plane[(oy + self.top) * self.dpw + self.top..][..ow].copy_from_slice(row);
            }
        }
        let cin = sh.cin;
        for (ph, pk) in self.phases.iter().zip(packed) {
            let g = &ph.geom;
            let out = &mut scratch[ph.out_at..ph.out_at + cin * g.oh * g.ow];
            forward_sample(isa, g, planes, &ph.taps, pk, &zeros[..cin], out, false);
        }
        self.scatter(isa, scratch, dx);
    }

    fn scatter(&self, isa: Isa, scratch: &[f32], dx: &mut [f32]) {
        // SAFETY: the target features are present (an `Isa` is made only by detection).
        match isa.level() {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { scatter_avx512(self, scratch, dx) },
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { scatter_avx2(self, scratch, dx) },
            _ => scatter_impl::<8, 16>(self, scratch, dx),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
fn scatter_avx512(b: &BackInput, scratch: &[f32], dx: &mut [f32]) {
    scatter_impl::<16, 32>(b, scratch, dx)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn scatter_avx2(b: &BackInput, scratch: &[f32], dx: &mut [f32]) {
    scatter_impl::<8, 16>(b, scratch, dx)
}

/// `dx[ci][y0 + i·s][x0 + j·s] += phase[ci][i][j]` for every phase. For stride 2 the two column
/// phases of a row are merged and added `2N` values at a time (fixed-size arrays: permutes).
#[inline(always)]
fn scatter_impl<const N: usize, const N2: usize>(b: &BackInput, scratch: &[f32], dx: &mut [f32]) {
    let sh = &b.shape;
    let (s, ih, iw, cin) = (sh.stride, sh.in_h, sh.in_w, sh.cin);
    // Phases already scattered, as bits (at most s² <= 64 phases take the merged path; any
    // others are scattered one by one, unmarked).
    let mut done = 0u64;
    let bit = |j: usize| if j < 64 { 1u64 << j } else { 0 };
    for (a, pa) in b.phases.iter().enumerate() {
        if done & bit(a) != 0 {
            continue;
        }
        done |= bit(a);
        let nr = pa.geom.oh;
        // Stride 2: the phase of the same row parity starting at the other column; the one
        // starting at column 0 holds the even columns.
        let partner = if s == 2 && pa.x0 < 2 {
            b.phases.iter().enumerate().find(|(j, p)| {
                *j < 64
                    && done & bit(*j) == 0
                    && p.y0 == pa.y0
                    && p.x0 + pa.x0 == 1
                    && p.geom.oh == nr
            })
        } else {
            None
        };
        if let Some((j, pother)) = partner {
            done |= bit(j);
            let (pa, pb) = if pa.x0 == 0 {
                (pa, pother)
            } else {
                (pother, pa)
            };
            let nca = pa.geom.ow;
            let ncb = pb.geom.ow;
            let both = nca.min(ncb);
            for ci in 0..cin {
                for i in 0..nr {
                    let y = pa.y0 + i * s;
                    let row = &mut dx[(ci * ih + y) * iw..][..iw];
                    let ea = &scratch[pa.out_at + (ci * nr + i) * nca..][..nca];
                    let ob = &scratch[pb.out_at + (ci * nr + i) * ncb..][..ncb];
                    let mut c = 0;
                    while c + N <= both {
                        let e: &[f32; N] = ea[c..c + N].try_into().expect("N values");
                        let o: &[f32; N] = ob[c..c + N].try_into().expect("N values");
                        let d: &mut [f32; N2] =
                            (&mut row[2 * c..2 * c + N2]).try_into().expect("2N values");
                        for l in 0..N {
                            d[2 * l] += e[l];
                            d[2 * l + 1] += o[l];
                        }
                        c += N;
                    }
                    for cc in c..nca {
                        row[2 * cc] += ea[cc];
                    }
                    for cc in c..ncb {
                        row[2 * cc + 1] += ob[cc];
                    }
                }
            }
            continue;
        }
        let nca = pa.geom.ow;
        for ci in 0..cin {
            for i in 0..nr {
                let y = pa.y0 + i * s;
                let src = &scratch[pa.out_at + (ci * nr + i) * nca..][..nca];
                let row = &mut dx[(ci * ih + y) * iw..][..iw];
                for (j, &v) in src.iter().enumerate() {
                    row[pa.x0 + j * s] += v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::conv2d_backward_input;
    use crate::conv::direct::tests::{data, shapes};
    use crate::gemm::Threads;

    #[test]
    fn matches_gemm_col2im_on_every_isa() {
        for branches in shapes() {
            for isa in Isa::available() {
                let g = PhaseGeom::new(&branches, isa).expect("compatible branches");
                for (bi, s) in branches.iter().enumerate() {
                    let w = data(s.weight_len(), 0.31 + bi as f32);
                    let dy = data(s.out_len(), 0.17);
                    let mut want = vec![0.5; s.in_len()];
                    let mut col = vec![0.0; s.scratch_len()];
                    conv2d_backward_input(
                        s,
                        &w,
                        &dy,
                        s.out_len(),
                        1,
                        &mut want,
                        &mut col,
                        Threads::Seq,
                    );
                    let plan = BackInput::new(&g, s, isa);
                    let (mut packed, mut tmp) = (Vec::new(), Vec::new());
                    plan.pack(isa, &w, &mut packed, &mut tmp);
                    let mut planes = plan.new_planes();
                    let mut scratch = vec![0.0; plan.scratch_len()];
                    let zeros = vec![0.0; s.cin];
                    let mut got = vec![0.5; s.in_len()];
                    plan.sample(
                        isa,
                        &dy,
                        &packed,
                        &mut planes,
                        &mut scratch,
                        &zeros,
                        &mut got,
                    );
                    for (i, (a, e)) in got.iter().zip(&want).enumerate() {
                        assert!(
                            (a - e).abs() <= 1e-4 * (1.0 + e.abs()),
                            "{isa:?} {s:?} dx {i}: {a} vs {e}"
                        );
                    }
                }
            }
        }
    }
}
