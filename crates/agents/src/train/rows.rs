//! The rows of a run folder's CSV files: `metrics.csv` (one per episode) and `eval.csv` (one
//! per validation pass), with their headers.

use nav_sim::Event;

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EpisodeRow {
    /// Episode index (0-based).
    pub episode: u64,
    /// Layout seed of the episode.
    pub layout: u64,
    /// Undiscounted return.
    pub ret: f64,
    /// Steps.
    pub length: u64,
    /// How it ended.
    pub outcome: Event,
    /// Sum of R_dist over the episode, metres.
    pub r_dist: f64,
    /// Sum of R_col.
    pub r_col: f64,
    /// Sum of R_smooth.
    pub r_smooth: f64,
    /// Terminal reward.
    pub r_terminal: f64,
    /// ε at the episode's end.
    pub epsilon: f64,
    /// Mean TD loss of the episode's gradient steps (NaN when none).
    pub loss: f64,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Gradient steps so far.
    pub grad_steps: u64,
    /// Wall time since the run began, seconds (the only non-deterministic column).
    pub wall_s: f64,
}

/// Header of `metrics.csv`.
pub const METRICS_HEADER: &str = "episode,layout,return,length,outcome,r_dist,r_col,r_smooth,r_terminal,epsilon,loss,env_steps,grad_steps,wall_s";

impl EpisodeRow {
    pub(super) fn csv(&self) -> String {
        format!(
            "{},{},{:.6},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.3}",
            self.episode,
            self.layout,
            self.ret,
            self.length,
            outcome_name(self.outcome),
            self.r_dist,
            self.r_col,
            self.r_smooth,
            self.r_terminal,
            self.epsilon,
            if self.loss.is_nan() {
                String::new()
            } else {
                format!("{:.6}", self.loss)
            },
            self.env_steps,
            self.grad_steps,
            self.wall_s
        )
    }
}

/// One row of `eval.csv`: a greedy validation pass.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalRow {
    /// Episodes trained when it ran.
    pub episode: u64,
    /// Validation episodes.
    pub n: u64,
    /// Success rate.
    pub sr: f64,
    /// Collision rate.
    pub cr: f64,
    /// Timeout rate.
    pub timeout: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Mean episode length, steps.
    pub mean_length: f64,
    /// Whether this became `best.safetensors`.
    pub best: bool,
    /// The same episodes with `sim.shield` off (`train.unshielded_validation`): success,
    /// collision and timeout rates.
    pub unshielded: Option<[f64; 3]>,
    /// The same episodes among `train.crowd_validation` people, `sim.shield` on: success,
    /// collision and timeout rates.
    pub crowd: Option<[f64; 3]>,
}

/// Header of `eval.csv`.
pub const EVAL_HEADER: &str = "episode,n,sr,cr,timeout,mean_return,mean_length,best";

/// Header of `eval.csv` with `train.unshielded_validation`.
pub const EVAL_HEADER_UNSHIELDED: &str =
    "episode,n,sr,cr,timeout,mean_return,mean_length,best,sr_off,cr_off,timeout_off";

/// Header of `eval.csv` for a run with or without the pass without the shield
/// (`train.unshielded_validation`) and the pass among people (`train.crowd_validation`).
pub fn eval_header(unshielded: bool, crowd: bool) -> String {
    let mut h = String::from(if unshielded {
        EVAL_HEADER_UNSHIELDED
    } else {
        EVAL_HEADER
    });
    if crowd {
        h.push_str(",sr_crowd,cr_crowd,timeout_crowd");
    }
    h
}

impl EvalRow {
    pub(super) fn csv(&self) -> String {
        let mut line = format!(
            "{},{},{:.4},{:.4},{:.4},{:.6},{:.2},{}",
            self.episode,
            self.n,
            self.sr,
            self.cr,
            self.timeout,
            self.mean_return,
            self.mean_length,
            self.best
        );
        for [s, c, t] in [self.unshielded, self.crowd].into_iter().flatten() {
            line.push_str(&format!(",{s:.4},{c:.4},{t:.4}"));
        }
        line
    }
}

/// `success`, `collision` or `timeout`.
pub fn outcome_name(e: Event) -> &'static str {
    match e {
        Event::Success => "success",
        Event::Collision => "collision",
        Event::Timeout => "timeout",
    }
}
