//! The direct weight-gradient kernels: lane-wise partial sums per sample, reduced once per
//! batch in a fixed order.

use super::planes::{PhaseGeom, check_reach};
#[cfg(target_arch = "x86_64")]
use crate::simd::{F32x8, F32x16};
use crate::simd::{Isa, Lanes8, Level, Vector};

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

macro_rules! variants {
    ($dw:ident, $feat:literal, $v:ty, $dcb:literal, $drt:literal) => {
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

// Tiles of channels x taps of lane-wise partial sums held in registers.
variants!(dw_avx512_16, "avx512f,avx512vl,avx2,fma", F32x16, 4, 6);
variants!(dw_avx512_8, "avx512f,avx512vl,avx2,fma", F32x8, 4, 6);
variants!(dw_avx2_8, "avx2,fma", F32x8, 2, 5);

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
