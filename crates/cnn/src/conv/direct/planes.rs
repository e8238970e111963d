//! The phase-plane layout of one convolution op's input ([`PhaseGeom`]), building the planes
//! from a sample, and the bounds check every kernel relies on.

use crate::conv::ConvShape;
#[cfg(target_arch = "x86_64")]
use crate::simd::{F32x8, F32x16};
use crate::simd::{Isa, Lanes8, Level, Vector};

/// The phase-plane layout shared by the branches of one convolution op.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseGeom {
    /// Input channels.
    pub cin: usize,
    /// Input height and width.
    pub in_h: usize,
    /// Input width.
    pub in_w: usize,
    /// Stride of every branch.
    pub stride: usize,
    /// Padding of the planes: the largest of the branches'.
    pub pad: usize,
    /// Output height and width of every branch.
    pub oh: usize,
    /// Output width.
    pub ow: usize,
    /// Vector lanes the kernels use along `ox` (8 or 16).
    pub lanes: usize,
    /// Rows of each phase plane.
    pub ph: usize,
    /// Columns of each phase plane (a row of outputs rounded up to whole vectors, plus reach).
    pub pw: usize,
}

impl PhaseGeom {
    /// The layout for `branches` (same input, stride and output size) on `isa`; `None` when the
    /// branches disagree on those.
    pub fn new(branches: &[ConvShape], isa: Isa) -> Option<Self> {
        let first = branches.first()?;
        let same = branches.iter().all(|b| {
            b.cin == first.cin
                && b.in_h == first.in_h
                && b.in_w == first.in_w
                && b.stride == first.stride
                && b.out_h() == first.out_h()
                && b.out_w() == first.out_w()
        });
        if !same || first.out_positions() == 0 || first.stride == 0 {
            return None;
        }
        let (s, oh, ow) = (first.stride, first.out_h(), first.out_w());
        let pad = branches.iter().map(|b| b.padding).max()?;
        // Furthest plane row/column offset a tap reaches: (shift + k - 1) / s.
        let reach = branches
            .iter()
            .map(|b| (pad - b.padding + b.kernel - 1) / s)
            .max()?;
        let lanes = if isa.level() == Level::Avx512 && ow > 8 {
            16
        } else {
            8
        };
        let owv = ow.div_ceil(lanes) * lanes;
        Some(Self {
            cin: first.cin,
            in_h: first.in_h,
            in_w: first.in_w,
            stride: s,
            pad,
            oh,
            ow,
            lanes,
            ph: oh + reach,
            pw: owv + reach,
        })
    }

    /// Values of the phase planes of one sample.
    pub fn len(&self) -> usize {
        self.cin * self.stride * self.stride * self.ph * self.pw
    }

    /// Whether the planes are empty (never, for a valid convolution).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Output vectors per row.
    pub(super) fn xv(&self) -> usize {
        self.ow.div_ceil(self.lanes)
    }

    /// Row stride of a lane-padded output gradient (`ow` rounded up to whole vectors).
    pub fn owv(&self) -> usize {
        self.xv() * self.lanes
    }

    /// For each weight tap `(ci, ky, kx)` of `shape` (weight order), the offset of the value
    /// it reads for output `(0, 0)` in the phase planes.
    pub fn tap_offsets(&self, shape: &ConvShape) -> Vec<usize> {
        let s = self.stride;
        let shift = self.pad - shape.padding;
        let k = shape.kernel;
        let mut taps = Vec::with_capacity(shape.depth());
        for ci in 0..shape.cin {
            for ky in 0..k {
                for kx in 0..k {
                    let (y, x) = (ky + shift, kx + shift);
                    let plane = (ci * s + y % s) * s + x % s;
                    taps.push(plane * self.ph * self.pw + (y / s) * self.pw + x / s);
                }
            }
        }
        taps
    }

    /// A zeroed buffer for this layout's phase planes. [`PhaseGeom::build`] writes only the
    /// cells that come from the input, so the padding must be zero already: build into a
    /// buffer from here and use it for this layout only.
    pub fn new_planes(&self) -> Vec<f32> {
        vec![0.0; self.len()]
    }

    /// Writes the phase planes of one sample (`input`: `cin x in_h x in_w`) into `planes`, a
    /// buffer from [`PhaseGeom::new_planes`] only ever built into with this layout (its
    /// padding cells are never written, so they stay zero).
    pub fn build(&self, isa: Isa, input: &[f32], planes: &mut [f32]) {
        assert_eq!(
            input.len(),
            self.cin * self.in_h * self.in_w,
            "phase planes: input size"
        );
        assert!(planes.len() >= self.len(), "phase planes: buffer size");
        let planes = &mut planes[..self.len()];
        if self.stride == 2 {
            let e = phase_span(self.pad, 2, self.in_w, self.pw, 0);
            let o = phase_span(self.pad, 2, self.in_w, self.pw, 1);
            if e.0 + o.0 == 1 {
                // SAFETY: the target features are present (an `Isa` is made only by detection).
                match isa.level() {
                    #[cfg(target_arch = "x86_64")]
                    Level::Avx512 => unsafe { build_s2_avx512(self, input, planes) },
                    #[cfg(target_arch = "x86_64")]
                    Level::Avx2 => unsafe { build_s2_avx2(self, input, planes) },
                    // SAFETY: plain code.
                    _ => unsafe { build_s2::<Lanes8, Lanes8>(self, input, planes) },
                }
                return;
            }
        }
        build_any(self, input, planes);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn build_s2_avx512(g: &PhaseGeom, input: &[f32], planes: &mut [f32]) {
    // SAFETY: forwarded; AVX-512 is enabled here.
    unsafe { build_s2::<F32x16, F32x8>(g, input, planes) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn build_s2_avx2(g: &PhaseGeom, input: &[f32], planes: &mut [f32]) {
    // SAFETY: forwarded; AVX2 is enabled here.
    unsafe { build_s2::<F32x8, F32x8>(g, input, planes) }
}

/// Stride 2: each input row `y` splits into its even and odd values (`V` then `H` lanes at a
/// time: two loads and two permutes per `2·LANES` values), stored into plane row `(y + p) / 2`
/// of the two column phases of row phase `(y + p) % 2`.
///
/// # Safety
/// `V`'s and `H`'s instructions must be available; the phase spans must be those of `g`
/// (even/odd first columns), `input` and `planes` of `g`'s sizes (asserted by `build`).
#[inline(always)]
unsafe fn build_s2<V: Vector, H: Vector>(g: &PhaseGeom, input: &[f32], planes: &mut [f32]) {
    let (p, ih, iw, ph, pw) = (g.pad, g.in_h, g.in_w, g.ph, g.pw);
    let spans = [phase_span(p, 2, iw, pw, 0), phase_span(p, 2, iw, pw, 1)];
    // The phase whose first column is input column 0 takes the even values.
    let (pe, po) = if spans[0].0 == 0 { (0, 1) } else { (1, 0) };
    let ((_, ce, ne), (_, co, no)) = (spans[pe], spans[po]);
    let both = ne.min(no);
    let (ip, pp) = (input.as_ptr(), planes.as_mut_ptr());
    // SAFETY: reads stay in row y (2·both <= iw values from its start, 2k + 1 < iw in the
    // tails); writes stay in plane row r (ce + ne <= pw, co + no <= pw), r < ph.
    unsafe {
        for ci in 0..g.cin {
            for y in 0..ih {
                let (py, r) = ((y + p) % 2, (y + p) / 2);
                if r >= ph {
                    continue;
                }
                let src = ip.add((ci * ih + y) * iw);
                let row = |px: usize| pp.add(((ci * 2 + py) * 2 + px) * ph * pw + r * pw);
                let (de, dodd) = (row(pe).add(ce), row(po).add(co));
                let mut j = 0;
                while j + V::LANES <= both {
                    let (e, o) = V::deinterleave(src.add(2 * j));
                    e.store(de.add(j));
                    o.store(dodd.add(j));
                    j += V::LANES;
                }
                while j + H::LANES <= both {
                    let (e, o) = H::deinterleave(src.add(2 * j));
                    e.store(de.add(j));
                    o.store(dodd.add(j));
                    j += H::LANES;
                }
                for k in j..ne {
                    *de.add(k) = *src.add(2 * k);
                }
                for k in j..no {
                    *dodd.add(k) = *src.add(2 * k + 1);
                }
            }
        }
    }
}

/// Any stride: row `y` goes to plane row `(y + p) / s` of phase `(y + p) % s`, column `x` to
/// column `(x + p) / s` of phase `(x + p) % s`.
fn build_any(g: &PhaseGeom, input: &[f32], planes: &mut [f32]) {
    let (s, p, ih, iw) = (g.stride, g.pad, g.in_h, g.in_w);
    let (ph, pw) = (g.ph, g.pw);
    for ci in 0..g.cin {
        for y in 0..ih {
            let (py, r) = ((y + p) % s, (y + p) / s);
            if r >= ph {
                continue;
            }
            let src = &input[(ci * ih + y) * iw..][..iw];
            for px in 0..s {
                let (x0, c0, n) = phase_span(p, s, iw, pw, px);
                let o = ((ci * s + py) * s + px) * ph * pw + r * pw + c0;
                if s == 1 {
                    planes[o..o + n].copy_from_slice(&src[..n]);
                    continue;
                }
                for (k, d) in planes[o..o + n].iter_mut().enumerate() {
                    *d = src[x0 + k * s];
                }
            }
        }
    }
}

/// First input index, first plane index and count of the values of phase `phase` along an
/// axis of `len` values padded by `pad`, stride `s`, at most `cap` plane cells.
pub(crate) fn phase_span(
    pad: usize,
    s: usize,
    len: usize,
    cap: usize,
    phase: usize,
) -> (usize, usize, usize) {
    let x0 = (phase as isize - pad as isize).rem_euclid(s as isize) as usize;
    let c0 = (x0 + pad) / s;
    let n = if x0 < len && c0 < cap {
        (len - x0).div_ceil(s).min(cap - c0)
    } else {
        0
    };
    (x0, c0, n)
}

pub(crate) fn check_reach(g: &PhaseGeom, planes: &[f32], taps: &[usize]) {
    let last = taps.iter().copied().max().unwrap_or(0) + (g.oh - 1) * g.pw + g.owv();
    assert!(
        planes.len() >= g.len() && last <= g.len(),
        "direct conv: taps reach past the phase planes"
    );
}
