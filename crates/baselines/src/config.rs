//! Settings of the baseline navigators (`[baselines]` in the config).

/// The A* navigator: global planner on the inflated static map, regulated pure pursuit, a
/// costmap of lidar hits for replanning around what the static map does not know.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AstarNavConfig {
    /// Inflation beyond the robot radius, metres.
    pub inflation_margin: f64,
    /// The smallest margin tried when no path keeps `inflation_margin`: the static map is
    /// inflated again 0.05 m less at a time down to this, and the path of the largest margin
    /// that connects start and goal is followed (a doorway narrower than the full inflation
    /// is still passed), metres. Equal to `inflation_margin`: no second try.
    pub min_inflation_margin: f64,
    /// 8-connected (true) or 4-connected.
    pub diagonal: bool,
    /// Allow diagonal steps past blocked corners.
    pub corner_cutting: bool,
    /// String-pull the grid path into straight legs.
    pub smooth: bool,
    /// Pure-pursuit lookahead distance, metres.
    pub lookahead: f64,
    /// Heading error beyond which the robot turns in place, radians.
    pub rotate_threshold: f64,
    /// Minimum time between two replans, seconds.
    pub replan_period: f64,
    /// How long a lidar hit off the static map stays in the costmap, seconds.
    pub obstacle_memory: f64,
    /// How far along the path a costmap obstacle counts as blocking it, metres.
    pub blocked_lookahead: f64,
    /// Time over which each command is checked against the lidar points, seconds.
    pub collision_horizon: f64,
}

/// The Dynamic Window Approach (Fox, Burgard & Thrun 1997) over the discrete action set.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DwaConfig {
    /// Simulated horizon of each candidate, seconds.
    pub horizon: f64,
    /// Weight of the heading term (alignment with the target point at the horizon).
    pub heading_weight: f64,
    /// Weight of the clearance term.
    pub clearance_weight: f64,
    /// Weight of the velocity term.
    pub velocity_weight: f64,
    /// Clearance beyond which the clearance term saturates, metres.
    pub clearance_cap: f64,
    /// Extra clearance below which a trajectory is rejected as colliding, metres.
    pub safety_margin: f64,
    /// The target is the global path's point this far ahead, metres.
    pub waypoint_distance: f64,
    /// Inflation beyond the robot radius for the global path, metres.
    pub inflation_margin: f64,
    /// The smallest margin tried for the global path, metres, as
    /// [`AstarNavConfig::min_inflation_margin`].
    pub min_inflation_margin: f64,
    /// Cell size of the local distance field, metres.
    pub grid_resolution: f64,
}

/// Model Predictive Path Integral control as Nav2's `nav2_mppi_controller` documents it
/// (README of ros-navigation/navigation2 @ 00ec3d4: its parameter defaults and the critic
/// weights of its configuration example). Where our robot or task differs the value is ours and
/// its doc says so.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MppiConfig {
    /// Sampled control sequences per decision (Nav2: 1000; its example: 2000).
    pub batch_size: usize,
    /// Points per sequence (Nav2: 56).
    pub time_steps: usize,
    /// Time between two points, seconds (Nav2: 0.05).
    pub model_dt: f64,
    /// Sampling standard deviations of v (m/s) and ω (rad/s) (Nav2: 0.2, 0.4).
    pub vx_std: f64,
    /// See `vx_std`.
    pub wz_std: f64,
    /// Softmax temperature over the costs (Nav2: 0.3).
    pub temperature: f64,
    /// Weight of the control cost of the noise against the previous sequence (Nav2: 0.015).
    pub gamma: f64,
    /// ConstraintCritic weight: velocities beyond the limits (Nav2: 4.0).
    pub constraint_weight: f64,
    /// GoalCritic weight and the goal distance below which it applies, metres (Nav2: 5.0, 1.4).
    pub goal_weight: f64,
    /// See `goal_weight`.
    pub goal_threshold: f64,
    /// PreferForwardCritic weight and threshold (Nav2: 5.0, 0.5; our robot cannot reverse, so
    /// it never pays).
    pub prefer_forward_weight: f64,
    /// See `prefer_forward_weight`.
    pub prefer_forward_threshold: f64,
    /// ObstaclesCritic (the distance-based critic; we have lidar distances, not a costmap):
    /// weight of the near-collision term within `collision_margin` of the robot's disc (Nav2:
    /// 20.0, 0.1 m).
    pub critical_weight: f64,
    /// See `critical_weight`.
    pub collision_margin: f64,
    /// Weight of the repulsion within `inflation_radius` metres of the disc (Nav2: 1.5; the
    /// radius is ours: the A* navigator's inflation margin, 0.2 m, as Nav2 takes it from the
    /// costmap's inflation layer).
    pub repulsion_weight: f64,
    /// See `repulsion_weight`.
    pub inflation_radius: f64,
    /// Cost of a trajectory that collides (Nav2: 100000).
    pub collision_cost: f64,
    /// Within this distance of the goal the repulsion is dropped, metres (Nav2: 0.5).
    pub near_goal_distance: f64,
    /// PathAlignCritic weight, point step, furthest-point offset, goal threshold and the path
    /// occupancy above which it is skipped (Nav2 example: 14.0, 4, 20, 0.5 m, 0.05).
    pub path_align_weight: f64,
    /// See `path_align_weight`.
    pub path_align_step: usize,
    /// See `path_align_weight`.
    pub path_align_offset: usize,
    /// See `path_align_weight`.
    pub path_align_threshold: f64,
    /// See `path_align_weight`.
    pub max_path_occupancy_ratio: f64,
    /// PathFollowCritic weight, offset (path points) and threshold (Nav2 example: 5.0, 5, 1.4).
    pub path_follow_weight: f64,
    /// See `path_follow_weight`.
    pub path_follow_offset: usize,
    /// See `path_follow_weight`.
    pub path_follow_threshold: f64,
    /// PathAngleCritic weight, offset, threshold and the angle above which it applies, radians
    /// (Nav2 example: 2.0, 4, 0.5, 1.0; forward preference).
    pub path_angle_weight: f64,
    /// See `path_angle_weight`.
    pub path_angle_offset: usize,
    /// See `path_angle_weight`.
    pub path_angle_threshold: f64,
    /// See `path_angle_weight`.
    pub max_angle_to_furthest: f64,
    /// Spacing of the global path's points, metres (Nav2 follows the planner's path at the
    /// costmap resolution, typically 0.05 m).
    pub path_resolution: f64,
    /// Inflation beyond the robot radius of the static map the global path is planned on,
    /// metres (ours: DWA's 0.1).
    pub inflation_margin: f64,
    /// The smallest margin tried for the global path, metres, as
    /// [`AstarNavConfig::min_inflation_margin`].
    pub min_inflation_margin: f64,
    /// Cell size of the distance field of the lidar points, metres.
    pub grid_resolution: f64,
    /// Emit the nearest of the discrete actions instead of the continuous command (to compare
    /// on the action grid the learned policy uses).
    pub discrete: bool,
}

impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            batch_size: 1000,
            time_steps: 56,
            model_dt: 0.05,
            vx_std: 0.2,
            wz_std: 0.4,
            temperature: 0.3,
            gamma: 0.015,
            constraint_weight: 4.0,
            goal_weight: 5.0,
            goal_threshold: 1.4,
            prefer_forward_weight: 5.0,
            prefer_forward_threshold: 0.5,
            critical_weight: 20.0,
            collision_margin: 0.1,
            repulsion_weight: 1.5,
            inflation_radius: 0.2,
            collision_cost: 100_000.0,
            near_goal_distance: 0.5,
            path_align_weight: 14.0,
            path_align_step: 4,
            path_align_offset: 20,
            path_align_threshold: 0.5,
            max_path_occupancy_ratio: 0.05,
            path_follow_weight: 5.0,
            path_follow_offset: 5,
            path_follow_threshold: 1.4,
            path_angle_weight: 2.0,
            path_angle_offset: 4,
            path_angle_threshold: 0.5,
            max_angle_to_furthest: 1.0,
            path_resolution: 0.05,
            inflation_margin: 0.1,
            min_inflation_margin: 0.05,
            grid_resolution: 0.05,
            discrete: false,
        }
    }
}

/// The baselines' settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselinesConfig {
    /// The A* navigator.
    pub astar: AstarNavConfig,
    /// DWA.
    pub dwa: DwaConfig,
    /// MPPI (absent in a configuration: Nav2's defaults, [`MppiConfig::default`]).
    #[serde(default)]
    pub mppi: MppiConfig,
    /// Nav2's progress checker and recoveries around all three (absent in a configuration:
    /// off, as every result before 2026-12-24 ran them).
    #[serde(default = "crate::recovery::RecoveryConfig::off")]
    pub recovery: crate::recovery::RecoveryConfig,
}

/// `[baselines.astar]` of the default configuration.
impl Default for AstarNavConfig {
    fn default() -> Self {
        Self {
            inflation_margin: 0.2,
            min_inflation_margin: 0.05,
            diagonal: true,
            corner_cutting: false,
            smooth: true,
            lookahead: 0.8,
            rotate_threshold: 0.9,
            replan_period: 0.5,
            obstacle_memory: 1.0,
            blocked_lookahead: 3.0,
            collision_horizon: 0.6,
        }
    }
}

/// `[baselines.dwa]` of the default configuration.
impl Default for DwaConfig {
    fn default() -> Self {
        Self {
            horizon: 1.5,
            heading_weight: 1.0,
            clearance_weight: 0.4,
            velocity_weight: 0.6,
            clearance_cap: 1.0,
            safety_margin: 0.05,
            waypoint_distance: 1.5,
            inflation_margin: 0.1,
            min_inflation_margin: 0.05,
            grid_resolution: 0.05,
        }
    }
}

/// `[baselines]` of the default configuration (`configs/default.toml`; a test of
/// `nav-experiments` keeps the two equal).
impl Default for BaselinesConfig {
    fn default() -> Self {
        Self {
            astar: AstarNavConfig::default(),
            dwa: DwaConfig::default(),
            mppi: MppiConfig::default(),
            recovery: crate::recovery::RecoveryConfig::default(),
        }
    }
}

fn check(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), nav_core::ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(nav_core::ConfigError::new(
            key,
            format!("{v} not in [{lo}, {hi}]"),
        ))
    }
}

impl BaselinesConfig {
    /// Range checks; the error is (dotted key under `prefix`, reason).
    pub fn validate(&self, prefix: &str) -> Result<(), nav_core::ConfigError> {
        let a = &self.astar;
        let d = &self.dwa;
        let k = |s: &str| format!("{prefix}.{s}");
        check(&k("astar.inflation_margin"), a.inflation_margin, 0.0, 2.0)?;
        let ladder = |planner: &str, margin: f64, min: f64| {
            check(
                &k(&format!("{planner}.min_inflation_margin")),
                min,
                0.0,
                margin,
            )
        };
        ladder("astar", a.inflation_margin, a.min_inflation_margin)?;
        check(&k("astar.lookahead"), a.lookahead, 0.05, 10.0)?;
        check(&k("astar.rotate_threshold"), a.rotate_threshold, 0.0, 3.2)?;
        check(&k("astar.replan_period"), a.replan_period, 0.0, 60.0)?;
        check(&k("astar.obstacle_memory"), a.obstacle_memory, 0.0, 60.0)?;
        check(
            &k("astar.blocked_lookahead"),
            a.blocked_lookahead,
            0.0,
            50.0,
        )?;
        check(&k("astar.collision_horizon"), a.collision_horizon, 0.0, 5.0)?;
        check(&k("dwa.horizon"), d.horizon, 0.1, 10.0)?;
        check(&k("dwa.heading_weight"), d.heading_weight, 0.0, 1e3)?;
        check(&k("dwa.clearance_weight"), d.clearance_weight, 0.0, 1e3)?;
        check(&k("dwa.velocity_weight"), d.velocity_weight, 0.0, 1e3)?;
        check(&k("dwa.clearance_cap"), d.clearance_cap, 0.01, 10.0)?;
        check(&k("dwa.safety_margin"), d.safety_margin, 0.0, 1.0)?;
        check(&k("dwa.waypoint_distance"), d.waypoint_distance, 0.1, 20.0)?;
        check(&k("dwa.inflation_margin"), d.inflation_margin, 0.0, 2.0)?;
        ladder("dwa", d.inflation_margin, d.min_inflation_margin)?;
        check(&k("dwa.grid_resolution"), d.grid_resolution, 0.01, 0.5)?;
        let m = &self.mppi;
        let count = |key: &str, v: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(nav_core::ConfigError::new(
                    k(key),
                    format!("{v} not in [{lo}, {hi}]"),
                ))
            }
        };
        count("mppi.batch_size", m.batch_size, 1, 100_000)?;
        count("mppi.time_steps", m.time_steps, 2, 10_000)?;
        count("mppi.path_align_step", m.path_align_step, 1, 1000)?;
        count("mppi.path_align_offset", m.path_align_offset, 0, 100_000)?;
        count("mppi.path_follow_offset", m.path_follow_offset, 0, 100_000)?;
        count("mppi.path_angle_offset", m.path_angle_offset, 0, 100_000)?;
        check(&k("mppi.model_dt"), m.model_dt, 0.001, 1.0)?;
        check(&k("mppi.vx_std"), m.vx_std, 0.0, 10.0)?;
        check(&k("mppi.wz_std"), m.wz_std, 0.0, 10.0)?;
        check(&k("mppi.temperature"), m.temperature, 1e-6, 1e6)?;
        check(&k("mppi.gamma"), m.gamma, 0.0, 1e3)?;
        for (key, v) in [
            ("constraint_weight", m.constraint_weight),
            ("goal_weight", m.goal_weight),
            ("prefer_forward_weight", m.prefer_forward_weight),
            ("critical_weight", m.critical_weight),
            ("repulsion_weight", m.repulsion_weight),
            ("path_align_weight", m.path_align_weight),
            ("path_follow_weight", m.path_follow_weight),
            ("path_angle_weight", m.path_angle_weight),
        ] {
            check(&k(&format!("mppi.{key}")), v, 0.0, 1e6)?;
        }
        check(&k("mppi.collision_cost"), m.collision_cost, 0.0, 1e12)?;
        for (key, v) in [
            ("goal_threshold", m.goal_threshold),
            ("prefer_forward_threshold", m.prefer_forward_threshold),
            ("collision_margin", m.collision_margin),
            ("inflation_radius", m.inflation_radius),
            ("near_goal_distance", m.near_goal_distance),
            ("path_align_threshold", m.path_align_threshold),
            ("path_follow_threshold", m.path_follow_threshold),
            ("path_angle_threshold", m.path_angle_threshold),
            ("inflation_margin", m.inflation_margin),
        ] {
            check(&k(&format!("mppi.{key}")), v, 0.0, 100.0)?;
        }
        check(
            &k("mppi.max_path_occupancy_ratio"),
            m.max_path_occupancy_ratio,
            0.0,
            1.0,
        )?;
        check(
            &k("mppi.max_angle_to_furthest"),
            m.max_angle_to_furthest,
            0.0,
            3.2,
        )?;
        ladder("mppi", m.inflation_margin, m.min_inflation_margin)?;
        check(&k("mppi.path_resolution"), m.path_resolution, 0.01, 1.0)?;
        check(&k("mppi.grid_resolution"), m.grid_resolution, 0.01, 0.5)?;
        let r = &self.recovery;
        check(
            &k("recovery.progress_radius"),
            r.progress_radius,
            0.0,
            100.0,
        )?;
        check(&k("recovery.progress_time"), r.progress_time, 0.1, 1e4)?;
        check(&k("recovery.spin_angle"), r.spin_angle, 0.0, 100.0)?;
        check(&k("recovery.spin_speed"), r.spin_speed, 0.01, 100.0)?;
        check(&k("recovery.wait"), r.wait, 0.0, 1e4)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inflation_ladder_cannot_start_below_its_floor() {
        assert!(BaselinesConfig::default().validate("baselines").is_ok());
        for planner in ["astar", "dwa", "mppi"] {
            let mut c = BaselinesConfig::default();
            match planner {
                "astar" => c.astar.min_inflation_margin = 0.3,
                "dwa" => c.dwa.min_inflation_margin = 0.15,
                _ => c.mppi.min_inflation_margin = f64::NAN,
            }
            let e = c.validate("baselines").unwrap_err().to_string();
            assert!(
                e.contains(&format!("baselines.{planner}.min_inflation_margin")),
                "{planner}: {e}"
            );
        }
        let mut c = BaselinesConfig::default();
        c.astar.min_inflation_margin = c.astar.inflation_margin;
        assert!(c.validate("baselines").is_ok(), "no ladder is allowed");
    }
}
