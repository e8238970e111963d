//! The Dynamic Window Approach (Fox, Burgard & Thrun, 1997) over the discrete action set.
//!
//! Each decision rolls every action forward for `horizon` seconds from the robot's measured
//! velocities under the simulator's acceleration limits (so each candidate's trajectory stays
//! inside the dynamic window the limits allow), rejects trajectories that come closer than the
//! robot radius plus `safety_margin` to a lidar point, and scores the rest by
//! `heading · w_h + clearance · w_c + velocity · w_v`, each term normalised over the admissible
//! candidates as in the paper. Heading is the alignment, at the end of the trajectory, with a
//! target `waypoint_distance` metres ahead on a global A* path of the static map (DWA alone
//! falls into the local minima of shelf rows, which is why practice pairs it with a global
//! plan). Clearance is read from a Euclidean distance field of the lidar points computed once
//! per decision on a robot-centred grid, so scoring is a lookup per trajectory pose rather
//! than a loop over the points.

use nav_sim::{Environment, Policy, SimConfig};

use crate::astar::{AstarConfig, PlanError};
use crate::config::DwaConfig;
use crate::navigate::{
    LidarField, global_plan, lidar_points, lookahead_point, nearest_action, rollout,
};

/// The DWA baseline.
#[derive(Debug, Clone)]
pub struct Dwa {
    cfg: DwaConfig,
    sim: SimConfig,
    path: Vec<[f64; 2]>,
    seg: usize,
    goal: [f64; 2],
    error: Option<PlanError>,
    pts: Vec<[f64; 2]>,
    roll: Vec<[f64; 3]>,
    field: LidarField,
}

impl Dwa {
    /// A DWA controller for robots and actions as in `sim`.
    pub fn new(cfg: DwaConfig, sim: SimConfig) -> Self {
        Self {
            cfg,
            sim,
            path: Vec::new(),
            seg: 0,
            goal: [0.0; 2],
            error: None,
            pts: Vec::new(),
            roll: Vec::new(),
            field: LidarField::default(),
        }
    }

    /// Why the global plan failed, if it did (the robot then stops).
    pub fn last_error(&self) -> Option<&PlanError> {
        self.error.as_ref()
    }
}

impl Policy for Dwa {
    fn name(&self) -> &str {
        "dwa"
    }

    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        let cfg = AstarConfig {
            diagonal: true,
            corner_cutting: false,
        };
        let margins = [self.cfg.inflation_margin, self.cfg.min_inflation_margin];
        let (_, goal, path) = global_plan(env, "dwa", self.sim.robot.radius, margins, cfg, true)?;
        self.seg = 0;
        self.goal = goal;
        (self.path, self.error) = match path {
            Ok(p) => (p, None),
            Err(e) => (Vec::new(), Some(e)),
        };
        Ok(())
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
        let (target, seg) = lookahead_point(&self.path, pos, self.seg, self.cfg.waypoint_distance);
        self.seg = seg;
        let steps = ((self.cfg.horizon / self.sim.episode.dt).round() as usize).max(1);
        let radius = self.sim.robot.radius;
        let cap = self.cfg.clearance_cap;
        let half_cell = self.cfg.grid_resolution * std::f64::consts::FRAC_1_SQRT_2;
        let reach = self.cfg.horizon * self.sim.robot.v_max + radius + cap;
        let field = self
            .field
            .build(&self.pts, pos, reach, self.cfg.grid_resolution);
        // (action, heading, clearance, velocity) of the admissible candidates.
        let mut cand: Vec<(usize, f64, f64, f64)> = Vec::with_capacity(self.sim.num_actions());
        let mut roomiest = (f64::NEG_INFINITY, stop);
        // Goal capture: a safe trajectory that passes through the goal region wins, the one
        // that gets there first (the heading term alone circles a goal it cannot point at).
        let capture = 0.7 * self.sim.episode.goal_radius;
        let mut reach: Option<(usize, usize)> = None;
        for a in 0..self.sim.num_actions() {
            let cmd = self.sim.action(a);
            rollout(&robot, &self.sim, cmd, steps, &mut self.roll);
            let mut clear = f64::INFINITY;
            for p in &self.roll {
                // Cell-centre distances can overstate by up to half a cell diagonal.
                let d = field
                    .at_world(p[0], p[1])
                    .map_or(cap + radius, |d| f64::from(d) - half_cell);
                clear = clear.min(d);
            }
            let room = clear - radius;
            if room > roomiest.0 {
                roomiest = (room, a);
            }
            if room < self.cfg.safety_margin {
                continue;
            }
            let first_in_goal = self
                .roll
                .iter()
                .position(|p| (p[0] - self.goal[0]).hypot(p[1] - self.goal[1]) < capture);
            if let Some(k) = first_in_goal
                && reach.is_none_or(|r| k < r.1)
            {
                reach = Some((a, k));
            }
            let end = self.roll[self.roll.len() - 1];
            let bearing = (target[1] - end[1]).atan2(target[0] - end[0]);
            let err = nav_sim::world::wrap(bearing - end[2]).abs();
            let heading = 1.0 - err / std::f64::consts::PI;
            cand.push((
                a,
                heading,
                room.min(cap) / cap,
                cmd.0 / self.sim.robot.v_max,
            ));
        }
        if let Some((a, _)) = reach {
            return a;
        }
        if cand.is_empty() {
            return roomiest.1;
        }
        let sum =
            |f: fn(&(usize, f64, f64, f64)) -> f64| cand.iter().map(f).sum::<f64>().max(1e-12);
        let (sh, sc, sv) = (sum(|c| c.1), sum(|c| c.2), sum(|c| c.3));
        let mut best = (f64::NEG_INFINITY, stop);
        for c in &cand {
            let score = self.cfg.heading_weight * c.1 / sh
                + self.cfg.clearance_weight * c.2 / sc
                + self.cfg.velocity_weight * c.3 / sv;
            if score > best.0 {
                best = (score, c.0);
            }
        }
        best.1
    }
}
