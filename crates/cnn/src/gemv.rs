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
                let row = std::slice::from_raw_parts(rows[r], inp);
                y[o0 + r] = reduce(acc[r], row, x, b[o0 + r], relu);
            }
        }
    }
}

/// One output from its accumulator of `V::LANES` partial sums: the lanes summed in order, then
/// the tail (`row · x` over the values past the last whole vector), then the bias, then the
/// ReLU if `relu`. [`gemv`] and [`gemv_rows`] both reduce here, so a row of `gemv_rows` has the
/// bits `gemv` gives it. `row` and `x` are one weight row and one input, `x.len()` values each.
///
/// # Safety
/// `V`'s instructions must be available.
#[inline(always)]
unsafe fn reduce<V: Vector>(acc: V, row: &[f32], x: &[f32], bias: f32, relu: bool) -> f32 {
    let lanes = V::LANES;
    let done = x.len() / lanes * lanes;
    let mut lanes_out = [0.0f32; 16];
    // SAFETY: `lanes_out` holds 16 >= V::LANES values; the caller has `V`'s features.
    unsafe { acc.store(lanes_out.as_mut_ptr()) };
    let tail: f32 = row[done..].iter().zip(&x[done..]).map(|(a, c)| a * c).sum();
    let v = lanes_out[..lanes].iter().sum::<f32>() + tail + bias;
    if relu { v.max(0.0) } else { v }
}

/// As [`gemv`] for `n = xs.len() / inp` inputs at once (`xs` row-major `n x inp`, `ys`
/// `n x out`): row `k` of `ys` gets the same bits as `gemv` of row `k` of `xs`, since every
/// (output, input) pair is accumulated lane by lane in the same order and reduced the same
/// way. What changes is the memory traffic: a block of weight rows is read from memory once
/// per group of inputs instead of once per input, which is what a batch-1 forward of a wide
/// layer is bound by (the standard DQN's 16,384 -> 256 layer streams 16 MiB per input).
pub fn gemv_rows(
    isa: Isa,
    w: &[f32],
    xs: &[f32],
    inp: usize,
    b: &[f32],
    ys: &mut [f32],
    relu: bool,
) {
    let out = b.len();
    assert_eq!(w.len(), inp * out, "gemv_rows: weight size");
    if inp == 0 || out == 0 {
        // Nothing to stream: one gemv per output row (the bias alone, or no outputs).
        assert!(
            xs.is_empty() || out == 0,
            "gemv_rows: inputs without an input width"
        );
        for y in ys.chunks_exact_mut(out.max(1)) {
            gemv(isa, w, &[], b, &mut y[..out], relu);
        }
        return;
    }
    assert_eq!(xs.len() % inp, 0, "gemv_rows: inputs are n x {inp}");
    let n = xs.len() / inp;
    assert_eq!(ys.len(), n * out, "gemv_rows: outputs are n x {out}");
    if n == 1 {
        gemv(isa, w, xs, b, ys, relu);
        return;
    }
    // SAFETY: the target features are present (an `Isa` is made only by detection).
    unsafe {
        match isa.level() {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => gemv_rows_avx512(w, xs, inp, b, ys, relu),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => gemv_rows_avx2(w, xs, inp, b, ys, relu),
            _ => {
                for (x, y) in xs.chunks_exact(inp).zip(ys.chunks_exact_mut(out)) {
                    gemv(isa, w, x, b, y, relu);
                }
            }
        }
    }
}

/// Four weight rows times four inputs (16 accumulators of AVX-512's 32 registers).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
fn gemv_rows_avx512(w: &[f32], xs: &[f32], inp: usize, b: &[f32], ys: &mut [f32], relu: bool) {
    // SAFETY: AVX-512 is enabled here.
    unsafe {
        match (xs.len() / inp) % 4 {
            0 => gemv_rows_impl::<F32x16, 4, 4, 0>(w, xs, inp, b, ys, relu),
            1 => gemv_rows_impl::<F32x16, 4, 4, 1>(w, xs, inp, b, ys, relu),
            2 => gemv_rows_impl::<F32x16, 4, 4, 2>(w, xs, inp, b, ys, relu),
            _ => gemv_rows_impl::<F32x16, 4, 4, 3>(w, xs, inp, b, ys, relu),
        }
    }
}

/// Four weight rows times three inputs: AVX2 has 16 registers, and four times four
/// accumulators with their operands would need 21 (the spills made the standard DQN's
/// 16,384 -> 256 layer at batch 16 take 2.9 ms against 2.4 ms with groups of three).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn gemv_rows_avx2(w: &[f32], xs: &[f32], inp: usize, b: &[f32], ys: &mut [f32], relu: bool) {
    // SAFETY: AVX2 and FMA are enabled here.
    unsafe {
        match (xs.len() / inp) % 3 {
            0 => gemv_rows_impl::<F32x8, 4, 3, 0>(w, xs, inp, b, ys, relu),
            1 => gemv_rows_impl::<F32x8, 4, 3, 1>(w, xs, inp, b, ys, relu),
            _ => gemv_rows_impl::<F32x8, 4, 3, 2>(w, xs, inp, b, ys, relu),
        }
    }
}

/// `OB` weight rows times `IG` inputs advance together (`OB · IG` accumulators), the last
/// `IR = n % IG` inputs as one narrower group in the same pass over the weights (a second
/// pass would stream a wide layer's weights from memory again). Each block of `OB` weight
/// rows is read from memory by the first group and from L2 by the later ones.
///
/// # Safety
/// `V`'s instructions must be available; `w` is `b.len() x inp`, `xs` is `n x inp` with
/// `n >= 1`, `n % IG == IR`, `inp >= 1`, `b.len() >= 1`, and `ys` is `n x b.len()`.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
unsafe fn gemv_rows_impl<V: Vector, const OB: usize, const IG: usize, const IR: usize>(
    w: &[f32],
    xs: &[f32],
    inp: usize,
    b: &[f32],
    ys: &mut [f32],
    relu: bool,
) {
    let out = b.len();
    let n = xs.len() / inp;
    let full = n - IR;
    // SAFETY: row pointers start at o · inp with o < out (the last block repeats its last
    // row and drops the copies), and the groups cover inputs 0..n (see `group`).
    unsafe {
        for o0 in (0..out).step_by(OB) {
            let mut rows = [w.as_ptr(); OB];
            for (r, row) in rows.iter_mut().enumerate() {
                *row = w.as_ptr().add((o0 + r).min(out - 1) * inp);
            }
            let keep = OB.min(out - o0);
            for g0 in (0..full).step_by(IG) {
                group::<V, OB, IG>(&rows, keep, xs, g0, inp, o0, b, ys, relu);
            }
            if IR > 0 {
                group::<V, OB, IR>(&rows, keep, xs, full, inp, o0, b, ys, relu);
            }
        }
    }
}

/// Outputs `o0 .. o0 + keep` of inputs `g0 .. g0 + G`: `OB · G` lane accumulators over the
/// whole row, reduced exactly as [`gemv`] reduces (lanes in order, the tail, the bias).
///
/// # Safety
/// As [`gemv_rows_impl`], with `g0 + G <= n` and `rows` `OB` rows of `inp` values.
#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
unsafe fn group<V: Vector, const OB: usize, const G: usize>(
    rows: &[*const f32; OB],
    keep: usize,
    xs: &[f32],
    g0: usize,
    inp: usize,
    o0: usize,
    b: &[f32],
    ys: &mut [f32],
    relu: bool,
) {
    let lanes = V::LANES;
    let out = b.len();
    let nv = inp / lanes;
    // SAFETY: every load reads v · lanes + lanes <= inp values of a weight row or of input
    // g0 + i < n; prefetches are hints and never fault.
    unsafe {
        let mut xp = [xs.as_ptr(); G];
        for (i, p) in xp.iter_mut().enumerate() {
            *p = xs.as_ptr().add((g0 + i) * inp);
        }
        let mut acc = [[V::zero(); G]; OB];
        for v in 0..nv {
            // The first group streams the weight rows from memory; the later ones find them
            // in L2 (four rows of a 16,384-wide layer are 256 KiB).
            #[cfg(target_arch = "x86_64")]
            if g0 == 0 && (v * lanes) % 16 == 0 {
                for r in 0..OB {
                    std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                        rows[r].add(v * lanes + PF).cast(),
                    );
                }
            }
            let mut xv = [V::zero(); G];
            for i in 0..G {
                xv[i] = V::load(xp[i].add(v * lanes));
            }
            for r in 0..OB {
                let wv = V::load(rows[r].add(v * lanes));
                for i in 0..G {
                    acc[r][i] = wv.mul_add(xv[i], acc[r][i]);
                }
            }
        }
        for r in 0..keep {
            let row = std::slice::from_raw_parts(rows[r], inp);
            for i in 0..G {
                let x = std::slice::from_raw_parts(xp[i], inp);
                // Exactly gemv's reduction.
                ys[(g0 + i) * out + o0 + r] = reduce(acc[r][i], row, x, b[o0 + r], relu);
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
    #[test]
    fn rows_give_gemv_bits_for_every_row() {
        for (inp, out) in [(2048, 128), (128, 15), (7, 3), (33, 9), (1, 1), (16, 5)] {
            let w: Vec<f32> = (0..inp * out).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..out).map(|i| i as f32 * 0.1 - 0.5).collect();
            for n in [1, 2, 3, 4, 5, 7, 9, 16] {
                let xs: Vec<f32> = (0..n * inp).map(|i| (i as f32 * 0.11).cos()).collect();
                for isa in Isa::available() {
                    for relu in [false, true] {
                        let mut ys = vec![f32::NAN; n * out];
                        gemv_rows(isa, &w, &xs, inp, &b, &mut ys, relu);
                        for k in 0..n {
                            let mut y = vec![f32::NAN; out];
                            gemv(isa, &w, &xs[k * inp..(k + 1) * inp], &b, &mut y, relu);
                            let got: Vec<u32> = ys[k * out..(k + 1) * out]
                                .iter()
                                .map(|v| v.to_bits())
                                .collect();
                            let want: Vec<u32> = y.iter().map(|v| v.to_bits()).collect();
                            assert_eq!(got, want, "{isa:?} {inp}x{out} n {n} row {k} relu {relu}");
                        }
                    }
                }
            }
        }
    }
}
