//! Matrix-vector product for the fully connected layers at small batch, `y = W·x + b` with `W`
//! row-major `[out, in]`: at batch 1 a GEMM library spends its time packing for a product it
//! cannot reuse (faer: 19 GFLOP/s on the 2048 -> 128 layer), while this streams each weight once.
//!
//! `ROWS` rows advance together, each with a `W`-lane accumulator, so one load of `x` serves
//! `ROWS` fused multiply-adds and the rows' dependency chains overlap; lanes are reduced in a
//! fixed order at the end.

#[cfg(target_arch = "x86_64")]
use crate::simd::{F32x8, F32x16};
use crate::simd::{Isa, Lanes8, Level, Vector};

/// How far ahead (values) each weight row is prefetched into L1: the GEMV is bound by the L2
/// bandwidth, and the hint lifts it by about 12 % (18.2 to 16.2 µs on the 2048 -> 128 layer).
const PF: usize = 128;

/// `y[o] = b[o] + Σ_i w[o·inp + i] · x[i]` (then `max(0, ·)` if `relu`), for `inp = x.len()`,
/// `out = y.len()`.
pub fn gemv(isa: Isa, w: &[f32], x: &[f32], b: &[f32], y: &mut [f32], relu: bool) {
    assert_eq!(w.len(), x.len() * y.len(), "gemv: weight size");
    assert_eq!(b.len(), y.len(), "gemv: bias size");
    // SAFETY: the target features are present (an `Isa` is made only by detection).
    unsafe {
        match isa.level() {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => gemv_avx512(w, x, b, y, relu),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => gemv_avx2(w, x, b, y, relu),
            _ => gemv_impl::<Lanes8, 4>(w, x, b, y, relu),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
fn gemv_avx512(w: &[f32], x: &[f32], b: &[f32], y: &mut [f32], relu: bool) {
    // SAFETY: AVX-512 is enabled here.
    unsafe { gemv_impl::<F32x16, 8>(w, x, b, y, relu) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn gemv_avx2(w: &[f32], x: &[f32], b: &[f32], y: &mut [f32], relu: bool) {
    // SAFETY: AVX2 and FMA are enabled here.
    unsafe { gemv_impl::<F32x8, 8>(w, x, b, y, relu) }
}

/// # Safety
/// `V`'s instructions must be available; `w` is `y.len() x x.len()`.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
unsafe fn gemv_impl<V: Vector, const ROWS: usize>(
    w: &[f32],
    x: &[f32],
    b: &[f32],
    y: &mut [f32],
    relu: bool,
) {
    let lanes = V::LANES;
    let (inp, out) = (x.len(), y.len());
    let nv = inp / lanes;
    // SAFETY: row pointers start at o · inp with o < out, and every load reads v · lanes +
    // lanes <= inp values of its row or of x.
    unsafe {
        for o0 in (0..out).step_by(ROWS) {
            let mut rows = [w.as_ptr(); ROWS];
            for r in 0..ROWS {
                rows[r] = w.as_ptr().add((o0 + r).min(out - 1) * inp);
            }
            let mut acc = [V::zero(); ROWS];
            for v in 0..nv {
                let xv = V::load(x.as_ptr().add(v * lanes));
                // One prefetch per 64-byte line of each row (a hint: never faults).
                #[cfg(target_arch = "x86_64")]
                if (v * lanes) % 16 == 0 {
                    for r in 0..ROWS {
                        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                            rows[r].add(v * lanes + PF).cast(),
                        );
                    }
                }
                for r in 0..ROWS {
                    acc[r] = V::load(rows[r].add(v * lanes)).mul_add(xv, acc[r]);
                }
            }
            for r in 0..ROWS.min(out - o0) {
                let mut lanes_out = [0.0f32; 16];
                acc[r].store(lanes_out.as_mut_ptr());
                let row = std::slice::from_raw_parts(rows[r], inp);
                let tail: f32 = row[nv * lanes..]
                    .iter()
                    .zip(&x[nv * lanes..])
                    .map(|(a, c)| a * c)
                    .sum();
                let v = lanes_out[..lanes].iter().sum::<f32>() + tail + b[o0 + r];
                y[o0 + r] = if relu { v.max(0.0) } else { v };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_naive_on_every_isa() {
        for (inp, out) in [(2048, 128), (128, 15), (7, 3), (33, 9), (1, 1)] {
            let w: Vec<f32> = (0..inp * out).map(|i| (i as f32 * 0.37).sin()).collect();
            let x: Vec<f32> = (0..inp).map(|i| (i as f32 * 0.11).cos()).collect();
            let b: Vec<f32> = (0..out).map(|i| i as f32 * 0.1 - 0.5).collect();
            for isa in Isa::available() {
                for relu in [false, true] {
                    let mut y = vec![f32::NAN; out];
                    gemv(isa, &w, &x, &b, &mut y, relu);
                    for o in 0..out {
                        let mut want: f64 = b[o] as f64;
                        for i in 0..inp {
                            want += w[o * inp + i] as f64 * x[i] as f64;
                        }
                        if relu {
                            want = want.max(0.0);
                        }
                        assert!(
                            (y[o] as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()),
                            "{isa:?} {inp}x{out} row {o}: {} vs {want}",
                            y[o]
                        );
                    }
                }
            }
        }
    }
}
