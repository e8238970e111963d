//! The node's brain without its transport: messages in, commands out. [`Controller`] keeps
//! the map, the goal, the latest odometry and transforms, maps each scan onto the policy's
//! lidar, runs the simulator's observation pipeline ([`nav_sim::Observer`]) and asks the
//! policy, exactly as `nav eval` does in simulation: the same [`Policy`] trait, reset at the
//! goal's first decision, `command` before `act`, the command clamped to the robot's limits.
//!
//! Frames (REP 105): the static map's frame is `map`; the robot's pose comes from odometry
//! (`odom` → `base_link`) and the `map` → `odom` transform from `/tf`, taken as identity when
//! none is published (a robot without localisation). The laser's mount (`base_link` → the
//! scan's frame) comes from `/tf_static` or `/tf`, identity when none is published. Policies
//! work in the layout frame: the map frame shifted so the map's origin is (0, 0).

use std::collections::HashMap;

use nav_grid::{Cell, LocalMapConfig, Pose2, Scan, ScanGeometry};
use nav_sim::env::Step;
use nav_sim::scenario::ObstacleSpec;
use nav_sim::world::RobotState;
use nav_sim::{Environment, Layout, Observer, Policy, Scenario, SimConfig};

use crate::error::{Result, Ros2Error};
use crate::msgs::{LaserScan, OccupancyGrid, Odometry, PoseStamped, TransformStamped};
use crate::scan::{Mount, map_scan};

/// The node's settings besides the policy's own configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The simulator configuration the policy was trained and evaluated under (actions, robot
    /// limits, guidance, shield).
    pub sim: SimConfig,
    /// The policy's lidar.
    pub lidar: ScanGeometry,
    /// The policy's local map.
    pub local_map: LocalMapConfig,
    /// Success radius, metres: within it the node stops and drops the goal.
    pub goal_tolerance: f64,
    /// A scan older than this (seconds by the node's clock) stops the robot.
    pub scan_timeout: f64,
    /// The scenario seed a sampling planner (MPPI) draws from, as `nav eval` gives it.
    pub seed: u64,
    /// The robot's base frame.
    pub base_frame: String,
    /// The odometry frame.
    pub odom_frame: String,
    /// The map frame.
    pub map_frame: String,
}

impl ControllerConfig {
    /// The defaults for a policy's configuration: the episode's success radius, a 0.5 s scan
    /// timeout (five control periods at 10 Hz), REP 105 frame names.
    pub fn new(sim: SimConfig, lidar: ScanGeometry, local_map: LocalMapConfig) -> Self {
        Self {
            goal_tolerance: sim.episode.goal_radius,
            sim,
            lidar,
            local_map,
            scan_timeout: 0.5,
            seed: 0,
            base_frame: "base_link".into(),
            odom_frame: "odom".into(),
            map_frame: "map".into(),
        }
    }
}

/// Why the node commands zero velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The robot is within the goal tolerance; the goal is dropped.
    GoalReached,
    /// No scan for longer than the timeout.
    StaleScan,
    /// The scan could not be mapped onto the policy's lidar.
    BadScan,
}

/// What the node publishes after an input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Drive with (v, ω), m/s and rad/s.
    Drive(f64, f64),
    /// Publish zero velocity.
    Stop(StopReason),
}

/// The static map as the policies use it.
#[derive(Debug, Clone)]
pub struct MapFrame {
    /// The blocked cells as rectangles, layout frame.
    pub layout: Layout,
    /// The map origin's position in the map frame, metres.
    pub origin: [f64; 2],
}

/// An `OccupancyGrid` as the static layout the planners plan on: cells of −1 (unknown) or at
/// least 65 (map_server's `occupied_thresh`) are blocked, merged into rectangles as map files
/// are ([`nav_sim::grid_rects`]). The resolution is read as the decimal it was written as (a
/// `float32` 0.05 is 0.05, not 0.0500000007), so a map published from a 0.1 m grid
/// rasterises back to the same cells.
pub fn map_frame(msg: &OccupancyGrid) -> Result<MapFrame> {
    let bad = |field, reason: String| Ros2Error::bad("OccupancyGrid", field, reason);
    let i = &msg.info;
    let res: f64 = format!("{}", i.resolution).parse().unwrap_or(f64::NAN);
    if !(res.is_finite() && res > 0.0) {
        return Err(bad(
            "info.resolution",
            format!("{} must be positive", i.resolution),
        ));
    }
    let (w, h) = (i.width as usize, i.height as usize);
    if w == 0 || h == 0 {
        return Err(bad("info.width", format!("{w} x {h} cells: empty")));
    }
    if msg.data.len() != w * h {
        return Err(bad(
            "data",
            format!("{} values for {w} x {h} cells", msg.data.len()),
        ));
    }
    let yaw = i.origin.orientation.yaw();
    if yaw.abs() > 1e-6 {
        return Err(bad(
            "info.origin.orientation",
            format!("yaw {yaw} rad: only maps aligned with their frame are supported"),
        ));
    }
    let mut g = nav_grid::OccupancyGrid::new(w, h, res, Pose2::default(), Cell::Free)
        .map_err(|e| bad("info", e.to_string()))?;
    for r in 0..h {
        for c in 0..w {
            let v = msg.data[r * w + c];
            if v < 0 {
                g.set(c, r, Cell::Unknown);
            } else if v >= 65 {
                g.set(c, r, Cell::Occupied);
            }
        }
    }
    let (width, height, rects) = nav_sim::grid_rects(&g);
    Ok(MapFrame {
        layout: Layout::new(width, height, rects),
        origin: [i.origin.position.x, i.origin.position.y],
    })
}

/// The robot as a policy sees it: an [`Environment`] whose observation is built from the
/// robot's measurements. It is never stepped: the robot moves itself.
struct RobotEnv {
    cfg: SimConfig,
    observer: Observer,
    scenario: Option<Scenario>,
    robot: Option<RobotState>,
    scan: Scan,
    time: f64,
}

impl Environment for RobotEnv {
    fn reset(&mut self, _seed: u64) -> nav_sim::Result<()> {
        Err(nav_sim::SimError::Step(
            "a robot's environment cannot be reset: send a goal".into(),
        ))
    }
    fn step(&mut self, _action: usize) -> Step {
        unreachable!("policies read an environment, they never step it")
    }
    fn obs_map(&self) -> &[f32] {
        self.observer.map()
    }
    fn obs_aux(&self) -> &[f32] {
        self.observer.aux()
    }
    fn num_actions(&self) -> usize {
        self.cfg.num_actions()
    }
    fn scenario(&self) -> Option<&Scenario> {
        self.scenario.as_ref()
    }
    fn robot(&self) -> Option<RobotState> {
        self.robot
    }
    fn scan(&self) -> &Scan {
        &self.scan
    }
    fn config(&self) -> &SimConfig {
        &self.cfg
    }
    fn time(&self) -> f64 {
        self.time
    }
}

/// One goal being driven to.
#[derive(Debug, Clone, Copy)]
struct Goal {
    /// Map frame, metres.
    in_map: [f64; 2],
    /// Stamp of the goal's first decision, seconds (None before it).
    t0: Option<f64>,
}

/// The transport-free controller (see the module docs).
pub struct Controller {
    cfg: ControllerConfig,
    policy: Box<dyn Policy>,
    env: RobotEnv,
    map: Option<MapFrame>,
    goal: Option<Goal>,
    odom: Option<Odometry>,
    /// Transforms by (parent, child).
    tf: HashMap<(String, String), TransformStamped>,
    prev_omega: f64,
    /// The node's clock at the last scan, seconds.
    last_scan: Option<f64>,
    warned: std::collections::HashSet<&'static str>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("policy", &self.policy.name())
            .field("goal", &self.goal)
            .finish()
    }
}

fn trim(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

impl Controller {
    /// A controller driving with `policy`.
    pub fn new(cfg: ControllerConfig, policy: Box<dyn Policy>) -> Result<Self> {
        cfg.sim.validate("sim")?;
        let observer = Observer::new(&cfg.sim, cfg.local_map.clone())?;
        let env = RobotEnv {
            cfg: cfg.sim.clone(),
            observer,
            scenario: None,
            robot: None,
            scan: cfg.lidar.empty_scan(),
            time: 0.0,
        };
        Ok(Self {
            cfg,
            policy,
            env,
            map: None,
            goal: None,
            odom: None,
            tf: HashMap::new(),
            prev_omega: 0.0,
            last_scan: None,
            warned: Default::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The policy's name.
    pub fn policy_name(&self) -> &str {
        self.policy.name()
    }

    fn warn_once(&mut self, key: &'static str, text: &str) {
        if self.warned.insert(key) {
            tracing::warn!("{text}");
        }
    }

    /// A new static map (`/map`). A goal being driven to is planned again on it.
    pub fn set_map(&mut self, msg: &OccupancyGrid) -> Result<()> {
        let m = map_frame(msg)?;
        tracing::info!(
            "map: {} x {} cells of {} m, {} rectangles",
            msg.info.width,
            msg.info.height,
            msg.info.resolution,
            m.layout.rects.len()
        );
        self.map = Some(m);
        if let Some(g) = self.goal.as_mut() {
            g.t0 = None;
        }
        Ok(())
    }

    /// Transforms from `/tf` or `/tf_static`.
    pub fn add_transforms(&mut self, transforms: &[TransformStamped]) {
        for t in transforms {
            let key = (
                trim(&t.header.frame_id).to_string(),
                trim(&t.child_frame_id).to_string(),
            );
            self.tf.insert(key, t.clone());
        }
    }

    fn transform(&self, parent: &str, child: &str) -> Option<[f64; 3]> {
        self.tf
            .get(&(parent.to_string(), child.to_string()))
            .map(|t| {
                let tr = &t.transform;
                [tr.translation.x, tr.translation.y, tr.rotation.yaw()]
            })
    }

    /// `map` → `odom`, identity (said once) when not published.
    fn map_to_odom(&mut self) -> [f64; 3] {
        let (m, o) = (self.cfg.map_frame.clone(), self.cfg.odom_frame.clone());
        match self.transform(&m, &o) {
            Some(t) => t,
            None => {
                self.warn_once(
                    "map_odom",
                    &format!("no {m} -> {o} transform on /tf: taking it as identity (a robot without localisation)"),
                );
                [0.0; 3]
            }
        }
    }

    /// The laser's mount on the robot, identity (said once) when not published.
    fn mount(&mut self, frame: &str) -> Mount {
        let frame = trim(frame);
        let base = self.cfg.base_frame.clone();
        if frame.is_empty() || frame == base {
            return [0.0; 3];
        }
        match self.transform(&base, frame) {
            Some(t) => t,
            None => {
                self.warn_once(
                    "mount",
                    &format!("no {base} -> {frame} transform on /tf_static or /tf: taking the laser as mounted at the robot's centre, facing forward"),
                );
                [0.0; 3]
            }
        }
    }

    /// A new goal (`/goal_pose`) in the map frame (or the odometry frame). A goal that
    /// arrives before the map waits for it.
    pub fn set_goal(&mut self, msg: &PoseStamped) -> Result<()> {
        let frame = trim(&msg.header.frame_id).to_string();
        let p = [msg.pose.position.x, msg.pose.position.y];
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Ros2Error::bad(
                "PoseStamped",
                "pose.position",
                format!("({}, {}) is not finite", p[0], p[1]),
            ));
        }
        let in_map = if frame.is_empty() || frame == self.cfg.map_frame {
            p
        } else if frame == self.cfg.odom_frame {
            compose(self.map_to_odom(), [p[0], p[1], 0.0])
        } else {
            return Err(Ros2Error::bad(
                "PoseStamped",
                "header.frame_id",
                format!(
                    "`{frame}`: goals are taken in `{}` or `{}`",
                    self.cfg.map_frame, self.cfg.odom_frame
                ),
            ));
        };
        tracing::info!(
            "goal: ({:.2}, {:.2}) in {}",
            in_map[0],
            in_map[1],
            self.cfg.map_frame
        );
        self.set_goal_in_map(in_map);
        Ok(())
    }

    /// A new goal at (x, y) of the map frame, metres.
    pub fn set_goal_in_map(&mut self, in_map: [f64; 2]) {
        self.goal = Some(Goal { in_map, t0: None });
    }

    /// The goal being driven to, map frame, metres (what a restarted node needs back).
    pub fn goal_in_map(&self) -> Option<[f64; 2]> {
        self.goal.map(|g| g.in_map)
    }

    /// The latest odometry (`/odom`).
    pub fn set_odom(&mut self, msg: Odometry) {
        self.odom = Some(msg);
    }

    /// Whether a goal is being driven to.
    pub fn has_goal(&self) -> bool {
        self.goal.is_some()
    }

    /// The robot's state in the layout frame from the latest odometry.
    fn robot_state(&mut self) -> Option<RobotState> {
        let odom = self.odom.clone()?;
        let origin = self.map.as_ref()?.origin;
        let p = &odom.pose.pose;
        let in_odom = [p.position.x, p.position.y, p.orientation.yaw()];
        let t = self.map_to_odom();
        let in_map = compose(t, in_odom);
        let th = in_odom[2] + t[2];
        Some(RobotState {
            pose: [in_map[0] - origin[0], in_map[1] - origin[1], th],
            v: odom.twist.twist.linear.x,
            omega: odom.twist.twist.angular.z,
        })
    }

    /// A scan arrived at `now` (the node's clock, seconds): the decision for it. `None`
    /// while there is nothing to drive to (no map, no goal, no odometry yet).
    pub fn on_scan(&mut self, msg: &LaserScan, now: f64) -> Result<Option<Decision>> {
        self.last_scan = Some(now);
        let (Some(goal), Some(map)) = (self.goal, self.map.as_ref()) else {
            return Ok(None);
        };
        let goal_at = [
            goal.in_map[0] - map.origin[0],
            goal.in_map[1] - map.origin[1],
        ];
        let Some(robot) = self.robot_state() else {
            self.warn_once("odom", "a scan before any odometry on /odom: waiting");
            return Ok(None);
        };
        let mount = self.mount(&msg.header.frame_id);
        let lm = &self.cfg.local_map;
        let half_diagonal = lm.size as f32 * lm.resolution / 2.0 * std::f32::consts::SQRT_2;
        let scan = match map_scan(
            msg,
            mount,
            &self.cfg.lidar,
            half_diagonal,
            self.cfg.sim.robot.radius as f32,
        ) {
            Ok(s) => s,
            Err(e) => {
                self.prev_omega = 0.0;
                return Err(e);
            }
        };
        let [x, y, _] = robot.pose;
        if (goal_at[0] - x).hypot(goal_at[1] - y) < self.cfg.goal_tolerance {
            tracing::info!("goal reached");
            self.goal = None;
            self.prev_omega = 0.0;
            return Ok(Some(Decision::Stop(StopReason::GoalReached)));
        }
        let stamp = msg.header.stamp.secs();
        let first = goal.t0.is_none();
        if first {
            let layout = self
                .map
                .as_ref()
                .map(|m| m.layout.clone())
                .unwrap_or_else(|| Layout::new(1.0, 1.0, Vec::new()));
            self.env.observer.start(&layout, goal_at);
            self.env.scenario = Some(robot_scenario(layout, robot.pose, goal_at, &self.cfg));
            self.prev_omega = 0.0;
            if let Some(g) = self.goal.as_mut() {
                g.t0 = Some(stamp);
            }
        }
        let t0 = self.goal.and_then(|g| g.t0).unwrap_or(stamp);
        self.env.time = stamp - t0;
        self.env.robot = Some(robot);
        self.env.scan = scan;
        self.env.observer.observe(
            &self.env.scan,
            robot.pose,
            robot.v,
            self.prev_omega,
            goal_at,
        );
        if first {
            self.policy.reset(&self.env)?;
        }
        let (v, w) = match self.policy.command(&self.env) {
            Some(c) => c,
            None => self.cfg.sim.action(self.policy.act(&self.env)),
        };
        let rc = &self.cfg.sim.robot;
        let (v, w) = (v.clamp(0.0, rc.v_max), w.clamp(-rc.omega_max, rc.omega_max));
        self.prev_omega = w;
        Ok(Some(Decision::Drive(v, w)))
    }

    /// Called on every tick of the node's loop at `now`: a stop when a goal is being driven
    /// to and the last scan is older than the timeout.
    pub fn check_timeout(&mut self, now: f64) -> Option<Decision> {
        self.goal?;
        let last = self.last_scan?;
        (now - last > self.cfg.scan_timeout).then(|| {
            self.prev_omega = 0.0;
            Decision::Stop(StopReason::StaleScan)
        })
    }
}

/// `b` (x, y, θ) expressed in `a`'s parent frame: `a ∘ b`, (x, y) only.
fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 2] {
    let (c, s) = (a[2].cos(), a[2].sin());
    if a == [0.0; 3] {
        return [b[0], b[1]];
    }
    [a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1]]
}

/// The scenario a planner sees on a robot: the map, the start (where the robot was at the
/// goal's first decision), the goal; no moving obstacles are known.
fn robot_scenario(
    layout: Layout,
    start: [f64; 3],
    goal: [f64; 2],
    cfg: &ControllerConfig,
) -> Scenario {
    Scenario {
        family: "ros2".into(),
        seed: cfg.seed,
        layout,
        lanes: Vec::new(),
        start,
        goal,
        shortest_path: f64::NAN,
        obstacles: ObstacleSpec {
            pedestrians: 0,
            pedestrian_radius: 0.0,
            pedestrian_speed: [0.0, 0.0],
            pause_probability: 0.0,
            pedestrian_model: Default::default(),
            vehicles: 0,
            vehicle_size: [0.0, 0.0],
            vehicle_speed: 0.0,
        },
        timeout: None,
        goal_radius: Some(cfg.goal_tolerance),
        reference_length: None,
    }
}
