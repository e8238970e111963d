//! The tanh-squashed diagonal Gaussian of soft actor-critic (Haarnoja et al. 2018, appendix
//! C): a reparameterised sample `y = tanh(μ + σ·ε)` in (−1, 1)^d with `σ = exp(log σ)`, its
//! log-density with the change-of-variables correction, and the exact gradients of both with
//! respect to μ and log σ for a fixed noise ε. The action a caller executes is `y` scaled to
//! the robot's limits; the density is the one of `y` (as Stable-Baselines3 and Spinning Up
//! keep it), so the usual target entropy −d applies unchanged.
//!
//! `log(1 − tanh(u)²)` is computed as `2·(log 2 − u − softplus(−2u))`, exact for every u
//! (the `1 − y² + 1e−6` of some implementations biases it where |u| is large). log σ is
//! clamped to [`LOG_STD_MIN`, `LOG_STD_MAX`] (SB3's bounds); no gradient flows through the
//! clamp where it binds.

/// Lower bound of log σ.
pub const LOG_STD_MIN: f32 = -20.0;
/// Upper bound of log σ.
pub const LOG_STD_MAX: f32 = 2.0;

const HALF_LOG_TAU: f64 = 0.918_938_533_204_672_7; // ½ log 2π

fn softplus(x: f64) -> f64 {
    if x > 30.0 { x } else { x.exp().ln_1p() }
}

/// One row: `y` (d values) and log π(y) for means `mu`, log standard deviations `log_std`
/// and standard-normal noise `eps` (each d values).
pub fn sample(mu: &[f32], log_std: &[f32], eps: &[f32], y: &mut [f32]) -> f32 {
    let d = mu.len();
    assert!(
        log_std.len() == d && eps.len() == d && y.len() == d,
        "squash::sample: mu, log_std, eps and y must have the same length"
    );
    let mut logp = 0.0f64;
    for i in 0..d {
        let ls = f64::from(log_std[i].clamp(LOG_STD_MIN, LOG_STD_MAX));
        let e = f64::from(eps[i]);
        let u = f64::from(mu[i]) + ls.exp() * e;
        y[i] = u.tanh() as f32;
        logp += -0.5 * e * e
            - ls
            - HALF_LOG_TAU
            - 2.0 * (std::f64::consts::LN_2 - u - softplus(-2.0 * u));
    }
    logp as f32
}

/// The gradients of a loss L with respect to `mu` and `log_std` (written into `dmu`,
/// `dlog_std`) given `dy = ∂L/∂y` and `dlogp = ∂L/∂log π` for the row that [`sample`] drew
/// with the same `mu`, `log_std` and `eps`.
pub fn sample_backward(
    mu: &[f32],
    log_std: &[f32],
    eps: &[f32],
    dy: &[f32],
    dlogp: f32,
    dmu: &mut [f32],
    dlog_std: &mut [f32],
) {
    let d = mu.len();
    assert!(
        log_std.len() == d
            && eps.len() == d
            && dy.len() == d
            && dmu.len() == d
            && dlog_std.len() == d,
        "squash::sample_backward: every slice must have the row's length"
    );
    for i in 0..d {
        let raw = log_std[i];
        let ls = f64::from(raw.clamp(LOG_STD_MIN, LOG_STD_MAX));
        let (sigma, e) = (ls.exp(), f64::from(eps[i]));
        let u = f64::from(mu[i]) + sigma * e;
        let t = u.tanh();
        // ∂y/∂u = 1 − y²; ∂log π/∂u = −∂/∂u log(1 − tanh²u) = 2 tanh u.
        let du = f64::from(dy[i]) * (1.0 - t * t) + f64::from(dlogp) * 2.0 * t;
        dmu[i] = du as f32;
        let inside = (LOG_STD_MIN..=LOG_STD_MAX).contains(&raw);
        dlog_std[i] = if inside {
            (du * sigma * e - f64::from(dlogp)) as f32
        } else {
            0.0
        };
    }
}

/// The deterministic action of the distribution: `tanh(μ)` (what a trained actor executes).
pub fn mean_action(mu: &[f32], y: &mut [f32]) {
    for (o, &m) in y.iter_mut().zip(mu) {
        *o = m.tanh();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The loss a caller might take: Σ w·y + c·log π.
    fn loss(mu: &[f32], ls: &[f32], eps: &[f32], w: &[f32], c: f32) -> f64 {
        let mut y = vec![0.0; mu.len()];
        let lp = sample(mu, ls, eps, &mut y);
        y.iter()
            .zip(w)
            .map(|(a, b)| f64::from(*a) * f64::from(*b))
            .sum::<f64>()
            + f64::from(c) * f64::from(lp)
    }

    #[test]
    fn the_log_density_is_the_gaussian_one_pushed_through_tanh() {
        // d = 1, μ = 0.3, σ = e^−0.5, ε = 0.7: u = 0.3 + 0.6065·0.7, the Gaussian log-density
        // of u minus log(1 − tanh²u), computed the naive way.
        let (mu, ls, e) = (0.3f64, -0.5f64, 0.7f64);
        let u = mu + ls.exp() * e;
        let want = -0.5 * e * e
            - ls
            - 0.5 * (2.0 * std::f64::consts::PI).ln()
            - (1.0 - u.tanh().powi(2)).ln();
        let mut y = [0.0];
        let got = sample(&[mu as f32], &[ls as f32], &[e as f32], &mut y);
        assert!((f64::from(got) - want).abs() < 1e-5, "{got} {want}");
        assert!((f64::from(y[0]) - u.tanh()).abs() < 1e-6);
    }

    #[test]
    fn large_pre_activations_keep_a_finite_exact_correction() {
        let mut y = [0.0];
        let lp = sample(&[30.0], &[-20.0], &[0.0], &mut y);
        // log(1 − tanh²30) = 2(log 2 − 30 − softplus(−60)) ≈ −58.6137
        let want = 20.0 - HALF_LOG_TAU - 2.0 * (std::f64::consts::LN_2 - 30.0);
        assert!(
            lp.is_finite() && (f64::from(lp) - want).abs() < 1e-3,
            "{lp} {want}"
        );
    }

    proptest! {
        #[test]
        fn gradients_match_central_differences(
            mu in prop::collection::vec(-2.0f32..2.0, 2),
            ls in prop::collection::vec(-3.0f32..1.5, 2),
            eps in prop::collection::vec(-2.5f32..2.5, 2),
            w in prop::collection::vec(-1.0f32..1.0, 2),
            c in -1.0f32..1.0,
        ) {
            let (mut dmu, mut dls) = (vec![0.0; 2], vec![0.0; 2]);
            sample_backward(&mu, &ls, &eps, &w, c, &mut dmu, &mut dls);
            let h = 1e-3f32;
            for i in 0..2 {
                let fd = |v: &[f32], which: usize| {
                    let (mut a, mut b) = (v.to_vec(), v.to_vec());
                    a[i] += h;
                    b[i] -= h;
                    let (la, lb) = if which == 0 {
                        (loss(&a, &ls, &eps, &w, c), loss(&b, &ls, &eps, &w, c))
                    } else {
                        (loss(&mu, &a, &eps, &w, c), loss(&mu, &b, &eps, &w, c))
                    };
                    (la - lb) / (2.0 * f64::from(h))
                };
                let (g_mu, g_ls) = (fd(&mu, 0), fd(&ls, 1));
                let tol = |g: f64| 2e-3 * (1.0 + g.abs());
                prop_assert!((f64::from(dmu[i]) - g_mu).abs() < tol(g_mu), "dmu[{}] {} fd {}", i, dmu[i], g_mu);
                prop_assert!((f64::from(dls[i]) - g_ls).abs() < tol(g_ls), "dls[{}] {} fd {}", i, dls[i], g_ls);
            }
        }
    }

    #[test]
    fn the_clamp_passes_no_gradient_where_it_binds() {
        let (mut dmu, mut dls) = ([0.0], [0.0]);
        sample_backward(&[0.1], &[5.0], &[0.3], &[1.0], 1.0, &mut dmu, &mut dls);
        assert_eq!(dls[0], 0.0);
        assert!(dmu[0] != 0.0);
    }
}
