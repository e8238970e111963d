//! The evaluation metrics of `docs/metrics.md`, computed from [`EpisodeRecord`]s: the paper's
//! SR, CR, APL, PL and MAVV, and beyond them SPL, time to goal, smoothness (mean |Δω|, peak
//! angular acceleration), time under the safety clearance and a failure taxonomy. Every
//! figure comes with a 95% confidence interval (Student's t from `statrs`).

use nav_sim::{EpisodeRecord, Event};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// A mean with the half-width of its 95% confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    /// Sample mean (NaN with no samples).
    pub mean: f64,
    /// Half-width of the 95% CI (t-interval; 0 with fewer than 2 samples, where it is
    /// undefined and `Display` prints no interval).
    pub ci95: f64,
    /// Samples.
    pub n: usize,
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = f.precision().unwrap_or(2);
        if self.n == 0 {
            write!(f, "–")
        } else if self.n == 1 {
            // One sample has no interval: say so rather than print "± 0".
            write!(f, "{:.p$} (n = 1, no CI)", self.mean)
        } else {
            write!(f, "{:.p$} ± {:.p$}", self.mean, self.ci95)
        }
    }
}

impl Estimate {
    /// The estimate scaled by `k` (e.g. 100 for percentages).
    pub fn scaled(self, k: f64) -> Self {
        Self {
            mean: self.mean * k,
            ci95: self.ci95 * k,
            n: self.n,
        }
    }
}

/// Mean and 95% t-interval of `xs`.
pub fn estimate(xs: &[f64]) -> Estimate {
    let n = xs.len();
    if n == 0 {
        return Estimate {
            mean: f64::NAN,
            ci95: 0.0,
            n,
        };
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Estimate { mean, ci95: 0.0, n };
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .map(|d| d.inverse_cdf(0.975))
        .unwrap_or(1.96);
    Estimate {
        mean,
        ci95: t * (var / n as f64).sqrt(),
        n,
    }
}

/// Two-sided p-value of a paired t-test of `a` against `b` (same episodes in the same order).
/// NaN when fewer than two pairs; 1 when every difference is equal and zero, 0 when every
/// difference is equal and non-zero.
pub fn paired_t_test(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "paired t-test: unequal sample sizes");
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len();
    if n < 2 {
        return f64::NAN;
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    if var == 0.0 {
        return if mean == 0.0 { 1.0 } else { 0.0 };
    }
    let t = mean / (var / n as f64).sqrt();
    match StudentsT::new(0.0, 1.0, (n - 1) as f64) {
        Ok(dist) => 2.0 * (1.0 - dist.cdf(t.abs())),
        Err(_) => f64::NAN,
    }
}

/// Two-sample Kolmogorov-Smirnov test: the statistic D and its two-sided p-value P(D ≥ d).
/// The p-value is exact ([`ks_exact_p`]) while the two samples hold at most
/// [`KS_EXACT_MAX`] values together, which covers the per-seed comparisons where the
/// asymptotic one is far off (3 seeds against 3: exact 0.1, asymptotic 0.03); above that it
/// is the asymptotic Kolmogorov distribution with the effective size `n·m/(n+m)` and
/// Stephens' correction.
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() || b.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut x = a.to_vec();
    let mut y = b.to_vec();
    x.sort_by(f64::total_cmp);
    y.sort_by(f64::total_cmp);
    let (n, m) = (x.len() as f64, y.len() as f64);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < x.len() && j < y.len() {
        let v = x[i].min(y[j]);
        while i < x.len() && x[i] <= v {
            i += 1;
        }
        while j < y.len() && y[j] <= v {
            j += 1;
        }
        d = d.max((i as f64 / n - j as f64 / m).abs());
    }
    if let Some(p) = ks_exact_p(x.len(), y.len(), d) {
        return (d, p);
    }
    let en = (n * m / (n + m)).sqrt();
    let lambda = (en + 0.12 + 0.11 / en) * d;
    (d, kolmogorov_q(lambda))
}

/// The largest `m + n` for which [`ks_two_sample`] computes the exact p-value (path counts up
/// to C(1000, 500) ≈ 2.7e299 stay inside `f64`).
pub const KS_EXACT_MAX: usize = 1000;

/// Exact two-sided p-value P(D ≥ d) of the two-sample KS statistic for samples of sizes `m`
/// and `n` under the null hypothesis, without ties (as SciPy's `ks_2samp(method="exact")`):
/// the share of the C(m+n, m) monotone lattice paths from (0, 0) to (m, n) that reach a point
/// with |i/m − j/n| ≥ d. It counts those paths at the point where they first reach it, so a
/// small p keeps its relative precision. `None` when `m + n` exceeds [`KS_EXACT_MAX`] or a
/// size is 0.
pub fn ks_exact_p(m: usize, n: usize, d: f64) -> Option<f64> {
    if m == 0 || n == 0 || m + n > KS_EXACT_MAX || !d.is_finite() {
        return None;
    }
    // D·m·n is the integer |i·n − j·m| at the point that attains it.
    let c = (d * (m * n) as f64).round() as i64;
    if c <= 0 {
        return Some(1.0);
    }
    let outside = |i: usize, j: usize| (i as i64 * n as i64 - j as i64 * m as i64).abs() >= c;
    // `row[j]`: paths from the origin to (i, j) whose points before (i, j) are all inside.
    let mut row = vec![0.0f64; n + 1];
    let mut hit = 0.0f64;
    for i in 0..=m {
        for j in 0..=n {
            let v = if i == 0 && j == 0 {
                1.0
            } else {
                // A predecessor counts only while it is inside (its own value is then the
                // number of inside paths to it).
                let up = if i > 0 && !outside(i - 1, j) {
                    row[j]
                } else {
                    0.0
                };
                let left = if j > 0 && !outside(i, j - 1) {
                    row[j - 1]
                } else {
                    0.0
                };
                up + left
            };
            row[j] = v;
            if outside(i, j) {
                hit += v * binomial(m - i + n - j, m - i);
            }
        }
    }
    Some((hit / binomial(m + n, m)).clamp(0.0, 1.0))
}

/// C(a, b) in `f64`, by the multiplicative formula (relative error about `b` ulps).
fn binomial(a: usize, b: usize) -> f64 {
    let b = b.min(a - b);
    (1..=b).fold(1.0, |acc, k| acc * (a - b + k) as f64 / k as f64)
}

/// The Kolmogorov distribution's survival function Q_KS(λ) = 2 Σ (−1)^(k−1) exp(−2k²λ²):
/// the small-λ series of 1 − Q below 1.18, the alternating series above (Numerical Recipes'
/// split, where both converge in four terms).
pub fn kolmogorov_q(lambda: f64) -> f64 {
    let q = if lambda <= 0.0 {
        1.0
    } else if lambda < 1.18 {
        let y = (-std::f64::consts::PI.powi(2) / (8.0 * lambda * lambda)).exp();
        1.0 - (2.0 * std::f64::consts::PI).sqrt() / lambda
            * (y + y.powi(9) + y.powi(25) + y.powi(49))
    } else {
        let x = (-2.0 * lambda * lambda).exp();
        2.0 * (x - x.powi(4) + x.powi(9))
    };
    q.clamp(0.0, 1.0)
}

/// Why an unsuccessful episode failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The episode succeeded.
    None,
    /// It ended in a collision.
    Collision,
    /// Timeout; over the last `STUCK_WINDOW_S` the robot moved less than 0.5 m.
    Stuck,
    /// Timeout; it kept moving and turning over the last window without getting nearer.
    Oscillation,
    /// Timeout with progress still being made (the time limit was simply too short).
    Slow,
}

/// Length of the window the failure taxonomy looks at, seconds.
pub const STUCK_WINDOW_S: f64 = 10.0;

/// Per-episode metrics.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Scenario seed.
    pub seed: u64,
    /// `success`, `collision` or `timeout`.
    pub outcome: Event,
    /// Driven path length, metres.
    pub path_length: f64,
    /// Shortest static-map path, metres.
    pub shortest_path: f64,
    /// SPL term: `success · shortest / max(shortest, driven)`.
    pub spl: f64,
    /// Simulated time, seconds.
    pub time: f64,
    /// Variance of the commanded ω over the steps, (rad/s)².
    pub mavv: f64,
    /// Mean |ω_t − ω_{t−1}| of the commands, rad/s.
    pub mean_abs_domega: f64,
    /// Peak |ω_t − ω_{t−1}| / dt, rad/s².
    pub peak_alpha: f64,
    /// Fraction of steps with d_obs < d_safe.
    pub under_safe: f64,
    /// Smallest clearance, metres.
    pub min_d_obs: f64,
    /// Whether the clearance went under d_safe in an episode without collision.
    pub near_miss: bool,
    /// Failure class.
    pub failure: Failure,
    /// Mean decision wall time, milliseconds.
    pub pl_mean_ms: f64,
    /// Wall time of the first decision, milliseconds (with the policy's reset: A*'s global
    /// plan, the guidance field). Absent in older result files: NaN.
    #[serde(default = "nan")]
    pub pl_first_ms: f64,
    /// Undiscounted return.
    pub ret: f64,
    /// Steps.
    pub steps: usize,
    /// BARN score of the episode ([`nav_grid::barn::score_2024`]; the clock starts when the
    /// robot is 0.1 m from its start, as the challenge's); `None` outside BARN.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barn_score: Option<f64>,
    /// A collision with the robot at fault (nuPlan's rule, [`nav_sim::at_fault`]): it was
    /// moving towards the contact. False without a collision. Absent in files written before
    /// 2026-12-24: false.
    #[serde(default)]
    pub at_fault: bool,
    /// What a collision was with: `static`, `pedestrian` or `vehicle` (empty without one).
    #[serde(default)]
    pub collided_with: String,
}

/// The BARN score of an episode with a reference path (`None` without one).
fn barn_score(r: &EpisodeRecord, dt: f64) -> Option<f64> {
    let reference = r.reference_length?;
    let p0 = r.poses.first()?;
    let moved = r.poses.iter().position(|p| {
        ((p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2)).sqrt() >= nav_grid::barn::START_DISTANCE
    });
    let actual = r.time - moved.map_or(0.0, |k| k as f64 * dt);
    Some(nav_grid::barn::score_2024(
        r.event == Event::Success,
        reference / 2.0,
        actual,
    ))
}

/// Derives the metrics of one episode (`dt` control period, `d_safe` safety clearance).
pub fn episode_metrics(r: &EpisodeRecord, dt: f64, d_safe: f64) -> EpisodeMetrics {
    let w: Vec<f64> = r.commands.iter().map(|c| c.1).collect();
    let n = w.len().max(1) as f64;
    let wm = w.iter().sum::<f64>() / n;
    let mavv = w.iter().map(|x| (x - wm).powi(2)).sum::<f64>() / n;
    // ω_{-1} = 0: the robot starts at rest.
    let mut prev = 0.0;
    let (mut sum_dw, mut peak) = (0.0f64, 0.0f64);
    for &x in &w {
        let dw = (x - prev).abs();
        sum_dw += dw;
        peak = peak.max(dw / dt);
        prev = x;
    }
    let under = r.d_obs.iter().filter(|&&d| d < d_safe).count() as f64 / n;
    let min_d = r.d_obs.iter().copied().fold(f64::INFINITY, f64::min);
    let success = r.event == Event::Success;
    let failure = match r.event {
        Event::Success => Failure::None,
        Event::Collision => Failure::Collision,
        Event::Timeout => {
            let k = ((STUCK_WINDOW_S / dt).round() as usize).min(r.steps);
            let tail = &r.poses[r.poses.len() - 1 - k..];
            let moved: f64 = tail
                .windows(2)
                .map(|p| ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt())
                .sum();
            let g = &r.goal_dist;
            let progress = if k > 0 && g.len() > k {
                g[g.len() - 1 - k] - g[g.len() - 1]
            } else {
                0.0
            };
            if moved < 0.5 {
                Failure::Stuck
            } else if progress < 0.5 {
                Failure::Oscillation
            } else {
                Failure::Slow
            }
        }
    };
    EpisodeMetrics {
        seed: r.seed,
        outcome: r.event,
        path_length: r.path_length,
        shortest_path: r.shortest_path,
        spl: if success && r.shortest_path.is_finite() {
            r.shortest_path / r.shortest_path.max(r.path_length).max(1e-9)
        } else {
            0.0
        },
        time: r.time,
        mavv,
        mean_abs_domega: sum_dw / n,
        peak_alpha: peak,
        under_safe: under,
        min_d_obs: min_d,
        near_miss: r.event != Event::Collision && min_d < d_safe,
        failure,
        pl_mean_ms: r.decision_ms.iter().sum::<f64>() / r.decision_ms.len().max(1) as f64,
        pl_first_ms: r.decision_ms.first().copied().unwrap_or(f64::NAN),
        ret: r.ret,
        steps: r.steps,
        barn_score: barn_score(r, dt),
        // A collision whose contact the query could not place counts against the robot.
        at_fault: r.event == Event::Collision && r.at_fault.unwrap_or(true),
        collided_with: match r.collided_with {
            Some(nav_sim::Obstacle::Static) => "static".into(),
            Some(nav_sim::Obstacle::Pedestrian(_)) => "pedestrian".into(),
            Some(nav_sim::Obstacle::Vehicle(_)) => "vehicle".into(),
            None => String::new(),
        },
    }
}

/// The summary of one method on one set of episodes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Episodes.
    pub n: usize,
    /// Success rate (fraction).
    pub sr: Estimate,
    /// Collision rate.
    pub cr: Estimate,
    /// Rate of collisions with the robot at fault (absent in files written before
    /// 2026-12-24: NaN).
    #[serde(default = "nan_estimate")]
    pub cr_at_fault: Estimate,
    /// Timeout rate.
    pub timeout: Estimate,
    /// Average path length over successful episodes, metres.
    pub apl: Estimate,
    /// Decision latency over all decisions, ms: mean ± CI of the per-episode means.
    pub pl_ms: Estimate,
    /// 99th percentile of all decision latencies, ms.
    pub pl_p99_ms: f64,
    /// First decision of an episode (its reset included), ms: mean ± CI over episodes.
    #[serde(default = "nan_estimate")]
    pub pl_first_ms: Estimate,
    /// MAVV, (rad/s)².
    pub mavv: Estimate,
    /// Mean |Δω|, rad/s.
    pub mean_abs_domega: Estimate,
    /// Peak angular acceleration, rad/s².
    pub peak_alpha: Estimate,
    /// SPL.
    pub spl: Estimate,
    /// Time to goal over successful episodes, seconds.
    pub time_to_goal: Estimate,
    /// Fraction of time under d_safe.
    pub under_safe: Estimate,
    /// Fraction of episodes with a near miss.
    pub near_miss: Estimate,
    /// Failures: stuck, oscillation, slow (fractions of all episodes).
    pub stuck: f64,
    /// Oscillation failures (fraction).
    pub oscillation: f64,
    /// Timeouts still progressing (fraction).
    pub slow: f64,
    /// Mean return.
    pub ret: Estimate,
    /// BARN score ([`nav_grid::barn::SCORE_VERSION`]) when every episode has one; else `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barn_score: Option<Estimate>,
    /// The BARN score's formula and version when `barn_score` is present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barn_score_version: Option<String>,
}

fn nan() -> f64 {
    f64::NAN
}

fn nan_estimate() -> Estimate {
    estimate(&[])
}

/// Exact two-sided McNemar test of paired binary outcomes (`a[i]`, `b[i]`: the same episode
/// under two methods): the discordant counts (only `a`, only `b`) and the binomial p-value of
/// the smaller count under p = 1/2. 1 with no discordant pair.
pub fn mcnemar_exact(a: &[bool], b: &[bool]) -> (usize, usize, f64) {
    assert_eq!(a.len(), b.len(), "McNemar: unequal sample sizes");
    let only_a = a.iter().zip(b).filter(|(x, y)| **x && !**y).count();
    let only_b = a.iter().zip(b).filter(|(x, y)| !**x && **y).count();
    let n = only_a + only_b;
    if n == 0 {
        return (0, 0, 1.0);
    }
    let k = only_a.min(only_b);
    // P(X <= k), X ~ Binomial(n, 1/2), summed in log space (n can be in the hundreds).
    let ln_choose = |n: usize, i: usize| {
        (1..=i)
            .map(|j| ((n - i + j) as f64).ln() - (j as f64).ln())
            .sum::<f64>()
    };
    let tail: f64 = (0..=k)
        .map(|i| (ln_choose(n, i) - n as f64 * std::f64::consts::LN_2).exp())
        .sum();
    (only_a, only_b, (2.0 * tail).min(1.0))
}

/// Holm-Bonferroni adjusted p-values (same order as `p`; NaN entries are left out of the
/// family and stay NaN).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..p.len()).filter(|&i| p[i].is_finite()).collect();
    idx.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let m = idx.len();
    let mut out = vec![f64::NAN; p.len()];
    let mut running = 0.0f64;
    for (rank, &i) in idx.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

fn ind(b: bool) -> f64 {
    f64::from(u8::from(b))
}

/// Summarises per-episode metrics; `decision_ms` are all decision latencies (for the p99).
pub fn summarize(m: &[EpisodeMetrics], decision_ms: &[f64]) -> Summary {
    let col = |f: &dyn Fn(&EpisodeMetrics) -> f64| m.iter().map(f).collect::<Vec<_>>();
    let succ: Vec<&EpisodeMetrics> = m.iter().filter(|e| e.outcome == Event::Success).collect();
    let frac =
        |f: Failure| m.iter().filter(|e| e.failure == f).count() as f64 / m.len().max(1) as f64;
    let mut all = decision_ms.to_vec();
    all.sort_by(f64::total_cmp);
    let p99 = if all.is_empty() {
        f64::NAN
    } else {
        all[((all.len() as f64 * 0.99).ceil() as usize).clamp(1, all.len()) - 1]
    };
    Summary {
        n: m.len(),
        sr: estimate(&col(&|e| ind(e.outcome == Event::Success))),
        cr: estimate(&col(&|e| ind(e.outcome == Event::Collision))),
        cr_at_fault: estimate(&col(&|e| ind(e.at_fault))),
        timeout: estimate(&col(&|e| ind(e.outcome == Event::Timeout))),
        apl: estimate(&succ.iter().map(|e| e.path_length).collect::<Vec<_>>()),
        pl_ms: estimate(&col(&|e| e.pl_mean_ms)),
        pl_p99_ms: p99,
        pl_first_ms: estimate(
            &m.iter()
                .map(|e| e.pl_first_ms)
                .filter(|x| x.is_finite())
                .collect::<Vec<_>>(),
        ),
        mavv: estimate(&col(&|e| e.mavv)),
        mean_abs_domega: estimate(&col(&|e| e.mean_abs_domega)),
        peak_alpha: estimate(&col(&|e| e.peak_alpha)),
        spl: estimate(&col(&|e| e.spl)),
        time_to_goal: estimate(&succ.iter().map(|e| e.time).collect::<Vec<_>>()),
        under_safe: estimate(&col(&|e| e.under_safe)),
        near_miss: estimate(&col(&|e| ind(e.near_miss))),
        stuck: frac(Failure::Stuck),
        oscillation: frac(Failure::Oscillation),
        slow: frac(Failure::Slow),
        ret: estimate(&col(&|e| e.ret)),
        barn_score: m
            .iter()
            .map(|e| e.barn_score)
            .collect::<Option<Vec<f64>>>()
            .filter(|v| !v.is_empty())
            .map(|v| estimate(&v)),
        barn_score_version: m
            .iter()
            .all(|e| e.barn_score.is_some())
            .then(|| nav_grid::barn::SCORE_VERSION.to_string())
            .filter(|_| !m.is_empty()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_interval_matches_tables() {
        // n = 10, s = 1: t_{0.975, 9} = 2.262 -> half-width 2.262 / sqrt(10).
        let xs: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let e = estimate(&xs);
        let s = (10.0f64 / 9.0).sqrt();
        assert!((e.ci95 - 2.2622 * s / 10f64.sqrt()).abs() < 1e-3, "{e:?}");
        assert_eq!(e.mean, 0.0);
    }

    #[test]
    fn mcnemar_and_holm_against_hand_values() {
        // 5 vs 14 discordant pairs: 2 · P(X <= 5 | n = 19) = 2 · 0.031784 = 0.063568
        // (binomial tail summed by hand: (1 + 19 + 171 + 969 + 3876 + 11628) / 2^19).
        let mut a = vec![true; 19];
        let mut b = vec![false; 19];
        for i in 0..14 {
            a[i] = false;
            b[i] = true;
        }
        let (x, y, p) = mcnemar_exact(&a, &b);
        assert_eq!((x, y), (5, 14));
        assert!((p - 16664.0 * 2.0 / 524288.0).abs() < 1e-12, "{p}");
        assert_eq!(mcnemar_exact(&[true, false], &[true, false]).2, 1.0);
        // Holm: sorted 0.01, 0.04, 0.03 -> 0.03, 0.06 (0.03 x 2), 0.06 (max with 0.04 x 1).
        let h = holm(&[0.01, 0.04, 0.03, f64::NAN]);
        assert!((h[0] - 0.03).abs() < 1e-12 && (h[2] - 0.06).abs() < 1e-12);
        assert!((h[1] - 0.06).abs() < 1e-12 && h[3].is_nan(), "{h:?}");
    }

    #[test]
    fn one_sample_prints_no_interval() {
        let e = estimate(&[3.25]);
        assert_eq!(format!("{e:.1}"), "3.2 (n = 1, no CI)");
        assert_eq!(format!("{:.1}", estimate(&[1.0, 3.0])), "2.0 ± 12.7");
        assert_eq!(format!("{}", estimate(&[])), "–");
    }

    #[test]
    fn paired_t_against_numerical_integration() {
        // Differences -0.5, -0.1, 0.1, -0.6, -0.2: t = -2.01799 with 4 degrees of freedom;
        // the two-sided tail, integrated numerically from the t density, is 0.113758.
        let p = paired_t_test(&[1.0, 2.0, 3.0, 4.0, 5.0], &[1.5, 2.1, 2.9, 4.6, 5.2]);
        assert!((p - 0.113758).abs() < 1e-4, "{p}");
    }

    /// SciPy 1.17.1's `ks_2samp(method="exact")` on the same samples
    /// (`scripts/ks_reference.py`): D and p.
    #[test]
    fn ks_exact_matches_scipy() {
        let r = |k: std::ops::Range<i32>, s: f64, o: f64| -> Vec<f64> {
            k.map(|i| f64::from(i) * s + o).collect()
        };
        let cases: [(Vec<f64>, Vec<f64>, f64, f64); 8] = [
            (
                r(1..4, 1.0, 0.0),
                r(4..7, 1.0, 0.0),
                1.0,
                0.09999999999999999,
            ),
            (
                r(1..4, 1.0, 0.0),
                vec![2.5, 5.0, 6.0],
                0.6666666666666666,
                0.6,
            ),
            (
                r(1..6, 1.0, 0.0),
                vec![3.5, 6.0, 7.0],
                0.6666666666666666,
                0.2857142857142857,
            ),
            (
                r(0..10, 1.0, 0.0),
                r(3..13, 1.0, 0.5),
                0.4,
                0.41752365281777043,
            ),
            (
                r(0..10, 1.0, 0.0),
                r(0..10, 1.0, 100.0),
                1.0,
                1.0825088224469026e-05,
            ),
            (
                r(0..7, 1.0, 0.0),
                r(0..11, 0.9, 2.05),
                0.5454545454545454,
                0.10532931121166415,
            ),
            (
                r(0..40, 1.0, 0.0),
                r(0..33, 1.1, 7.3),
                0.2,
                0.3936917781081295,
            ),
            (
                r(0..100, 1.0, 0.0),
                r(0..100, 1.0, 200.0),
                1.0,
                2.2087606931995054e-59,
            ),
        ];
        for (a, b, want_d, want_p) in cases {
            let (d, p) = ks_two_sample(&a, &b);
            assert!(
                (d - want_d).abs() < 1e-12,
                "{} vs {}: D {d}",
                a.len(),
                b.len()
            );
            assert!(
                ((p - want_p) / want_p).abs() < 1e-9,
                "{} vs {}: p {p:e}, want {want_p:e}",
                a.len(),
                b.len()
            );
        }
        // 3 against 3, disjoint: 2 of the C(6, 3) = 20 orderings reach D = 1.
        assert_eq!(ks_exact_p(3, 3, 1.0).map(|p| (p * 20.0).round()), Some(2.0));
        assert_eq!(ks_exact_p(3, 3, 0.0), Some(1.0));
        assert_eq!(ks_exact_p(600, 401, 0.5), None);
        // Above the exact range the asymptotic value is used and is close to it.
        let a: Vec<f64> = (0..600).map(f64::from).collect();
        let b: Vec<f64> = (0..500).map(|i| f64::from(i) * 1.1 + 30.0).collect();
        let (d, p) = ks_two_sample(&a, &b);
        let lambda_free = kolmogorov_q((600.0 * 500.0 / 1100.0f64).sqrt() * d);
        assert!(
            p > 0.0 && p < 1.0 && (p - lambda_free).abs() < 0.05,
            "{d} {p}"
        );
    }

    #[test]
    fn ks_identical_and_disjoint() {
        let a: Vec<f64> = (0..100).map(f64::from).collect();
        let (d, p) = ks_two_sample(&a, &a);
        assert_eq!(d, 0.0);
        assert!(p > 0.99);
        let b: Vec<f64> = (200..300).map(f64::from).collect();
        let (d, p) = ks_two_sample(&a, &b);
        assert_eq!(d, 1.0);
        assert!(p < 1e-10);
        // Q from 200 terms of the alternating series (Python), on both sides of the 1.18 split.
        for (lambda, want) in [
            (0.5, 0.963_945_2),
            (1.0, 0.269_999_7),
            (1.5, 0.022_217_96),
            (2.0, 0.000_670_93),
        ] {
            let q = kolmogorov_q(lambda);
            assert!((q - want).abs() < 2e-7, "Q({lambda}) = {q}, want {want}");
        }
    }
}
