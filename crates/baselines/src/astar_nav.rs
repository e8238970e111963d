//! The A* navigator: a global path on the inflated static map (A*, string-pulled), followed
//! by a regulated pure-pursuit controller whose (v, ω) is mapped to the nearest discrete
//! action (the learned policy's action set, for a fair test). Lidar hits that the static map
//! does not explain go into a costmap for `obstacle_memory` seconds; when one of them comes
//! within the inflation radius of the path ahead, the path is replanned around them, at most
//! once per `replan_period`. Every command is rolled forward for `collision_horizon` seconds
//! against the lidar points and replaced by the nearest safe action when it would collide.
//! All of this runs inside `act`, so the measured decision latency includes planning.

use nav_sim::{Environment, Policy, SimConfig};

use crate::astar::{AstarConfig, PlanError};
use crate::config::AstarNavConfig;
use crate::navigate::{
    StaticMap, global_plan, lidar_points, lookahead_point, min_distance, nearest_action, rollout,
};

/// Beyond this distance from static obstacles a lidar hit is a costmap obstacle, metres.
const STATIC_TOLERANCE: f64 = 0.15;

/// The A* + pure pursuit + replanning baseline.
#[derive(Debug, Clone)]
pub struct AstarNavigator {
    cfg: AstarNavConfig,
    sim: SimConfig,
    map: Option<StaticMap>,
    path: Vec<[f64; 2]>,
    seg: usize,
    goal: [f64; 2],
    /// Time of the last off-map hit per planning cell (−∞: none).
    marks: Vec<f64>,
    marked: Vec<usize>,
    t: f64,
    last_replan: f64,
    error: Option<PlanError>,
    replans: usize,
    pts: Vec<[f64; 2]>,
    roll: Vec<[f64; 3]>,
}

impl AstarNavigator {
    /// A navigator for robots and actions as in `sim`.
    pub fn new(cfg: AstarNavConfig, sim: SimConfig) -> Self {
        Self {
            cfg,
            sim,
            map: None,
            path: Vec::new(),
            seg: 0,
            goal: [0.0; 2],
            marks: Vec::new(),
            marked: Vec::new(),
            t: 0.0,
            last_replan: f64::NEG_INFINITY,
            error: None,
            replans: 0,
            pts: Vec::new(),
            roll: Vec::new(),
        }
    }

    /// Why the last plan failed, if it did (the robot then stops and the episode times out).
    pub fn last_error(&self) -> Option<&PlanError> {
        self.error.as_ref()
    }

    /// The current path (world waypoints).
    pub fn path(&self) -> &[[f64; 2]] {
        &self.path
    }

    /// Replans done in this episode.
    pub fn replans(&self) -> usize {
        self.replans
    }

    /// The inflation of this episode's planning map (`global_plan`'s ladder may have narrowed
    /// it below `radius + inflation_margin`), metres.
    fn inflation(&self) -> f64 {
        self.map
            .as_ref()
            .map_or(self.sim.robot.radius + self.cfg.inflation_margin, |m| {
                m.inflation
            })
    }

    /// Updates the costmap from the current lidar points; returns whether a live costmap
    /// obstacle lies within the inflation radius of the next `blocked_lookahead` metres.
    fn update_costmap(&mut self, pos: [f64; 2]) -> bool {
        let Some(map) = &self.map else { return false };
        let w = map.width();
        for p in &self.pts {
            let c = map.cell(*p);
            let i = c.1 * w + c.0;
            if f64::from(map.dist.distances()[i]) > STATIC_TOLERANCE {
                if self.marks[i] == f64::NEG_INFINITY {
                    self.marked.push(i);
                }
                self.marks[i] = self.t;
            }
        }
        let (t, mem) = (self.t, self.cfg.obstacle_memory);
        let marks = &mut self.marks;
        self.marked.retain(|&i| {
            let alive = t - marks[i] <= mem;
            if !alive {
                marks[i] = f64::NEG_INFINITY;
            }
            alive
        });
        if self.marked.is_empty() || self.path.len() < 2 {
            return false;
        }
        let r2 = self.inflation().powi(2);
        // Sample the path ahead every 0.1 m.
        let mut s = 0.0;
        while s <= self.cfg.blocked_lookahead {
            let (q, _) = lookahead_point(&self.path, pos, self.seg, s);
            for &i in &self.marked {
                let c = StaticMap::centre((i % w, i / w));
                if (c[0] - q[0]).powi(2) + (c[1] - q[1]).powi(2) < r2 {
                    return true;
                }
            }
            s += 0.1;
        }
        false
    }

    fn replan(&mut self, pos: [f64; 2]) {
        let Some(map) = &self.map else { return };
        let (w, h) = (map.width(), map.height());
        let mut free = map.free.clone();
        let r = (self.inflation() / crate::navigate::PLAN_RES).ceil() as i64;
        for &i in &self.marked {
            let (cx, cy) = ((i % w) as i64, (i / w) as i64);
            for dy in -r..=r {
                for dx in -r..=r {
                    let (x, y) = (cx + dx, cy + dy);
                    if x >= 0
                        && y >= 0
                        && (x as usize) < w
                        && (y as usize) < h
                        && dx * dx + dy * dy <= r * r
                    {
                        free[y as usize * w + x as usize] = false;
                    }
                }
            }
        }
        if let Ok(p) = map.plan(&free, pos, self.goal, self.cfg.smooth) {
            self.path = p;
            self.seg = 0;
            self.replans += 1;
        }
        self.last_replan = self.t;
    }

    /// The pure-pursuit command toward the path, regulated by curvature and goal distance.
    fn pursue(&mut self, pose: [f64; 3]) -> (f64, f64) {
        let pos = [pose[0], pose[1]];
        let (target, seg) = lookahead_point(&self.path, pos, self.seg, self.cfg.lookahead);
        self.seg = seg;
        let (dx, dy) = (target[0] - pos[0], target[1] - pos[1]);
        let (c, s) = (pose[2].cos(), pose[2].sin());
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        let alpha = ly.atan2(lx);
        let (vm, wm) = (self.sim.robot.v_max, self.sim.robot.omega_max);
        if alpha.abs() > self.cfg.rotate_threshold {
            return (0.0, alpha.signum() * wm);
        }
        let l2 = (lx * lx + ly * ly).max(1e-6);
        let kappa = 2.0 * ly / l2;
        let goal_d = (self.goal[0] - pos[0]).hypot(self.goal[1] - pos[1]);
        // Regulation: slow down in tight turns (radius under 0.9 m) and near the goal.
        let mut v = vm;
        if kappa.abs() > 1.0 / 0.9 {
            v *= (1.0 / 0.9) / kappa.abs();
        }
        v = v.min(goal_d.max(0.1) * 1.5);
        let mut w = v * kappa;
        if w.abs() > wm {
            v *= wm / w.abs();
            w = w.signum() * wm;
        }
        (v, w)
    }
}

impl Policy for AstarNavigator {
    fn name(&self) -> &str {
        "astar"
    }

    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        let cfg = AstarConfig {
            diagonal: self.cfg.diagonal,
            corner_cutting: self.cfg.corner_cutting,
        };
        let margins = [self.cfg.inflation_margin, self.cfg.min_inflation_margin];
        let radius = self.sim.robot.radius;
        let (map, goal, path) = global_plan(env, "astar", radius, margins, cfg, self.cfg.smooth)?;
        self.goal = goal;
        self.marks = vec![f64::NEG_INFINITY; map.width() * map.height()];
        self.marked.clear();
        self.t = 0.0;
        self.last_replan = f64::NEG_INFINITY;
        self.replans = 0;
        self.seg = 0;
        (self.path, self.error) = match path {
            Ok(p) => (p, None),
            Err(e) => (Vec::new(), Some(e)),
        };
        self.map = Some(map);
        Ok(())
    }

    fn clear_costmaps(&mut self, env: &dyn Environment) {
        for &i in &self.marked {
            self.marks[i] = f64::NEG_INFINITY;
        }
        self.marked.clear();
        if let Some(r) = env.robot() {
            self.replan([r.pose[0], r.pose[1]]);
        }
    }

    fn act(&mut self, env: &dyn Environment) -> usize {
        let stop = nearest_action(&self.sim, 0.0, 0.0);
        let Some(robot) = env.robot() else {
            return stop;
        };
        if self.error.is_some() || self.path.len() < 2 {
            return stop;
        }
        let pose = robot.pose;
        let pos = [pose[0], pose[1]];
        lidar_points(env, &mut self.pts);
        let blocked = self.update_costmap(pos);
        if blocked && self.t - self.last_replan >= self.cfg.replan_period {
            self.replan(pos);
        }
        let (v, w) = self.pursue(pose);
        let mut a = nearest_action(&self.sim, v, w);
        let steps = (self.cfg.collision_horizon / self.sim.episode.dt).ceil() as usize;
        if steps > 0 {
            let safe = self.sim.robot.radius + 0.05;
            rollout(&robot, &self.sim, self.sim.action(a), steps, &mut self.roll);
            if min_distance(&self.roll, &self.pts) < safe {
                // The nearest safe action to the desired command, else the one with most room.
                let (vm, wm) = (self.sim.robot.v_max, self.sim.robot.omega_max);
                let mut best: Option<(f64, usize)> = None;
                let mut roomiest = (f64::NEG_INFINITY, stop);
                for b in 0..self.sim.num_actions() {
                    let cmd = self.sim.action(b);
                    rollout(&robot, &self.sim, cmd, steps, &mut self.roll);
                    let d = min_distance(&self.roll, &self.pts);
                    if d > roomiest.0 {
                        roomiest = (d, b);
                    }
                    if d >= safe {
                        // Standing still never unblocks anything: it is the last resort.
                        let idle = if cmd.0 == 0.0 && cmd.1 == 0.0 {
                            1.0
                        } else {
                            0.0
                        };
                        let cost = ((cmd.0 - v) / vm).powi(2) + ((cmd.1 - w) / wm).powi(2) + idle;
                        if best.is_none_or(|x| cost < x.0) {
                            best = Some((cost, b));
                        }
                    }
                }
                a = best.map_or(roomiest.1, |x| x.1);
            }
        }
        self.t += self.sim.episode.dt;
        a
    }
}
