//! Adam (Kingma & Ba) exactly as PyTorch's `torch.optim.Adam` (no amsgrad): with `t` the step
//! number after incrementing,
//! `m = β1·m + (1−β1)·g`, `v = β2·v + (1−β2)·g²`,
//! `p −= (lr / (1 − β1ᵗ)) · m / (√v / √(1 − β2ᵗ) + ε)`; weight decay adds `wd·p` to `g` first.

use std::sync::OnceLock;

/// Adam hyper-parameters (`[train.adam]` in the config).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate (paper: 1e-4).
    pub lr: f32,
    /// First-moment decay β1 (0.9).
    pub beta1: f32,
    /// Second-moment decay β2 (0.999).
    pub beta2: f32,
    /// ε added to the bias-corrected √v (1e-8).
    pub eps: f32,
    /// L2 weight decay added to the gradient (0 = off).
    pub weight_decay: f32,
}

/// Adam state: a first and second moment per parameter tensor, and the step count.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Hyper-parameters.
    pub cfg: AdamConfig,
    /// Steps taken.
    pub step: u64,
    /// First moments, one vector per parameter tensor.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// Fresh state (step 0, zero moments) for tensors of the given sizes.
    pub fn new(cfg: AdamConfig, sizes: &[usize]) -> Self {
        Self {
            cfg,
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Starts a step: increments `t`. Call once, then [`Adam::update`] for every tensor.
    pub fn begin_step(&mut self) {
        self.step += 1;
    }

    /// Updates parameter tensor `k` in place from its gradient, with the kernels' vector
    /// level ([`crate::simd::isa`]) and the path [`AdamPath::chosen`] for it.
    pub fn update(&mut self, k: usize, param: &mut [f32], grad: &[f32]) {
        self.update_with(crate::simd::isa(), k, param, grad);
    }

    /// [`Adam::update`] at vector level `isa`: the same bits at every level, at different
    /// speeds (`nav bench cnn` compares them).
    pub fn update_with(
        &mut self,
        isa: crate::simd::Isa,
        k: usize,
        param: &mut [f32],
        grad: &[f32],
    ) {
        self.update_path_with(isa, AdamPath::chosen(isa), k, param, grad);
    }

    /// [`Adam::update_with`] through a given [`AdamPath`]: the same bits on either, at different
    /// speeds (`nav bench cnn` times both).
    pub fn update_path_with(
        &mut self,
        isa: crate::simd::Isa,
        path: AdamPath,
        k: usize,
        param: &mut [f32],
        grad: &[f32],
    ) {
        self.update_impl(isa, k, param, grad, path == AdamPath::Plain);
    }

    fn update_impl(
        &mut self,
        isa: crate::simd::Isa,
        k: usize,
        param: &mut [f32],
        grad: &[f32],
        plain: bool,
    ) {
        let c = self.cfg;
        assert_eq!(
            param.len(),
            grad.len(),
            "adam: tensor {k} param/grad lengths"
        );
        assert!(self.step > 0, "adam: begin_step() before update()");
        let t = self.step as i32;
        // Bias corrections in f64, as PyTorch computes them in Python floats.
        let bc1 = 1.0 - (c.beta1 as f64).powi(t);
        let bc2 = 1.0 - (c.beta2 as f64).powi(t);
        let step_size = (c.lr as f64 / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let (m, v) = (&mut self.m[k], &mut self.v[k]);
        assert!(
            m.len() == param.len() && v.len() == param.len(),
            "adam: tensor {k} state lengths"
        );
        let h = Step {
            b1: c.beta1,
            b2: c.beta2,
            wd: c.weight_decay,
            eps: c.eps,
            step_size,
            bc2_sqrt,
        };
        h.run(isa, param, grad, m, v, plain);
    }
}

/// How [`Adam`] walks a tensor. Both paths give the same bits; they differ in the cost of
/// subnormals. A parameter whose gradient stays zero (an MLP's weights on always-empty input
/// cells, a dead ReLU's) keeps a subnormal first moment for good (0.9 × 4·2⁻¹⁴⁹ rounds back
/// to 4·2⁻¹⁴⁹). On the Intel Xeon (Sapphire Rapids) this was first measured on, an operation
/// on a subnormal takes a microcode assist and [`AdamPath::Resting`] paid for itself (Adam 0.27-0.43x
/// the plain loop's time on the standard DQN's moments); on the AMD EPYC (Zen, AVX2) measured
/// on 2026-12-25 subnormals cost nothing extra, and the resting path took 1.3-3.2x the plain
/// loop's time on the same data (ten runs of `nav bench cnn`). So the path is measured, not assumed ([`AdamPath::chosen`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdamPath {
    /// The `f32` loop throughout, as PyTorch writes it.
    Plain,
    /// Blocks of 16 where every parameter rests on a subnormal first moment are updated
    /// without floating-point arithmetic on a subnormal (integer arithmetic on the grid); the
    /// other blocks through the `f32` loop.
    Resting,
}

impl AdamPath {
    /// The path [`Adam::update_with`] takes at `isa`: [`AdamPath::Resting`] when, on this CPU,
    /// it updates a tensor of which half the parameters rest in under 0.8x the plain loop's
    /// time, else [`AdamPath::Plain`] (the standard DQN's first layer is such a tensor: 46.6 %
    /// of its first moments rested at episode 550 of a training; the resting path also checks
    /// every block that does not rest, so it must win clearly). Measured once per level, on
    /// first use: the minimum over 9 interleaved rounds of each path on 16,384 parameters
    /// (well under a millisecond in all). The choice cannot change a result, only its speed.
    pub fn chosen(isa: crate::simd::Isa) -> AdamPath {
        use crate::simd::Level;
        static CHOICE: [OnceLock<AdamPath>; 3] =
            [OnceLock::new(), OnceLock::new(), OnceLock::new()];
        let slot = match isa.level() {
            Level::Scalar => 0,
            Level::Avx2 => 1,
            Level::Avx512 => 2,
        };
        *CHOICE[slot].get_or_init(|| {
            let (plain, resting) = AdamPath::probe(isa);
            if resting < 0.8 * plain {
                AdamPath::Resting
            } else {
                AdamPath::Plain
            }
        })
    }

    /// Minimum seconds of the plain loop and of the resting path on the same 16,384
    /// parameters, 9 rounds each, interleaved. Runs of 1,024 alternate: resting ones (zero
    /// gradient, first moment 4·2⁻¹⁴⁹, which β₁ maps back onto itself) and learning ones
    /// (gradient 1e-3, normal moments), so every round sees the same mix.
    pub fn probe(isa: crate::simd::Isa) -> (f64, f64) {
        const N: usize = 16_384;
        let rests = |i: usize| (i / 1024).is_multiple_of(2);
        let h = Step {
            b1: 0.9,
            b2: 0.999,
            wd: 0.0,
            eps: 1e-8,
            step_size: 2.5e-4,
            bc2_sqrt: 1.0,
        };
        let g: Vec<f32> = (0..N).map(|i| if rests(i) { 0.0 } else { 1e-3 }).collect();
        let mut p = vec![0.5f32; N];
        let mut m: Vec<f32> = (0..N)
            .map(|i| if rests(i) { f32::from_bits(4) } else { 1e-3 })
            .collect();
        let mut v = vec![1e-8f32; N];
        let (mut plain, mut resting) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..9 {
            for (is_plain, best) in [(true, &mut plain), (false, &mut resting)] {
                let t0 = std::time::Instant::now();
                h.run(isa, &mut p, &g, &mut m, &mut v, is_plain);
                std::hint::black_box((&p, &m, &v));
                *best = best.min(t0.elapsed().as_secs_f64());
            }
        }
        (plain, resting)
    }
}

/// One step's constants.
#[derive(Debug, Clone, Copy)]
struct Step {
    b1: f32,
    b2: f32,
    wd: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
}

impl Step {
    /// The update at the widest vector level `isa` allows. Every level computes the same
    /// IEEE operations per element (no FMA contraction: Rust never fuses), so the results
    /// are bit-identical; what differs is the cost of subnormals ([`AdamPath`]). On the Intel
    /// CPU an SSE operation on a subnormal took a microcode assist: with a fifth of an MLP's
    /// moments there, Adam took 39 % of its train step; AVX-512 handled them 2-3x faster.
    /// [`Step::body`] takes the blocks where every parameter rests that way without
    /// floating-point arithmetic on a subnormal. `plain`: the `f32` loop throughout.
    fn run(
        &self,
        isa: crate::simd::Isa,
        p: &mut [f32],
        g: &[f32],
        m: &mut [f32],
        v: &mut [f32],
        plain: bool,
    ) {
        use crate::simd::Level;
        match (isa.level(), plain) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the token proves the CPU has AVX-512F/VL.
            (Level::Avx512, false) => unsafe { self.avx512(p, g, m, v) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            (Level::Avx512, true) => unsafe { self.avx512_plain(p, g, m, v) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the token proves the CPU has AVX2.
            (Level::Avx2, false) => unsafe { self.avx2(p, g, m, v) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            (Level::Avx2, true) => unsafe { self.avx2_plain(p, g, m, v) },
            (_, false) => self.body(p, g, m, v),
            (_, true) => self.plain(p, g, m, v),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx2")]
    unsafe fn avx512(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        self.body(p, g, m, v)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx2")]
    unsafe fn avx512_plain(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        self.plain(p, g, m, v)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn avx2(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        self.body(p, g, m, v)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn avx2_plain(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        self.plain(p, g, m, v)
    }

    /// Whether [`Step::resting`] applies under these constants: no weight decay (`+0`
    /// exactly), `eps > 0`, and both betas in (0, 1).
    fn rests(&self) -> bool {
        self.wd.to_bits() == 0
            && self.eps > 0.0
            && self.b1 > 0.0
            && self.b1 < 1.0
            && self.b2 > 0.0
            && self.b2 < 1.0
            && self.step_size.is_finite()
    }

    /// The update in blocks of [`LANES`]: a block where every parameter rests goes through
    /// [`Step::resting`], every other through [`Step::plain`].
    #[inline(always)]
    fn body(&self, param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
        if !self.rests() {
            return self.plain(param, grad, m, v);
        }
        let (pb, pr) = param.as_chunks_mut::<LANES>();
        let (gb, gr) = grad.as_chunks::<LANES>();
        let (mb, mr) = m.as_chunks_mut::<LANES>();
        let (vb, vr) = v.as_chunks_mut::<LANES>();
        for (((p, g), m), v) in pb.iter_mut().zip(gb).zip(mb.iter_mut()).zip(vb.iter_mut()) {
            if !self.resting(p, g, m, v) {
                self.plain(p, g, m, v);
            }
        }
        self.plain(pr, gr, mr, vr);
    }

    /// The update in `f32`, as PyTorch writes it (the reference every path matches).
    #[inline(always)]
    fn plain(&self, param: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
        let c = self;
        // Zipped iterators carry no bounds checks, so LLVM vectorises the sqrt and the
        // division (vsqrtps / vdivps, exactly rounded per lane like the scalar ops): the
        // indexed loop this replaces ran one dependent sqrt + div per element and took most
        // of an MLP's train step (4.3M parameters).
        for (((p, &gr), mi), vi) in param
            .iter_mut()
            .zip(grad)
            .zip(m.iter_mut())
            .zip(v.iter_mut())
        {
            let g = gr + c.wd * *p;
            *mi = c.b1 * *mi + (1.0 - c.b1) * g;
            *vi = c.b2 * *vi + (1.0 - c.b2) * g * g;
            let denom = vi.sqrt() / c.bc2_sqrt + c.eps;
            *p -= c.step_size * *mi / denom;
        }
    }

    /// [`Step::plain`] on a block where every parameter rests, computed without arithmetic
    /// on a subnormal; returns false, changing nothing, when one does not. A parameter rests
    /// when its gradient is ±0, its value is normal, its first moment is +0 or subnormal
    /// (k·2⁻¹⁴⁹), its second moment is +0 or positive and finite, and the step it would
    /// take rounds to zero. Then, with [`Step::rests`] holding, `plain` computes:
    /// - `g = grad + 0·p = ±0`, so `(1 − β₁)·g` and `(1 − β₂)·g·g` are zeros;
    /// - `β₁·m` rounds on the subnormals' grid: k·β₁ rounded to an integer, ties to even (an
    ///   exact `f64` product rounded by adding 2⁵²); adding `±0` leaves it, or a zero's sign
    ///   follows IEEE's sum of zeros; `β₂·v` the same when `v` is subnormal, and is the
    ///   `f32` product when it is normal (`v` decays a hundred times slower than `m`, so
    ///   most resting parameters still have a normal one);
    /// - `step·m'` is at most half of 2⁻¹⁴⁹ when k'·step ≤ 0.5, so it rounds to ±0; over
    ///   `denom ≥ eps > 0` it stays ±0, and `p − (±0) = p`.
    ///
    /// So `p` stays, and `m`, `v` take the integer results.
    #[inline(always)]
    fn resting(
        &self,
        p: &[f32; LANES],
        g: &[f32; LANES],
        m: &mut [f32; LANES],
        v: &mut [f32; LANES],
    ) -> bool {
        // 2^52: adding it to a non-negative x < 2^51 rounds x to an integer (ties to even),
        // left in the low mantissa bits.
        const ROUND: f64 = 4_503_599_627_370_496.0;
        const SIGN: u32 = 0x8000_0000;
        const MANT: u32 = 0x007f_ffff;
        let (b1, b2, step) = (
            f64::from(self.b1),
            f64::from(self.b2),
            f64::from(self.step_size),
        );
        let (mut nm, mut nv) = ([0u32; LANES], [0u32; LANES]);
        let mut ok = true;
        for i in 0..LANES {
            let (pb, gb, mb, vb) = (
                p[i].to_bits(),
                g[i].to_bits(),
                m[i].to_bits(),
                v[i].to_bits(),
            );
            let ep = (pb >> 23) & 0xff;
            let m_mag = ((f64::from((mb & MANT) as i32) * b1 + ROUND).to_bits() as u32) & MANT;
            // A normal second moment decays in f32 (its input swapped for 1 in the other
            // lanes, so no operation sees a subnormal); a subnormal one on the grid.
            let v_normal = vb & 0x7f80_0000 != 0;
            let v_scaled = (self.b2 * if v_normal { v[i] } else { 1.0 }).to_bits();
            let v_grid = ((f64::from((vb & MANT) as i32) * b2 + ROUND).to_bits() as u32) & MANT;
            // g + 0·p is −0 only when both are −0.
            let g_neg = gb == SIGN && pb & SIGN != 0;
            let m_sign = mb & SIGN;
            nm[i] = if m_mag != 0 {
                m_sign | m_mag
            } else if m_sign != 0 && g_neg {
                SIGN
            } else {
                0
            };
            nv[i] = if v_normal { v_scaled } else { v_grid };
            ok &= gb & !SIGN == 0
                && ep != 0
                && ep != 0xff
                && mb & 0x7f80_0000 == 0
                && mb != SIGN
                && vb & SIGN == 0
                && vb & 0x7f80_0000 != 0x7f80_0000
                && f64::from(m_mag as i32) * step <= 0.5;
        }
        if ok {
            for i in 0..LANES {
                m[i] = f32::from_bits(nm[i]);
                v[i] = f32::from_bits(nv[i]);
            }
        }
        ok
    }
}

/// Values per block of [`Step::body`].
const LANES: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Isa;

    /// SplitMix64, for test data only.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        /// A value of one of the kinds Adam meets: zeros of both signs, subnormals, the
        /// smallest normals, small and ordinary magnitudes.
        fn value(&mut self) -> f32 {
            let r = self.next();
            let sign = ((r >> 63) as u32) << 31;
            let mant = (r >> 8) as u32 & 0x007f_ffff;
            let bits = match r % 8 {
                0 => 0,
                1 => mant % 16 + 1,                    // stuck moments: k·2^-149
                2 => mant.max(1),                      // any subnormal
                3 => 0x0080_0000 + mant % 0x0100_0000, // the two smallest binades
                4 => ((1 + (r >> 40) % 60) << 23) as u32 | mant, // 2^-126 .. 2^-67
                _ => ((97 + (r >> 40) % 40) << 23) as u32 | mant, // 2^-30 .. 2^9
            };
            f32::from_bits(sign | bits)
        }
    }

    fn step(t: i32, wd: f32) -> Step {
        let (b1, b2, lr) = (0.9f32, 0.999f32, 1e-4f32);
        let bc1 = 1.0 - f64::from(b1).powi(t);
        let bc2 = 1.0 - f64::from(b2).powi(t);
        Step {
            b1,
            b2,
            wd,
            eps: 1e-8,
            step_size: (f64::from(lr) / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
        }
    }

    fn differing(a: &[f32], b: &[f32]) -> usize {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.to_bits() != y.to_bits() && !(x.is_nan() && y.is_nan()))
            .count()
    }

    /// Blocks of resting parameters, and blocks one lane short of resting, give `plain`'s
    /// bits at every level: both signs of zero in gradients, parameters and first moments,
    /// small and large subnormal moments (those whose step no longer rounds to zero
    /// included), and learning rates from tiny to large. Most blocks do take the resting
    /// path (counted), so the test exercises it.
    #[test]
    fn resting_blocks_match_the_plain_loop() {
        let mut rng = Rng(5);
        let mut rested = 0;
        let blocks = 4000;
        for (t, lr) in [
            (1, 1e-4f32),
            (900, 2.5e-4),
            (20_000, 1e-3),
            (7, 0.5),
            (50, 3e-2),
        ] {
            let mut h = step(t, 0.0);
            h.step_size = (f64::from(lr) / (1.0 - 0.9f64.powi(t))) as f32;
            let n = blocks * LANES;
            let (mut p, mut g, mut m, mut v) =
                (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
            for i in 0..n {
                let r = rng.next();
                let sign = ((r >> 63) as u32) << 31;
                let small = (r >> 20) as u32 % 24;
                let any = (r >> 8) as u32 & 0x007f_ffff;
                g[i] = f32::from_bits(if r.is_multiple_of(2) { 0 } else { 0x8000_0000 });
                // Some parameters in the least normal binades, where a step of one
                // subnormal over eps would show.
                p[i] =
                    f32::from_bits(sign | if r % 8 == 1 { 0x0080_0000 } else { 0x3c00_0000 } | any);
                // Mostly what training leaves (+0, or a few 2^-149), sometimes a moment whose
                // step does not round to zero, or −0.
                m[i] = f32::from_bits(match (r >> 40) % 64 {
                    0..=7 => 0,
                    8 => sign | any.max(1),
                    9 => 0x8000_0000,
                    10..=19 => sign | small,
                    _ => sign | (1 + small % 6),
                });
                v[i] = f32::from_bits(match (r >> 50) % 4 {
                    0 => 0,
                    1 => 0x0080_0000 + any % 4096, // normal, decaying into the subnormals
                    2 => 0x3000_0000 | any,
                    _ => small * 40 + (any % 600),
                });
                // One lane in 40 breaks a condition.
                match (r >> 55) % 320 {
                    0 => g[i] = 1e-3,
                    1 => p[i] = f32::from_bits(sign | 3),
                    2 => p[i] = f32::from_bits(sign),
                    3 => m[i] = 2e-38,
                    4 => v[i] = f32::INFINITY,
                    5 => g[i] = f32::from_bits(7),
                    6 => m[i] = f32::from_bits(0x8000_0000),
                    7 => p[i] = f32::INFINITY,
                    _ => {}
                }
            }
            let (mut p0, mut m0, mut v0) = (p.clone(), m.clone(), v.clone());
            h.plain(&mut p0, &g, &mut m0, &mut v0);
            for isa in Isa::available().into_iter().chain([Isa::SCALAR]) {
                let (mut p1, mut m1, mut v1) = (p.clone(), m.clone(), v.clone());
                h.run(isa, &mut p1, &g, &mut m1, &mut v1, false);
                assert_eq!(differing(&m0, &m1), 0, "m, {} t {t} lr {lr}", isa.name());
                assert_eq!(differing(&v0, &v1), 0, "v, {} t {t} lr {lr}", isa.name());
                assert_eq!(differing(&p0, &p1), 0, "p, {} t {t} lr {lr}", isa.name());
            }
            let (pb, gb) = (p.as_chunks::<LANES>().0, g.as_chunks::<LANES>().0);
            let (mut m2, mut v2) = (m.clone(), v.clone());
            let (mb, vb) = (m2.as_chunks_mut::<LANES>().0, v2.as_chunks_mut::<LANES>().0);
            for (((p, g), m), v) in pb.iter().zip(gb).zip(mb.iter_mut()).zip(vb.iter_mut()) {
                rested += usize::from(h.resting(p, g, m, v));
            }
        }
        assert!(rested > blocks, "{rested} resting blocks of {}", 5 * blocks);
    }

    /// Every vector level gives the plain f32 loop's bits, subnormals, zeros and tiny
    /// values included, with and without weight decay, early and late in training.
    #[test]
    fn every_level_is_bit_identical_to_the_portable_loop() {
        let mut rng = Rng(7);
        let n = 100_003;
        for (t, wd) in [
            (1, 0.0),
            (2, 0.0),
            (37, 0.0),
            (5000, 0.0),
            (60_000, 0.0),
            (3, 0.01),
        ] {
            let h = step(t, wd);
            let p: Vec<f32> = (0..n).map(|_| rng.value()).collect();
            let g: Vec<f32> = (0..n).map(|_| rng.value()).collect();
            let m: Vec<f32> = (0..n).map(|_| rng.value()).collect();
            let v: Vec<f32> = (0..n).map(|_| rng.value().abs()).collect();
            let (mut p0, mut m0, mut v0) = (p.clone(), m.clone(), v.clone());
            h.plain(&mut p0, &g, &mut m0, &mut v0);
            for isa in Isa::available().into_iter().chain([Isa::SCALAR]) {
                let (mut p1, mut m1, mut v1) = (p.clone(), m.clone(), v.clone());
                h.run(isa, &mut p1, &g, &mut m1, &mut v1, false);
                let (mut p2, mut m2, mut v2) = (p.clone(), m.clone(), v.clone());
                h.run(isa, &mut p2, &g, &mut m2, &mut v2, true);
                assert_eq!(differing(&p0, &p2), 0, "plain p, {} t {t}", isa.name());
                assert_eq!(differing(&m0, &m1), 0, "m, {} t {t}", isa.name());
                assert_eq!(differing(&v0, &v1), 0, "v, {} t {t}", isa.name());
                assert_eq!(differing(&p0, &p1), 0, "p, {} t {t}", isa.name());
            }
        }
    }

    /// A zero gradient leaves the first moment stuck on a subnormal (the case that made Adam
    /// slow), and both paths (whichever `update` takes on this CPU, [`AdamPath::chosen`])
    /// still match the plain f32 loop over many steps.
    #[test]
    fn zero_gradients_stick_on_subnormals_and_update_stays_exact() {
        let chosen = AdamPath::chosen(crate::simd::isa());
        assert_eq!(
            chosen,
            AdamPath::chosen(crate::simd::isa()),
            "measured once"
        );
        for path in [AdamPath::Resting, AdamPath::Plain] {
            let mut rng = Rng(11);
            let n = 10_000;
            let cfg = AdamConfig {
                lr: 1e-4,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
                weight_decay: 0.0,
            };
            let mut adam = Adam::new(cfg, &[n]);
            let mut p: Vec<f32> = (0..n).map(|_| rng.value()).collect();
            let mut p0 = p.clone();
            let (mut m0, mut v0) = (vec![0.0f32; n], vec![0.0f32; n]);
            for t in 1..=1200 {
                // The first half's gradients are zero after the first two steps.
                let g: Vec<f32> = (0..n)
                    .map(|i| if i < n / 2 && t > 2 { 0.0 } else { rng.value() })
                    .collect();
                adam.begin_step();
                adam.update_path_with(crate::simd::isa(), path, 0, &mut p, &g);
                step(t, 0.0).plain(&mut p0, &g, &mut m0, &mut v0);
            }
            let stuck = adam.m[0][..n / 2]
                .iter()
                .filter(|x| x.is_subnormal())
                .count();
            assert!(stuck > n / 4, "{path:?}: {stuck} subnormal first moments");
            assert_eq!(
                0.9f32 * f32::from_bits(4),
                f32::from_bits(4),
                "4·2^-149 is a fixed point"
            );
            assert_eq!(differing(&p, &p0), 0, "{path:?}");
            assert_eq!(differing(&adam.m[0], &m0), 0, "{path:?}");
            assert_eq!(differing(&adam.v[0], &v0), 0, "{path:?}");
        }
    }

    /// The probe times both paths.
    #[test]
    fn the_probe_times_both_paths() {
        let (plain, resting) = AdamPath::probe(crate::simd::isa());
        assert!(plain > 0.0 && plain.is_finite(), "{plain}");
        assert!(resting > 0.0 && resting.is_finite(), "{resting}");
    }
}
