//! Simulator settings (`[sim]` in the run configuration): robot, actions, episode rules and the
//! composite reward (paper eq. 4-6). Every field is documented with its unit. The documented
//! defaults are `configs/default.toml`; [`SimConfig::default`] holds the same values for library
//! users (a test of `nav-experiments` keeps the two equal).

use crate::error::{Result, cfg_err, check_ranges};
use crate::guidance::GuidanceConfig;

/// The differential-drive robot.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Disc radius, metres (0.25).
    pub radius: f64,
    /// Maximum linear speed, m/s (0.8).
    pub v_max: f64,
    /// Maximum angular speed, rad/s (1.0).
    pub omega_max: f64,
    /// Linear acceleration limit, m/s² (2.0).
    pub accel_max: f64,
    /// Angular acceleration limit, rad/s² (4.0).
    pub alpha_max: f64,
}

/// The discrete action set: every (v, ω) pair of the two lists (default 3 x 5 = 15 actions),
/// index `i_v · len(omegas) + i_ω`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionConfig {
    /// Linear speeds, m/s, each in [0, v_max].
    pub linear: Vec<f64>,
    /// Angular speeds, rad/s, each in [−ω_max, ω_max].
    pub angular: Vec<f64>,
}

/// Episode rules.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeConfig {
    /// Control period, seconds (0.1).
    pub dt: f64,
    /// Success when the goal is nearer than this, metres (0.3).
    pub goal_radius: f64,
    /// Time limit, seconds of simulated time (60): reaching it truncates the episode.
    pub timeout: f64,
    /// Whether the moving obstacles react to the robot ([`MoverMode`]; default reactive).
    #[serde(default, skip_serializing_if = "MoverMode::is_reactive")]
    pub movers: MoverMode,
}

/// How the moving obstacles relate to the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoverMode {
    /// Pedestrians are pushed by the robot and vehicles stop for it (the default): their
    /// motion after the first contact depends on what the robot did, so two methods on the
    /// same seed share the initial states, not the whole motion.
    #[default]
    Reactive,
    /// The movers ignore the robot: their motion is a function of the seed alone, the same
    /// recording for every method, as a replay of trajectories recorded without the robot
    /// (a walker does not give way, so a robot in its path is hit).
    Replayed,
}

impl MoverMode {
    /// `true` for [`MoverMode::Reactive`] (left out of serialised configurations, so adding
    /// the key changed no configuration hash).
    pub fn is_reactive(&self) -> bool {
        *self == MoverMode::Reactive
    }

    /// The mode's name in protocol files and tables.
    pub fn name(self) -> &'static str {
        match self {
            MoverMode::Reactive => "reactive",
            MoverMode::Replayed => "replayed",
        }
    }
}

/// Which reward the environment pays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// λ1·R_dist + λ2·R_col + λ3·R_smooth + terminal bonus (the proposed method).
    Composite,
    /// Progress plus the terminal success bonus / collision penalty only (the standard DQN).
    Plain,
}

/// The composite reward (paper eq. 4-6).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// Composite or plain.
    pub mode: RewardMode,
    /// λ1, weight of the progress term R_dist = d_{t−1} − d_t (metres).
    pub lambda_dist: f64,
    /// λ2, weight of the safety term R_col.
    pub lambda_col: f64,
    /// λ3, weight of the smoothness term R_smooth.
    pub lambda_smooth: f64,
    /// r_p, the penalty when d_obs ≤ d_min (a collision, which also ends the episode).
    pub collision_penalty: f64,
    /// μ, scale of the proximity penalty −μ / d_obs for d_min < d_obs ≤ d_safe.
    pub mu: f64,
    /// d_min, metres: clearance at or below which the robot has collided (0.02).
    pub d_min: f64,
    /// d_safe, metres: the desired safety clearance (0.5).
    pub d_safe: f64,
    /// η, scale of the smoothness penalty −η·|ω_t − ω_{t−1}| (ω in rad/s).
    pub eta: f64,
    /// Terminal bonus on success.
    pub success_bonus: f64,
    /// Cost paid every step the episode goes on (a departure from eq. 4, 0 in the paper's
    /// profile; absent in a configuration: 0).
    #[serde(default)]
    pub time_cost: f64,
    /// κ, weight of the approach penalty −κ·max(0, d_obs,t−1 − d_obs,t)/dt, paid (inside
    /// R_col) while d_obs,t ≤ `approach_distance`: closing in on anything, a wall or a vehicle
    /// coming at the robot, costs in proportion to the closing speed (m/s), a time-to-collision
    /// shaping. Not in the paper; 0 (absent): off.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub approach: f64,
    /// Clearance, metres, within which the approach penalty is paid (default 1.0).
    #[serde(
        default = "default_approach_distance",
        skip_serializing_if = "is_default_approach_distance"
    )]
    pub approach_distance: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_approach_distance() -> f64 {
    1.0
}

fn is_default_approach_distance(v: &f64) -> bool {
    *v == default_approach_distance()
}

/// `[sim]`: everything the simulator needs besides the scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Robot body and limits.
    pub robot: RobotConfig,
    /// Discrete actions.
    pub actions: ActionConfig,
    /// Episode rules.
    pub episode: EpisodeConfig,
    /// Reward.
    pub reward: RewardConfig,
    /// Standard deviation of the lidar range noise, metres (0 = exact).
    pub lidar_noise: f64,
    /// Static-map guidance of the learned planner (absent in a configuration: none, the
    /// paper's observation and reward).
    #[serde(default)]
    pub guidance: GuidanceConfig,
    /// Safety filter of the learned policies (absent in a configuration: off).
    #[serde(default)]
    pub shield: ShieldConfig,
}

/// The values of `configs/default.toml`'s `[sim.robot]`.
impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            radius: 0.25,
            v_max: 0.8,
            omega_max: 1.0,
            accel_max: 2.0,
            alpha_max: 4.0,
        }
    }
}

/// `[sim.actions]` of the default configuration: v ∈ {0, 0.4, 0.8} m/s x ω ∈ {−1, −0.5, 0,
/// 0.5, 1} rad/s.
impl Default for ActionConfig {
    fn default() -> Self {
        Self {
            linear: vec![0.0, 0.4, 0.8],
            angular: vec![-1.0, -0.5, 0.0, 0.5, 1.0],
        }
    }
}

/// `[sim.episode]` of the default configuration: 0.1 s steps, 0.3 m goal radius, 60 s limit.
impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            dt: 0.1,
            goal_radius: 0.3,
            timeout: 60.0,
            movers: MoverMode::Reactive,
        }
    }
}

/// `[sim.reward]` of the default configuration (the composite reward).
impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            mode: RewardMode::Composite,
            lambda_dist: 10.0,
            lambda_col: 1.0,
            lambda_smooth: 1.0,
            collision_penalty: 20.0,
            mu: 0.02,
            d_min: 0.02,
            d_safe: 0.5,
            eta: 0.1,
            success_bonus: 20.0,
            time_cost: 0.05,
            approach: 0.0,
            approach_distance: default_approach_distance(),
        }
    }
}

/// The `[sim]` section `nav` runs with (`configs/default.toml`; a test of `nav-experiments`
/// checks that the two agree): geodesic path guidance and the safety shield on. The section
/// types' own `Default` (guidance none, shield off) is instead what an absent section of a
/// configuration file means.
impl Default for SimConfig {
    fn default() -> Self {
        Self {
            robot: RobotConfig::default(),
            actions: ActionConfig::default(),
            episode: EpisodeConfig::default(),
            reward: RewardConfig::default(),
            lidar_noise: 0.0,
            guidance: GuidanceConfig {
                mode: crate::guidance::GuidanceMode::Path,
                progress: crate::guidance::ProgressMeasure::Geodesic,
                lookahead: 1.5,
                path_length: 3.0,
                inflation: 0.2,
                wall_cost: 4.0,
            },
            shield: ShieldConfig {
                horizon: 0.6,
                margin: 0.05,
                stuck_time: 3.0,
                stuck_distance: 0.3,
                mover_speed: 0.0,
                mover_margin: 0.0,
            },
        }
    }
}

fn finite_pos(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(cfg_err(key, format!("{v} must be positive and finite")))
    }
}

fn finite_nonneg(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(cfg_err(key, format!("{v} must be finite and non-negative")))
    }
}

impl SimConfig {
    /// Range checks; errors name `prefix.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let k = |s: &str| format!("{prefix}.{s}");
        let r = &self.robot;
        finite_pos(&k("robot.radius"), r.radius)?;
        finite_pos(&k("robot.v_max"), r.v_max)?;
        finite_pos(&k("robot.omega_max"), r.omega_max)?;
        finite_pos(&k("robot.accel_max"), r.accel_max)?;
        finite_pos(&k("robot.alpha_max"), r.alpha_max)?;
        if self.actions.linear.is_empty() || self.actions.angular.is_empty() {
            return Err(cfg_err(k("actions"), "both lists need at least one value"));
        }
        for &v in &self.actions.linear {
            if !(v.is_finite() && (0.0..=r.v_max).contains(&v)) {
                return Err(cfg_err(
                    k("actions.linear"),
                    format!("{v} m/s is outside [0, v_max = {}]", r.v_max),
                ));
            }
        }
        for &w in &self.actions.angular {
            if !(w.is_finite() && w.abs() <= r.omega_max) {
                return Err(cfg_err(
                    k("actions.angular"),
                    format!("{w} rad/s is outside ±omega_max = {}", r.omega_max),
                ));
            }
        }
        finite_pos(&k("episode.dt"), self.episode.dt)?;
        finite_pos(&k("episode.goal_radius"), self.episode.goal_radius)?;
        finite_pos(&k("episode.timeout"), self.episode.timeout)?;
        let w = &self.reward;
        for (name, v) in [
            ("lambda_dist", w.lambda_dist),
            ("lambda_col", w.lambda_col),
            ("lambda_smooth", w.lambda_smooth),
            ("collision_penalty", w.collision_penalty),
            ("mu", w.mu),
            ("d_min", w.d_min),
            ("eta", w.eta),
            ("success_bonus", w.success_bonus),
        ] {
            finite_nonneg(&k(&format!("reward.{name}")), v)?;
        }
        finite_pos(&k("reward.d_safe"), w.d_safe)?;
        if w.d_safe <= w.d_min {
            return Err(cfg_err(
                k("reward.d_safe"),
                format!("{} m must exceed d_min = {} m", w.d_safe, w.d_min),
            ));
        }
        finite_nonneg(&k("lidar_noise"), self.lidar_noise)?;
        finite_nonneg(&k("reward.time_cost"), w.time_cost)?;
        finite_nonneg(&k("reward.approach"), w.approach)?;
        finite_nonneg(&k("reward.approach_distance"), w.approach_distance)?;
        self.guidance.validate(&k("guidance"))?;
        self.shield.validate(&k("shield"))?;
        Ok(())
    }

    /// Number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.actions.linear.len() * self.actions.angular.len()
    }

    /// The (v, ω) command of action `a`, in m/s and rad/s.
    pub fn action(&self, a: usize) -> (f64, f64) {
        let n = self.actions.angular.len();
        (self.actions.linear[a / n], self.actions.angular[a % n])
    }

    /// The discrete action nearest to the command (v, ω), distances scaled by the robot's
    /// limits (the first one on ties).
    pub fn nearest_action(&self, v: f64, w: f64) -> usize {
        let (vm, wm) = (self.robot.v_max, self.robot.omega_max);
        (0..self.num_actions())
            .min_by(|&a, &b| {
                let d = |i: usize| {
                    let (av, aw) = self.action(i);
                    ((av - v) / vm).powi(2) + ((aw - w) / wm).powi(2)
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(0)
    }
}

/// `[sim.shield]`: the learned policies' safety filter (absent in a configuration: off).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShieldConfig {
    /// Rollout horizon, seconds (0: no filter).
    pub horizon: f64,
    /// Clearance kept beyond the robot radius along the rollout, metres.
    pub margin: f64,
    /// Window of the progress check, seconds (0 or absent: no recovery).
    #[serde(default)]
    pub stuck_time: f64,
    /// Displacement over `stuck_time` below which the robot counts as stuck, metres.
    #[serde(default = "default_stuck_distance")]
    pub stuck_distance: f64,
    /// Speed assumed for lidar points the static map does not explain (people, vehicles),
    /// m/s: along the rollout, the clearance kept from such a point grows by this speed times
    /// the time ahead (0 or absent: every point is treated as still).
    #[serde(default)]
    pub mover_speed: f64,
    /// Clearance kept from lidar points the static map does not explain (people, vehicles)
    /// beyond `margin`, metres: room for someone who walks on without seeing the robot, while
    /// shelves, walls and doorways keep `margin` alone (0 or absent: none; not written when 0,
    /// so configurations without it keep their hashes).
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub mover_margin: f64,
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

fn default_stuck_distance() -> f64 {
    0.3
}

impl Default for ShieldConfig {
    fn default() -> Self {
        Self {
            horizon: 0.0,
            margin: 0.05,
            stuck_time: 0.0,
            stuck_distance: default_stuck_distance(),
            mover_speed: 0.0,
            mover_margin: 0.0,
        }
    }
}

impl ShieldConfig {
    /// Range checks; errors name `prefix.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_ranges(
            prefix,
            &[
                ("horizon", self.horizon, 0.0, 10.0, "s"),
                ("margin", self.margin, 0.0, 2.0, "m"),
                ("stuck_time", self.stuck_time, 0.0, 60.0, "s"),
                ("mover_speed", self.mover_speed, 0.0, 5.0, "m/s"),
                ("mover_margin", self.mover_margin, 0.0, 2.0, "m"),
                ("stuck_distance", self.stuck_distance, 0.0, 10.0, "m"),
            ],
        )
    }

    /// Whether the filter is on.
    pub fn enabled(&self) -> bool {
        self.horizon > 0.0
    }
}
