//! Q-learning losses: TD targets (paper eq. 7) and the MSE (eq. 8) or Huber loss over the
//! taken actions, with the gradient with respect to the Q-values, non-zero only at the taken
//! action of each sample (the other actions receive no gradient, as in `gather` + loss); and
//! a large-margin loss over labelled action sets ([`margin_loss`], DQfD's supervised term with
//! a set of acceptable actions in place of one demonstrated action).

/// Which per-sample loss of the TD error `x = q(s, a) − y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// `x²` (paper eq. 8).
    Mse,
    /// PyTorch's smooth-L1 with β = 1: `x²/2` if `|x| < 1`, else `|x| − 1/2`.
    Huber,
}

/// `y_i = r_i + γ · max_a q_next[i, a] · (1 − terminated_i)`. `terminated` is true only for a
/// real terminal state (success, collision); a timeout (truncation) still bootstraps.
pub fn td_targets(
    rewards: &[f32],
    q_next: &[f32],
    terminated: &[bool],
    gamma: f32,
    actions: usize,
    y: &mut [f32],
) {
    assert_eq!(
        q_next.len(),
        rewards.len() * actions,
        "td_targets: q_next is batch x actions"
    );
    for i in 0..rewards.len() {
        let row = &q_next[i * actions..(i + 1) * actions];
        let best = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        y[i] = rewards[i] + if terminated[i] { 0.0 } else { gamma * best };
    }
}

/// The mean loss over the batch, and `dq = dLoss/dq` (batch x actions, zero except at the
/// taken actions).
pub fn q_loss(
    q: &[f32],
    actions_taken: &[usize],
    y: &[f32],
    actions: usize,
    kind: LossKind,
    dq: &mut [f32],
) -> f32 {
    let b = y.len();
    assert_eq!(q.len(), b * actions, "q_loss: q is batch x actions");
    assert_eq!(dq.len(), q.len(), "q_loss: dq has the shape of q");
    dq.fill(0.0);
    let mut total = 0.0f64;
    for i in 0..b {
        let a = actions_taken[i];
        assert!(a < actions, "q_loss: action {a} out of {actions}");
        let x = q[i * actions + a] - y[i];
        let (l, g) = match kind {
            LossKind::Mse => (x * x, 2.0 * x),
            LossKind::Huber => {
                if x.abs() < 1.0 {
                    (0.5 * x * x, x)
                } else {
                    (x.abs() - 0.5, x.signum())
                }
            }
        };
        total += l as f64;
        dq[i * actions + a] = g / b as f32;
    }
    (total / b as f64) as f32
}

/// A large-margin loss over labelled action sets (Hester et al. 2018, DQfD, eq. 2, with the
/// demonstrated action replaced by a set of acceptable ones): for each sample `i` whose
/// `rejected[i]` (bit `a`: action `a` rejected) splits the `actions` into two non-empty sets,
/// `max(0, max_rejected q + margin − max_accepted q)`; samples with an empty side add 0.
/// Returns the mean over the batch times `weight` and adds its gradient to `dq` (batch x
/// actions): `+weight/batch` at the highest rejected action and `−weight/batch` at the highest
/// accepted one (first index on ties) of every sample inside the margin. Only the first 64
/// actions can be labelled.
pub fn margin_loss(
    q: &[f32],
    rejected: &[u64],
    actions: usize,
    margin: f32,
    weight: f32,
    dq: &mut [f32],
) -> f32 {
    let b = rejected.len();
    assert_eq!(q.len(), b * actions, "margin_loss: q is batch x actions");
    assert_eq!(dq.len(), q.len(), "margin_loss: dq has the shape of q");
    let all = if actions >= 64 {
        u64::MAX
    } else {
        (1u64 << actions) - 1
    };
    let mut total = 0.0f64;
    for (i, &m) in rejected.iter().enumerate() {
        let m = m & all;
        if m == 0 || m == all {
            continue;
        }
        let row = &q[i * actions..(i + 1) * actions];
        let (mut ur, mut ua) = (None::<usize>, None::<usize>);
        for (a, &v) in row.iter().enumerate().take(64) {
            let slot = if m & (1 << a) != 0 { &mut ur } else { &mut ua };
            if slot.is_none_or(|j| v > row[j]) {
                *slot = Some(a);
            }
        }
        let (Some(u), Some(s)) = (ur, ua) else {
            continue;
        };
        let x = row[u] + margin - row[s];
        if x > 0.0 {
            total += f64::from(x);
            let g = weight / b as f32;
            dq[i * actions + u] += g;
            dq[i * actions + s] -= g;
        }
    }
    (total / b as f64) as f32 * weight
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_margin_loss_charges_rejected_actions_inside_the_margin_only() {
        // Row 0: rejected {0, 2}, best rejected 2 (q 5), best accepted 1 (q 4): inside the
        // margin of 2 by 3. Row 1: rejected {1}, q 0 against the accepted best 9: outside.
        // Row 2: every action rejected; row 3: none: both add nothing.
        let q = [1.0, 4.0, 5.0, 2.0, 0.0, 9.0, 7.0, 7.0, 7.0, 1.0, 2.0, 3.0];
        let rejected = [0b101, 0b010, 0b111, 0];
        let mut dq = vec![0.0; q.len()];
        let l = margin_loss(&q, &rejected, 3, 2.0, 0.5, &mut dq);
        assert_eq!(l, 0.5 * 3.0 / 4.0);
        let g = 0.5 / 4.0;
        assert_eq!(
            dq,
            [0.0, -g, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
    }

    #[test]
    fn the_margin_loss_gradient_matches_finite_differences() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (b, na) = (16, 15);
        let mut charged = 0;
        for _ in 0..20 {
            let q: Vec<f32> = (0..b * na).map(|_| rng.random_range(-3.0..3.0)).collect();
            let rejected: Vec<u64> = (0..b).map(|_| rng.random::<u64>() & 0x7FFF).collect();
            let mut dq = vec![0.0; q.len()];
            let l0 = margin_loss(&q, &rejected, na, 1.0, 0.7, &mut dq);
            assert!(l0 >= 0.0);
            charged += dq.iter().filter(|g| **g != 0.0).count();
            let h = 1e-3f32;
            for k in 0..q.len() {
                let mut qp = q.clone();
                qp[k] += h;
                let mut qm = q.clone();
                qm[k] -= h;
                let mut scratch = vec![0.0; q.len()];
                let lp = margin_loss(&qp, &rejected, na, 1.0, 0.7, &mut scratch);
                scratch.fill(0.0);
                let lm = margin_loss(&qm, &rejected, na, 1.0, 0.7, &mut scratch);
                let fd = (lp - lm) / (2.0 * h);
                // Away from kinks (a tie or the hinge's edge within h) the loss is linear.
                if (fd - dq[k]).abs() > 1e-3 {
                    let row = &q[(k / na) * na..(k / na + 1) * na];
                    let near_kink = row
                        .iter()
                        .enumerate()
                        .any(|(j, &v)| j != k % na && (v - q[k]).abs() < 2.0 * h + 1e-6)
                        || (0..na).any(|j| {
                            row.iter()
                                .any(|&v| (v + 1.0 - row[j]).abs() < 2.0 * h + 1e-6)
                        });
                    assert!(near_kink, "dq[{k}] = {} but finite differences {fd}", dq[k]);
                }
            }
        }
        // The check saw the hinge active (two non-zero entries per charged sample) often.
        assert!(charged > 100, "{charged}");
    }
}
