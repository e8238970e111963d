//! Q-learning losses: TD targets (paper eq. 7) and the MSE (eq. 8) or Huber loss over the
//! taken actions, with the gradient with respect to the Q-values, non-zero only at the taken
//! action of each sample (the other actions receive no gradient, as in `gather` + loss).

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
