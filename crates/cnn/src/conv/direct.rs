//! Direct convolution on phase planes: the forward pass and the weight gradient without an
//! im2col matrix (`shared/anchors.md`: a naive im2col spent 225 of 374 µs of the batch-1
//! forward writing and re-reading that matrix).
//!
//! One sample's input is zero-padded and split into `s²` phase planes per channel,
//! `P[ci][py][px][r][c] = Xpad[r·s + py][c·s + px]`, once for all branches of a multi-scale
//! block. Tap `(ky, kx)` of output `(oy, ox)` then reads `P[ci][ky % s][kx % s][oy + ky / s][ox +
//! kx / s]`, so `W` neighbouring outputs along `ox` read one contiguous vector: every tap of the
//! kernel is a plain unaligned load at a precomputed offset, with no bounds tests (the padding
//! holds the zeros) and no stride-`s` gathers. Branches with less padding than the block's
//! widest one read the same planes with their taps shifted by the difference.
//!
//! The forward kernel keeps a tile of `CB` output channels x `R` output vectors in registers;
//! per tap it does `R` loads, `CB` weight broadcasts and `CB·R` fused multiply-adds, then adds
//! the bias and applies the ReLU while storing (one pass over the output). The weight-gradient
//! kernel keeps `CB` channels x `RT` taps of lane-wise partial sums in registers over all output
//! positions, adds them to a lane-wise buffer per sample and reduces the lanes once per batch, in
//! a fixed order: results do not depend on anything but the inputs.

use super::ConvShape;
use super::direct_back::phase_span;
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
    fn xv(&self) -> usize {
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

/// Whether the forward kernel for `cout` channels on layout `g` vectorises along the output
/// channels instead of along `ox`: on AVX-512, rows of at most 8 outputs would fill half a
/// register, while 32 channels fill two.
fn channel_major(isa: Isa, g: &PhaseGeom, cout: usize) -> bool {
    isa.level() == Level::Avx512 && g.lanes == 8 && cout >= 16
}

/// Output channels per block of packed weights for `cout` channels on layout `g`.
pub fn channel_tile(isa: Isa, g: &PhaseGeom, cout: usize) -> usize {
    match isa.level() {
        _ if channel_major(isa, g, cout) => CM_CHANNELS,
        Level::Avx512 => 8,
        _ => 4,
    }
}

/// Packs `w` (`cout x depth`, weight order) for the forward kernel on layout `g`: blocks of
/// [`channel_tile`] channels, tap-major inside a block (`[block][t][c]`), zero rows past `cout`,
/// so one pointer walks a tile's weights in order. Repack whenever the weights change.
pub fn pack_weights(isa: Isa, g: &PhaseGeom, w: &[f32], cout: usize, packed: &mut Vec<f32>) {
    let cb = channel_tile(isa, g, cout);
    assert!(
        cout > 0 && w.len().is_multiple_of(cout),
        "pack_weights: weight size"
    );
    let depth = w.len() / cout;
    packed.clear();
    packed.resize(cout.div_ceil(cb) * cb * depth, 0.0);
    for (co, row) in w.chunks_exact(depth).enumerate() {
        let (blk, c) = (co / cb, co % cb);
        let dst = &mut packed[blk * cb * depth..][..cb * depth];
        for (t, &v) in row.iter().enumerate() {
            dst[t * cb + c] = v;
        }
    }
}

/// Forward of one branch for one sample: `out[co][oy][ox] = b[co] + Σ_t w[co][t] · P[taps[t] +
/// oy·pw + ox]`, then `max(0, ·)` if `relu`. `wpk` is the weight from [`pack_weights`] with
/// the same `isa`; `out` is `cout x oh x ow`.
#[allow(clippy::too_many_arguments)]
pub fn forward_sample(
    isa: Isa,
    g: &PhaseGeom,
    planes: &[f32],
    taps: &[usize],
    wpk: &[f32],
    b: &[f32],
    out: &mut [f32],
    relu: bool,
) {
    let cout = b.len();
    let cb = channel_tile(isa, g, cout);
    assert_eq!(
        wpk.len(),
        cout.div_ceil(cb) * cb * taps.len(),
        "direct conv: packed weight size"
    );
    assert_eq!(out.len(), cout * g.oh * g.ow, "direct conv: output size");
    check_reach(g, planes, taps);
    // SAFETY: `check_reach` proved every load in bounds; the target features are present
    // (an `Isa` is made only by detection, possibly lowered).
    unsafe {
        match (isa.level(), g.lanes) {
            #[cfg(target_arch = "x86_64")]
            _ if channel_major(isa, g, cout) => fwd_cm_avx512(g, planes, taps, wpk, b, out, relu),
            #[cfg(target_arch = "x86_64")]
            (Level::Avx512, 16) => fwd_avx512_16(g, planes, taps, wpk, b, out, relu),
            #[cfg(target_arch = "x86_64")]
            (Level::Avx512, _) => fwd_avx512_8(g, planes, taps, wpk, b, out, relu),
            #[cfg(target_arch = "x86_64")]
            (Level::Avx2, _) => fwd_avx2_8(g, planes, taps, wpk, b, out, relu),
            _ => fwd::<Lanes8, 4, 2>(g, planes, taps, wpk, b, out, relu),
        }
    }
}

/// Weight gradient of one branch for one sample, lane-wise: `dwv[co][t][l] += Σ_{oy, xc}
/// dy[co][oy][xc·W + l] · P[taps[t] + oy·pw + xc·W + l]`. `dy` is `cout x oh x dys` with
/// `dys` a multiple of the lanes, zero past `ow`; reduce with [`reduce_lanes`].
#[allow(clippy::too_many_arguments)]
pub fn weight_grad_sample(
    isa: Isa,
    g: &PhaseGeom,
    planes: &[f32],
    taps: &[usize],
    dy: &[f32],
    dys: usize,
    cout: usize,
    dwv: &mut [f32],
) {
    assert!(
        dys.is_multiple_of(g.lanes) && dys >= g.ow,
        "direct conv: dy row stride"
    );
    assert!(dy.len() >= cout * g.oh * dys, "direct conv: dy size");
    assert_eq!(
        dwv.len(),
        cout * taps.len() * g.lanes,
        "direct conv: dw partials"
    );
    check_reach(g, planes, taps);
    // SAFETY: as in `forward_sample`; dy reads stay below cout·oh·dys (asserted).
    unsafe {
        match (isa.level(), g.lanes) {
            #[cfg(target_arch = "x86_64")]
            (Level::Avx512, 16) => dw_avx512_16(g, planes, taps, dy, dys, cout, dwv),
            #[cfg(target_arch = "x86_64")]
            (Level::Avx512, _) => dw_avx512_8(g, planes, taps, dy, dys, cout, dwv),
            #[cfg(target_arch = "x86_64")]
            (Level::Avx2, _) => dw_avx2_8(g, planes, taps, dy, dys, cout, dwv),
            _ => dw::<Lanes8, 2, 2>(g, planes, taps, dy, dys, cout, dwv),
        }
    }
}

/// `dw[i] += Σ_l dwv[i·lanes + l]`, lanes summed in order.
pub fn reduce_lanes(dwv: &[f32], lanes: usize, dw: &mut [f32]) {
    for (d, v) in dw.iter_mut().zip(dwv.chunks_exact(lanes)) {
        *d += v.iter().sum::<f32>();
    }
}

fn check_reach(g: &PhaseGeom, planes: &[f32], taps: &[usize]) {
    let last = taps.iter().copied().max().unwrap_or(0) + (g.oh - 1) * g.pw + g.owv();
    assert!(
        planes.len() >= g.len() && last <= g.len(),
        "direct conv: taps reach past the phase planes"
    );
}

macro_rules! variants {
    ($fwd:ident, $dw:ident, $feat:literal, $v:ty, $cb:literal, $r:literal, $dcb:literal, $drt:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        unsafe fn $fwd(
            g: &PhaseGeom,
            planes: &[f32],
            taps: &[usize],
            w: &[f32],
            b: &[f32],
            out: &mut [f32],
            relu: bool,
        ) {
            // SAFETY: forwarded from the caller; the features of `$v` are enabled here.
            unsafe { fwd::<$v, $cb, $r>(g, planes, taps, w, b, out, relu) }
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        unsafe fn $dw(
            g: &PhaseGeom,
            planes: &[f32],
            taps: &[usize],
            dy: &[f32],
            dys: usize,
            cout: usize,
            dwv: &mut [f32],
        ) {
            // SAFETY: forwarded from the caller; the features of `$v` are enabled here.
            unsafe { dw::<$v, $dcb, $drt>(g, planes, taps, dy, dys, cout, dwv) }
        }
    };
}

// Tiles chosen to fill the register file: AVX-512 has 32 vector registers (8 x 3 = 24
// accumulators), AVX2 16 (4 x 3 = 12). The channel tile must equal `channel_tile`.
variants!(
    fwd_avx512_16,
    dw_avx512_16,
    "avx512f,avx512vl,avx2,fma",
    F32x16,
    8,
    3,
    4,
    6
);
variants!(
    fwd_avx512_8,
    dw_avx512_8,
    "avx512f,avx512vl,avx2,fma",
    F32x8,
    8,
    3,
    4,
    6
);
variants!(fwd_avx2_8, dw_avx2_8, "avx2,fma", F32x8, 4, 3, 2, 5);

/// The forward kernel over vectors `V` (lanes along `ox`), channel tile `CB`, vector tile `R`.
///
/// # Safety
/// Every `planes[taps[t] + base + l]` read must be in bounds (`check_reach`), `w` holds the
/// packed weights with tile `CB`, and `V`'s instructions must be available.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
unsafe fn fwd<V: Vector, const CB: usize, const R: usize>(
    g: &PhaseGeom,
    planes: &[f32],
    taps: &[usize],
    w: &[f32],
    b: &[f32],
    out: &mut [f32],
    relu: bool,
) {
    let lanes = V::LANES;
    let (cout, depth) = (b.len(), taps.len());
    let (oh, ow, xv) = (g.oh, g.ow, g.xv());
    let nq = oh * xv;
    let (pp, tp, op) = (planes.as_ptr(), taps.as_ptr(), out.as_mut_ptr());
    // SAFETY: every pointer offset below stays inside its slice: taps by t < depth, planes by
    // the caller's contract, weights by the packed size, outputs by x0 + n <= ow.
    unsafe {
        for co0 in (0..cout).step_by(CB) {
            // This tile's packed weights, `[t][c]`.
            let wp = w.as_ptr().add(co0 * depth);
            for q0 in (0..nq).step_by(R) {
                let mut base = [0usize; R];
                for r in 0..R {
                    let q = (q0 + r).min(nq - 1);
                    base[r] = (q / xv) * g.pw + (q % xv) * lanes;
                }
                let mut acc = [[V::zero(); R]; CB];
                for t in 0..depth {
                    let to = *tp.add(t);
                    let mut x = [V::zero(); R];
                    for r in 0..R {
                        x[r] = V::load(pp.add(to + base[r]));
                    }
                    for c in 0..CB {
                        let wv = V::splat(*wp.add(t * CB + c));
                        for r in 0..R {
                            acc[c][r] = wv.mul_add(x[r], acc[c][r]);
                        }
                    }
                }
                // Bias and ReLU on the way out; a partial vector goes through a buffer.
                for c in 0..CB.min(cout - co0) {
                    let co = co0 + c;
                    let bias = V::splat(b[co]);
                    for r in 0..R.min(nq - q0) {
                        let q = q0 + r;
                        let (oy, x0) = (q / xv, (q % xv) * lanes);
                        let mut v = acc[c][r].add(bias);
                        if relu {
                            v = v.max(V::zero());
                        }
                        let dst = op.add((co * oh + oy) * ow + x0);
                        let n = lanes.min(ow - x0);
                        if n == lanes {
                            v.store(dst);
                        } else {
                            let mut tmp = [0.0f32; 16];
                            v.store(tmp.as_mut_ptr());
                            std::ptr::copy_nonoverlapping(tmp.as_ptr(), dst, n);
                        }
                    }
                }
            }
        }
    }
}

/// Channels per block of the channel-major kernel (two AVX-512 vectors).
const CM_CHANNELS: usize = 32;
/// Output positions per register tile of the channel-major kernel (8 x 2 = 16 accumulators).
const CM_POSITIONS: usize = 8;

/// The channel-major forward kernel (AVX-512): a tile of [`CM_POSITIONS`] outputs x
/// [`CM_CHANNELS`] channels in registers; per tap, two weight-vector loads, one broadcast of
/// the input value per position and 16 fused multiply-adds. The results are transposed into
/// the NCHW output through a small buffer.
///
/// # Safety
/// As [`fwd`], with weights packed in blocks of [`CM_CHANNELS`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[allow(clippy::needless_range_loop)]
unsafe fn fwd_cm_avx512(
    g: &PhaseGeom,
    planes: &[f32],
    taps: &[usize],
    w: &[f32],
    b: &[f32],
    out: &mut [f32],
    relu: bool,
) {
    type V = F32x16;
    const CV: usize = CM_CHANNELS / 16;
    const P: usize = CM_POSITIONS;
    let (cout, depth) = (b.len(), taps.len());
    let (oh, ow) = (g.oh, g.ow);
    let np = oh * ow;
    let (pp, tp) = (planes.as_ptr(), taps.as_ptr());
    // SAFETY: as in `fwd`: taps by t < depth, planes by the caller's contract (every position
    // reads inside the window `check_reach` covers), weights by the packed size.
    unsafe {
        for co0 in (0..cout).step_by(CM_CHANNELS) {
            let wp = w.as_ptr().add(co0 * depth);
            let mut bias = [V::zero(); CV];
            let mut bt = [0.0f32; CM_CHANNELS];
            for (c, v) in bt.iter_mut().enumerate() {
                *v = b.get(co0 + c).copied().unwrap_or(0.0);
            }
            for v in 0..CV {
                bias[v] = V::load(bt.as_ptr().add(v * 16));
            }
            for p0 in (0..np).step_by(P) {
                let mut base = [0usize; P];
                for j in 0..P {
                    let p = (p0 + j).min(np - 1);
                    base[j] = (p / ow) * g.pw + p % ow;
                }
                let mut acc = [[V::zero(); CV]; P];
                if ow % P == 0 {
                    // The tile is P neighbours in one row: one pointer and constant offsets
                    // (eight separate offsets spill the registers and double the uops).
                    let row = pp.add(base[0]);
                    for t in 0..depth {
                        let x0 = row.add(*tp.add(t));
                        let mut wv = [V::zero(); CV];
                        for v in 0..CV {
                            wv[v] = V::load(wp.add(t * CM_CHANNELS + v * 16));
                        }
                        for j in 0..P {
                            let x = V::splat(*x0.add(j));
                            for v in 0..CV {
                                acc[j][v] = wv[v].mul_add(x, acc[j][v]);
                            }
                        }
                    }
                } else {
                    for t in 0..depth {
                        let to = *tp.add(t);
                        let mut wv = [V::zero(); CV];
                        for v in 0..CV {
                            wv[v] = V::load(wp.add(t * CM_CHANNELS + v * 16));
                        }
                        for j in 0..P {
                            let x = V::splat(*pp.add(to + base[j]));
                            for v in 0..CV {
                                acc[j][v] = wv[v].mul_add(x, acc[j][v]);
                            }
                        }
                    }
                }
                let mut tile = [0.0f32; CM_CHANNELS];
                for j in 0..P.min(np - p0) {
                    for v in 0..CV {
                        let mut r = acc[j][v].add(bias[v]);
                        if relu {
                            r = r.max(V::zero());
                        }
                        r.store(tile.as_mut_ptr().add(v * 16));
                    }
                    for (c, &val) in tile.iter().enumerate().take(cout - co0) {
                        out[(co0 + c) * np + p0 + j] = val;
                    }
                }
            }
        }
    }
}

/// The weight-gradient kernel over vectors `V`, channel tile `CB`, tap tile `RT`.
///
/// # Safety
/// As [`fwd`]; `dy` holds `cout · oh · dys` values.
#[inline(always)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
unsafe fn dw<V: Vector, const CB: usize, const RT: usize>(
    g: &PhaseGeom,
    planes: &[f32],
    taps: &[usize],
    dy: &[f32],
    dys: usize,
    cout: usize,
    dwv: &mut [f32],
) {
    let lanes = V::LANES;
    let depth = taps.len();
    let (oh, xv) = (g.oh, g.xv());
    let (pp, dp, vp) = (planes.as_ptr(), dy.as_ptr(), dwv.as_mut_ptr());
    // SAFETY: dy rows of channel (co0 + c).min(cout − 1) hold oh · dys values; planes by the
    // caller's contract; partials by (co · depth + t + 1) · lanes <= dwv.len().
    unsafe {
        for co0 in (0..cout).step_by(CB) {
            let mut dyp = [dp; CB];
            for c in 0..CB {
                dyp[c] = dp.add((co0 + c).min(cout - 1) * oh * dys);
            }
            for t0 in (0..depth).step_by(RT) {
                let mut to = [0usize; RT];
                for r in 0..RT {
                    to[r] = taps[(t0 + r).min(depth - 1)];
                }
                let mut acc = [[V::zero(); RT]; CB];
                for oy in 0..oh {
                    for xc in 0..xv {
                        let (pb, db) = (oy * g.pw + xc * lanes, oy * dys + xc * lanes);
                        let mut d = [V::zero(); CB];
                        for c in 0..CB {
                            d[c] = V::load(dyp[c].add(db));
                        }
                        for r in 0..RT {
                            let x = V::load(pp.add(to[r] + pb));
                            for c in 0..CB {
                                acc[c][r] = d[c].mul_add(x, acc[c][r]);
                            }
                        }
                    }
                }
                for c in 0..CB.min(cout - co0) {
                    for r in 0..RT.min(depth - t0) {
                        let p = vp.add(((co0 + c) * depth + t0 + r) * lanes);
                        V::load(p).add(acc[c][r]).store(p);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::conv::conv2d_forward;
    use crate::gemm::Threads;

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
}
