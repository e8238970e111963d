//! The direct forward kernels: a tile of output channels x output vectors in registers, bias
//! and ReLU applied while storing.

use super::planes::{PhaseGeom, check_reach};
#[cfg(target_arch = "x86_64")]
use crate::simd::{F32x8, F32x16};
use crate::simd::{Isa, Lanes8, Level, Vector};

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

macro_rules! variants {
    ($fwd:ident, $feat:literal, $v:ty, $cb:literal, $r:literal) => {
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
    };
}

// Tiles chosen to fill the register file: AVX-512 has 32 vector registers (8 x 3 = 24
// accumulators), AVX2 16. At AVX2 a 4 x 3 tile (12 accumulators, 3 inputs, 1 broadcast)
// left the compiler one register short: one accumulator lived on the stack, a load and a
// store around its fused multiply-add at every tap, and the batch-1 forward of the default
// network took 187 µs against 115 µs with 4 x 2 (3 x 3, 5 x 2, 6 x 2 and 2 x 4 took 114-125;
// `cargo run --release -p nav-cnn --example fwd_loop`, the AMD EPYC). Each output's chain of
// fused multiply-adds is the same whatever the tile, so the tile never changes a bit. The
// channel tile must equal `channel_tile`.
variants!(fwd_avx512_16, "avx512f,avx512vl,avx2,fma", F32x16, 8, 3);
variants!(fwd_avx512_8, "avx512f,avx512vl,avx2,fma", F32x8, 8, 3);
variants!(fwd_avx2_8, "avx2,fma", F32x8, 4, 2);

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
