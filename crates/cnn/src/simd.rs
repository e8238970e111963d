//! Which vector instruction set the hand-written kernels use, detected once at run time.
//!
//! The kernels (direct convolution, GEMV) are written once, generic over a `Vector` type
//! whose methods are single intrinsics; each is instantiated three times, inside
//! `#[target_feature]` functions for AVX-512 and AVX2+FMA, and plainly as the portable fallback.
//! The binary therefore needs no `-C target-cpu` flag and runs on any x86-64 (or other) CPU.
//! `NAV_CNN_ISA=scalar|avx2|avx512` forces a lower level (for tests and comparisons); asking
//! for a level the CPU lacks falls back to the best one it has.

use std::sync::OnceLock;

/// A vector instruction-set level, as a plain name (matching on it, naming it in a report).
/// Naming a level does not allow running it: kernels take an [`Isa`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Portable code (whatever the compiler's baseline target gives).
    Scalar,
    /// AVX2 with FMA: 8 f32 lanes, 16 vector registers.
    Avx2,
    /// AVX-512F/VL with FMA: 16 f32 lanes, 32 vector registers.
    Avx512,
}

impl Level {
    /// Lower-case name (`scalar`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Level::Scalar => "scalar",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }
}

/// Proof that this CPU can run a [`Level`]: the token the kernels take (as `pulp`'s and
/// faer's SIMD tokens). Only detection makes one ([`Isa::detect`], [`Isa::new`],
/// [`Isa::available`]), and it can only be lowered ([`Isa::at_most`]), so safe code cannot
/// run AVX-512 instructions on a CPU without them. [`Isa::SCALAR`] is always valid.
///
/// A token cannot be made from a level by hand:
///
/// ```compile_fail
/// use nav_cnn::simd::{Isa, Level};
/// let forged = Isa(Level::Avx512); // error: the field is private
/// ```
///
/// ```
/// use nav_cnn::simd::{Isa, Level};
/// let best = Isa::detect();
/// assert!(Isa::new(Level::Scalar).is_some());
/// assert_eq!(Isa::new(Level::Avx512).is_some(), best.level() == Level::Avx512);
/// assert!(best.at_most(Level::Avx2).level() <= Level::Avx2);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Isa(Level);

impl Isa {
    /// The portable level, valid on every CPU.
    pub const SCALAR: Isa = Isa(Level::Scalar);

    /// The best level this CPU supports.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa(Level::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa(Level::Avx2);
            }
        }
        Isa(Level::Scalar)
    }

    /// The token for `level` if this CPU supports it, else `None`.
    pub fn new(level: Level) -> Option<Isa> {
        (level <= Isa::detect().0).then_some(Isa(level))
    }

    /// This token lowered to at most `level` (never raised).
    pub fn at_most(self, level: Level) -> Isa {
        Isa(self.0.min(level))
    }

    /// Every level this CPU can run, lowest first (tests compare them).
    pub fn available() -> Vec<Isa> {
        [Level::Scalar, Level::Avx2, Level::Avx512]
            .into_iter()
            .filter_map(Isa::new)
            .collect()
    }

    /// The level.
    pub fn level(self) -> Level {
        self.0
    }

    /// Lower-case name (`scalar`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        self.0.name()
    }
}

#[cfg(test)]
mod token_tests {
    use super::*;

    #[test]
    fn no_token_above_the_detected_level() {
        let best = Isa::detect();
        for level in [Level::Scalar, Level::Avx2, Level::Avx512] {
            match Isa::new(level) {
                Some(t) => assert!(t.level() == level && level <= best.level()),
                None => assert!(level > best.level(), "{level:?} refused on a CPU with it"),
            }
            // Lowering never raises.
            assert!(Isa::SCALAR.at_most(level) == Isa::SCALAR);
            assert!(best.at_most(level).level() <= level.min(best.level()));
        }
        assert!(isa() <= best, "NAV_CNN_ISA can only lower the level");
        assert_eq!(Isa::available().last(), Some(&best));
    }
}

/// The level the kernels use: [`Isa::detect`], lowered by `NAV_CNN_ISA` if set.
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| {
        let best = Isa::detect();
        match std::env::var("NAV_CNN_ISA").as_deref() {
            Ok("scalar") => best.at_most(Level::Scalar),
            Ok("avx2") => best.at_most(Level::Avx2),
            _ => best,
        }
    })
}

/// One vector of f32 lanes, the only thing the hand-written kernels compute with. Each
/// implementation maps the methods one-to-one onto instructions (`vfmadd231ps`, ...), so a
/// kernel written once over `V: Vector` compiles to the same loop LLVM would get from
/// intrinsics written by hand, without the autovectoriser's guesses (which turned a
/// broadcast-weights loop into gathers, 20x slower).
///
/// # Safety
/// Every method needs the instruction set of its type ([`Level`]) to be present: call them only
/// from inside a `#[target_feature]` function (or after checking [`Isa::detect`]). `load` and
/// `store` need `LANES` valid values at the pointer.
pub(crate) trait Vector: Copy {
    /// Lanes per vector.
    const LANES: usize;
    /// All lanes 0.
    unsafe fn zero() -> Self;
    /// All lanes `v`.
    unsafe fn splat(v: f32) -> Self;
    /// Unaligned load of `LANES` values.
    unsafe fn load(p: *const f32) -> Self;
    /// Unaligned store of `LANES` values.
    unsafe fn store(self, p: *mut f32);
    /// `self · b + c`, fused where the type has FMA.
    unsafe fn mul_add(self, b: Self, c: Self) -> Self;
    /// Lane-wise sum.
    unsafe fn add(self, b: Self) -> Self;
    /// Lane-wise maximum.
    unsafe fn max(self, b: Self) -> Self;
    /// Loads `2 · LANES` values and splits them into the even- and odd-indexed ones.
    unsafe fn deinterleave(p: *const f32) -> (Self, Self);
}

/// 16 lanes in an AVX-512 register.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct F32x16(std::arch::x86_64::__m512);

#[cfg(target_arch = "x86_64")]
impl Vector for F32x16 {
    const LANES: usize = 16;
    #[inline(always)]
    unsafe fn zero() -> Self {
        // SAFETY: AVX-512F is present (trait contract).
        Self(unsafe { std::arch::x86_64::_mm512_setzero_ps() })
    }
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm512_set1_ps(v) })
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        // SAFETY: as above; 16 readable values at p (trait contract).
        Self(unsafe { std::arch::x86_64::_mm512_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        // SAFETY: as above; 16 writable values at p.
        unsafe { std::arch::x86_64::_mm512_storeu_ps(p, self.0) }
    }
    #[inline(always)]
    unsafe fn mul_add(self, b: Self, c: Self) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm512_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm512_add_ps(self.0, b.0) })
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm512_max_ps(self.0, b.0) })
    }
    #[inline(always)]
    unsafe fn deinterleave(p: *const f32) -> (Self, Self) {
        use std::arch::x86_64::*;
        // SAFETY: AVX-512F is present; 32 readable values at p.
        unsafe {
            let (a, b) = (_mm512_loadu_ps(p), _mm512_loadu_ps(p.add(16)));
            let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
            let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
            (
                Self(_mm512_permutex2var_ps(a, even, b)),
                Self(_mm512_permutex2var_ps(a, odd, b)),
            )
        }
    }
}

/// 8 lanes in an AVX register, with FMA (AVX2 machines, and 8-wide rows on AVX-512 ones).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct F32x8(std::arch::x86_64::__m256);

#[cfg(target_arch = "x86_64")]
impl Vector for F32x8 {
    const LANES: usize = 8;
    #[inline(always)]
    unsafe fn zero() -> Self {
        // SAFETY: AVX is present (trait contract).
        Self(unsafe { std::arch::x86_64::_mm256_setzero_ps() })
    }
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm256_set1_ps(v) })
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        // SAFETY: as above; 8 readable values at p.
        Self(unsafe { std::arch::x86_64::_mm256_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        // SAFETY: as above; 8 writable values at p.
        unsafe { std::arch::x86_64::_mm256_storeu_ps(p, self.0) }
    }
    #[inline(always)]
    unsafe fn mul_add(self, b: Self, c: Self) -> Self {
        // SAFETY: FMA is present (trait contract).
        Self(unsafe { std::arch::x86_64::_mm256_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm256_add_ps(self.0, b.0) })
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        // SAFETY: as above.
        Self(unsafe { std::arch::x86_64::_mm256_max_ps(self.0, b.0) })
    }
    #[inline(always)]
    unsafe fn deinterleave(p: *const f32) -> (Self, Self) {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 is present; 16 readable values at p.
        unsafe {
            let (a, b) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
            // [a0 a2 b0 b2 | a4 a6 b4 b6], then 64-bit lanes reordered 0, 2, 1, 3.
            let e = _mm256_shuffle_ps::<0b10_00_10_00>(a, b);
            let o = _mm256_shuffle_ps::<0b11_01_11_01>(a, b);
            let fix = |v: __m256| {
                _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(v)))
            };
            (Self(fix(e)), Self(fix(o)))
        }
    }
}

/// 8 lanes in a plain array: the portable fallback (multiply then add, no FMA).
#[derive(Clone, Copy)]
pub(crate) struct Lanes8([f32; 8]);

impl Vector for Lanes8 {
    const LANES: usize = 8;
    #[inline(always)]
    unsafe fn zero() -> Self {
        Self([0.0; 8])
    }
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        Self([v; 8])
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        // SAFETY: 8 readable values at p (trait contract).
        Self(unsafe { p.cast::<[f32; 8]>().read_unaligned() })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        // SAFETY: 8 writable values at p.
        unsafe { p.cast::<[f32; 8]>().write_unaligned(self.0) }
    }
    #[inline(always)]
    unsafe fn mul_add(self, b: Self, c: Self) -> Self {
        let mut o = c.0;
        for ((o, a), b) in o.iter_mut().zip(self.0).zip(b.0) {
            *o += a * b;
        }
        Self(o)
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        let mut o = self.0;
        for (o, b) in o.iter_mut().zip(b.0) {
            *o += b;
        }
        Self(o)
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        let mut o = self.0;
        for (o, b) in o.iter_mut().zip(b.0) {
            *o = o.max(b);
        }
        Self(o)
    }
    #[inline(always)]
    unsafe fn deinterleave(p: *const f32) -> (Self, Self) {
        // SAFETY: 16 readable values at p (trait contract).
        let a = unsafe { p.cast::<[f32; 16]>().read_unaligned() };
        let mut e = [0.0f32; 8];
        let mut o = [0.0f32; 8];
        for l in 0..8 {
            e[l] = a[2 * l];
            o[l] = a[2 * l + 1];
        }
        (Self(e), Self(o))
    }
}

/// Asks the CPU to bring `data` into the L2 cache ahead of use (one hint per 64-byte line; a
/// no-op off x86-64). The batched passes call it on the next sample's input, whose first
/// reads otherwise stall on memory (`perf`: half the phase-plane build's time at batch 128).
#[inline]
pub fn prefetch_l2(data: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for line in data.chunks(16) {
        // SAFETY: a prefetch is a hint; it never faults and the pointer is in bounds.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T1 }>(
                line.as_ptr().cast(),
            )
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// Measures this core's fp32 multiply-add throughput in GFLOP/s at `isa`: independent chains
/// of vector FMAs, as many as the register file holds (24 with AVX-512's 32 registers, 12 with
/// AVX2's 16; the portable level multiplies then adds, 6 chains), for `iters` rounds. The CNN
/// benchmark reports its kernels against this figure taken in the same run, beside the nominal
/// peak.
pub fn measure_fma_peak(isa: Isa, iters: usize) -> f64 {
    let t0 = std::time::Instant::now();
    // `black_box` on the count and the result pins the (pure) loop between the two clock
    // reads; without it the compiler may move it past them.
    let iters = std::hint::black_box(iters);
    // SAFETY: the target features are present (an `Isa` is made only by detection).
    let (sink, lanes, chains) = match isa.level() {
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => (unsafe { peak_avx512(iters) }, 16, 24),
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => (unsafe { peak_avx2(iters) }, 8, 12),
        // SAFETY: plain code.
        _ => (unsafe { peak::<Lanes8, 6>(iters) }, 8, 6),
    };
    std::hint::black_box(sink);
    let secs = t0.elapsed().as_secs_f64().max(1e-9);
    (iters * chains * lanes * 2) as f64 / secs / 1e9
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn peak_avx512(iters: usize) -> f32 {
    // SAFETY: AVX-512 is enabled here.
    unsafe { peak::<F32x16, 24>(iters) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn peak_avx2(iters: usize) -> f32 {
    // SAFETY: AVX2 and FMA are enabled here.
    unsafe { peak::<F32x8, 12>(iters) }
}

/// # Safety
/// `V`'s instructions must be available.
#[inline(always)]
unsafe fn peak<V: Vector, const C: usize>(iters: usize) -> f32 {
    // SAFETY: per the caller.
    unsafe {
        // Distinct starting values and an opaque multiplier, so the compiler can neither merge
        // the 24 chains nor evaluate them ahead of time.
        let mut acc = [V::zero(); C];
        for (k, x) in acc.iter_mut().enumerate() {
            *x = V::splat(1.0 + k as f32 * 1e-3);
        }
        let (m, a) = (V::splat(std::hint::black_box(0.999)), V::splat(0.001));
        for _ in 0..iters {
            for x in acc.iter_mut() {
                *x = x.mul_add(m, a);
            }
        }
        let mut s = V::zero();
        for x in acc {
            s = s.add(x);
        }
        let mut t = [0.0f32; 16];
        s.store(t.as_mut_ptr());
        t[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_level_computes_the_same_lane_ops() {
        let a: Vec<f32> = (0..32).map(|i| i as f32 * 0.5 - 3.0).collect();
        // The portable type is the reference; the x86 ones must agree value for value.
        // SAFETY: only levels this CPU reports are run.
        unsafe {
            let (e, o) = Lanes8::deinterleave(a.as_ptr());
            let mut ev = [0.0f32; 8];
            let mut ov = [0.0f32; 8];
            e.store(ev.as_mut_ptr());
            o.store(ov.as_mut_ptr());
            for l in 0..8 {
                assert_eq!(ev[l], a[2 * l]);
                assert_eq!(ov[l], a[2 * l + 1]);
            }
            #[cfg(target_arch = "x86_64")]
            if Isa::detect().level() >= Level::Avx2 {
                let (e, o) = avx2_split(&a);
                assert_eq!(e, ev);
                assert_eq!(o, ov);
            }
            #[cfg(target_arch = "x86_64")]
            if Isa::detect().level() >= Level::Avx512 {
                let (e, o) = avx512_split(&a);
                for l in 0..16 {
                    assert_eq!(e[l], a[2 * l]);
                    assert_eq!(o[l], a[2 * l + 1]);
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn avx2_split(a: &[f32]) -> ([f32; 8], [f32; 8]) {
        let (mut e, mut o) = ([0.0f32; 8], [0.0f32; 8]);
        // SAFETY: AVX2 is enabled here; 16 values readable, 8 writable each.
        unsafe {
            let (ve, vo) = F32x8::deinterleave(a.as_ptr());
            ve.store(e.as_mut_ptr());
            vo.store(o.as_mut_ptr());
        }
        (e, o)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
    fn avx512_split(a: &[f32]) -> ([f32; 16], [f32; 16]) {
        let (mut e, mut o) = ([0.0f32; 16], [0.0f32; 16]);
        // SAFETY: AVX-512 is enabled here; 32 values readable, 16 writable each.
        unsafe {
            let (ve, vo) = F32x16::deinterleave(a.as_ptr());
            ve.store(e.as_mut_ptr());
            vo.store(o.as_mut_ptr());
        }
        (e, o)
    }

    #[test]
    fn fma_peak_is_a_plausible_rate() {
        let g = measure_fma_peak(isa(), 200_000);
        assert!(g > 0.1 && g < 10_000.0, "{g} GFLOP/s");
    }
}
