//! Which vector instruction set the hand-written kernels use, detected once at run time.
//!
//! The kernels (direct convolution, GEMV) are written once, generic over a lane count, with
//! fixed-size arrays that LLVM turns into vector registers; each is compiled three times, inside
//! `#[target_feature]` functions for AVX-512 and AVX2+FMA, and plainly as the portable fallback.
//! The binary therefore needs no `-C target-cpu` flag and runs on any x86-64 (or other) CPU.
//! `NAV_CNN_ISA=scalar|avx2|avx512` forces a lower level (for tests and comparisons); asking
//! for a level the CPU lacks falls back to the best one it has.

use std::sync::OnceLock;

/// A vector instruction-set level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Portable code (whatever the compiler's baseline target gives).
    Scalar,
    /// AVX2 with FMA: 8 f32 lanes, 16 vector registers.
    Avx2,
    /// AVX-512F/VL with FMA: 16 f32 lanes, 32 vector registers.
    Avx512,
}

impl Isa {
    /// The best level this CPU supports.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx2;
            }
        }
        Isa::Scalar
    }

    /// Every level this CPU can run, lowest first (tests compare them).
    pub fn available() -> Vec<Isa> {
        let best = Isa::detect();
        [Isa::Scalar, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|&i| i <= best)
            .collect()
    }

    /// Lower-case name (`scalar`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

/// The level the kernels use: [`Isa::detect`], lowered by `NAV_CNN_ISA` if set.
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| {
        let best = Isa::detect();
        let asked = match std::env::var("NAV_CNN_ISA").as_deref() {
            Ok("scalar") => Isa::Scalar,
            Ok("avx2") => Isa::Avx2,
            _ => best,
        };
        asked.min(best)
    })
}

/// `a · b + c`, fused when `FMA` (the caller runs with the `fma` target feature; without it
/// `mul_add` would be a library call per value).
#[inline(always)]
pub(crate) fn fmadd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}
