//! Settings of the baseline navigators (`[baselines]` in the config).

/// The A* navigator: global planner on the inflated static map, regulated pure pursuit, a
/// costmap of lidar hits for replanning around what the static map does not know.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AstarNavConfig {
    /// Inflation beyond the robot radius, metres.
    pub inflation_margin: f64,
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
    /// Cell size of the local distance field, metres.
    pub grid_resolution: f64,
}

/// Both baselines' settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselinesConfig {
    /// The A* navigator.
    pub astar: AstarNavConfig,
    /// DWA.
    pub dwa: DwaConfig,
}

/// `[baselines.astar]` of the default configuration.
impl Default for AstarNavConfig {
    fn default() -> Self {
        Self {
            inflation_margin: 0.2,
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
        }
    }
}

fn check(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), (String, String)> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err((key.to_string(), format!("{v} not in [{lo}, {hi}]")))
    }
}

impl BaselinesConfig {
    /// Range checks; the error is (dotted key under `prefix`, reason).
    pub fn validate(&self, prefix: &str) -> Result<(), (String, String)> {
        let a = &self.astar;
        let d = &self.dwa;
        let k = |s: &str| format!("{prefix}.{s}");
        check(&k("astar.inflation_margin"), a.inflation_margin, 0.0, 2.0)?;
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
        check(&k("dwa.grid_resolution"), d.grid_resolution, 0.01, 0.5)?;
        Ok(())
    }
}
