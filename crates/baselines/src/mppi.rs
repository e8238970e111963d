//! Model Predictive Path Integral control (Williams et al., ICRA 2016) as Nav2's
//! `nav2_mppi_controller` ships it, on the shared [`Policy`] trait.
//!
//! Each decision samples `batch_size` control sequences of `time_steps` points, Gaussian noise
//! (`vx_std`, `wz_std`) around the previous optimal sequence shifted by one control period
//! (the warm start), rolls each through the simulator's differential-drive model with its
//! acceleration and speed limits every `model_dt` seconds, scores it with Nav2's critics
//! (constraints, obstacles from the lidar, goal, prefer-forward, path align, path follow, path
//! angle; the goal-angle critic is left out because our goals have no orientation), adds the
//! control cost `gamma · u·ε/σ²`, and averages the sequences with softmax weights
//! `exp(−(S − S_min) / temperature)`. The first command of the result is executed as a
//! continuous (v, ω) through [`nav_sim::NavEnv::step_command`] (or, with `discrete`, the
//! nearest of the discrete actions). The global path is A* on the inflated static map, the
//! input every planner here has. Sampling draws from a ChaCha8 stream seeded by the scenario
//! seed at each reset, so an episode is a pure function of its seed.

use nav_grid::DistanceField;
use nav_sim::{Environment, Policy, SimConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::astar::{AstarConfig, PlanError};
use crate::config::MppiConfig;
use crate::navigate::{LidarField, global_plan, lidar_points, nearest_action};

/// The MPPI controller.
#[derive(Debug, Clone)]
pub struct Mppi {
    cfg: MppiConfig,
    sim: SimConfig,
    path: Vec<[f64; 2]>,
    path_idx: usize,
    goal: [f64; 2],
    error: Option<PlanError>,
    /// The optimal control sequence, (v, ω) per point.
    u: Vec<[f64; 2]>,
    rng: ChaCha8Rng,
    pts: Vec<[f64; 2]>,
    field: LidarField,
    /// Noise of every sample, `batch_size x time_steps`.
    eps: Vec<[f64; 2]>,
    /// Poses of every sample's rollout, `batch_size x time_steps`.
    traj: Vec<[f64; 3]>,
    costs: Vec<f64>,
    last: (f64, f64),
}

impl Mppi {
    /// An MPPI controller for robots as in `sim`.
    pub fn new(cfg: MppiConfig, sim: SimConfig) -> Self {
        Self {
            cfg,
            sim,
            path: Vec::new(),
            path_idx: 0,
            goal: [0.0; 2],
            error: None,
            u: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            pts: Vec::new(),
            field: LidarField::default(),
            eps: Vec::new(),
            traj: Vec::new(),
            costs: Vec::new(),
            last: (0.0, 0.0),
        }
    }

    /// Why the global plan failed, if it did (the robot then stops).
    pub fn last_error(&self) -> Option<&PlanError> {
        self.error.as_ref()
    }

    /// The current optimal control sequence, (v, ω) per `model_dt` (for inspection).
    pub fn sequence(&self) -> &[[f64; 2]] {
        &self.u
    }

    /// One MPPI optimisation from the current state: the command to execute.
    fn decide(&mut self, env: &dyn Environment) -> (f64, f64) {
        let Some(robot) = env.robot() else {
            return (0.0, 0.0);
        };
        if self.error.is_some() || self.path.len() < 2 {
            return (0.0, 0.0);
        }
        let c = self.cfg.clone();
        let (t_n, k_n, dt) = (c.time_steps, c.batch_size, c.model_dt);
        let r = self.sim.robot.clone();
        let (pose0, v0, w0) = (robot.pose, robot.v, robot.omega);
        let pos = [pose0[0], pose0[1]];
        let goal_dist = (pos[0] - self.goal[0]).hypot(pos[1] - self.goal[1]);
        // Progress along the path: the nearest point ahead of the last one.
        let horizon_pts = ((t_n as f64 * dt * r.v_max) / c.path_resolution).ceil() as usize;
        let window = horizon_pts + c.path_align_offset.max(c.path_follow_offset) + 40;
        let (idx, _) = nearest_on_path(
            &self.path,
            pos,
            self.path_idx,
            (self.path_idx + window).min(self.path.len()),
        );
        self.path_idx = idx;
        let path_end = (idx + window).min(self.path.len());
        // The lidar's obstacles as a distance field around the robot.
        lidar_points(env, &mut self.pts);
        let reach = t_n as f64 * dt * r.v_max + r.radius + c.inflation_radius + 0.5;
        let half_cell = c.grid_resolution * std::f64::consts::FRAC_1_SQRT_2;
        let far = reach;
        let field: &DistanceField = self.field.build(&self.pts, pos, reach, c.grid_resolution);
        let clearance = |p: [f64; 3]| {
            field
                .at_world(p[0], p[1])
                .map_or(far, |d| f64::from(d) - half_cell)
                - r.radius
        };
        // Share of the local path the lidar sees blocked (PathAlign steps aside when high).
        let occupied = (idx..path_end)
            .filter(|&i| clearance([self.path[i][0], self.path[i][1], 0.0]) < 0.0)
            .count();
        let occupancy = occupied as f64 / (path_end - idx).max(1) as f64;
        // Warm start: keep the sequence of the last decision (already shifted).
        if self.u.len() != t_n {
            self.u = vec![[v0, w0]; t_n];
        }
        // Sample and roll out.
        self.eps.resize(k_n * t_n, [0.0; 2]);
        self.traj.resize(k_n * t_n, [0.0; 3]);
        for i in 0..k_n * t_n {
            self.eps[i] = [
                c.vx_std * gaussian(&mut self.rng),
                c.wz_std * gaussian(&mut self.rng),
            ];
        }
        let mut furthest = idx;
        for k in 0..k_n {
            let (mut pose, mut v, mut w) = (pose0, v0, w0);
            for t in 0..t_n {
                let e = self.eps[k * t_n + t];
                let (vc, wc) = (
                    (self.u[t][0] + e[0]).clamp(0.0, r.v_max),
                    (self.u[t][1] + e[1]).clamp(-r.omega_max, r.omega_max),
                );
                v = (v + (vc - v).clamp(-r.accel_max * dt, r.accel_max * dt)).clamp(0.0, r.v_max);
                w = (w + (wc - w).clamp(-r.alpha_max * dt, r.alpha_max * dt))
                    .clamp(-r.omega_max, r.omega_max);
                pose = nav_sim::unicycle(pose, v, w, dt);
                self.traj[k * t_n + t] = pose;
            }
            let end = self.traj[k * t_n + t_n - 1];
            let (fi, _) = nearest_on_path(&self.path, [end[0], end[1]], idx, path_end);
            furthest = furthest.max(fi);
        }
        let reached = furthest - idx;
        let last_path = self.path.len() - 1;
        let follow_target = self.path[(furthest + c.path_follow_offset).min(last_path)];
        let angle_target = self.path[(furthest + c.path_angle_offset).min(last_path)];
        let angle_to = |p: [f64; 3], q: [f64; 2]| {
            nav_sim::world::wrap((q[1] - p[1]).atan2(q[0] - p[0]) - p[2]).abs()
        };
        let path_angle_on = goal_dist > c.path_angle_threshold
            && angle_to(pose0, angle_target) > c.max_angle_to_furthest;
        let align_on = goal_dist > c.path_align_threshold
            && occupancy <= c.max_path_occupancy_ratio
            && reached >= c.path_align_offset;
        // Score.
        self.costs.resize(k_n, 0.0);
        for k in 0..k_n {
            let poses = &self.traj[k * t_n..(k + 1) * t_n];
            let mut cost = 0.0;
            // Constraints: the sampled commands beyond the limits.
            let mut beyond = 0.0;
            for t in 0..t_n {
                let e = self.eps[k * t_n + t];
                let (vc, wc) = (self.u[t][0] + e[0], self.u[t][1] + e[1]);
                beyond +=
                    (vc - r.v_max).max(0.0) + (-vc).max(0.0) + (wc.abs() - r.omega_max).max(0.0);
            }
            cost += c.constraint_weight * beyond * dt;
            // Obstacles.
            let (mut critical, mut repulsive, mut collided) = (0.0, 0.0, false);
            for &p in poses {
                let cl = clearance(p);
                if cl < 0.0 {
                    collided = true;
                    break;
                }
                if cl < c.collision_margin {
                    critical += c.collision_margin - cl;
                }
                if goal_dist >= c.near_goal_distance && cl < c.inflation_radius {
                    repulsive += c.inflation_radius - cl;
                }
            }
            cost += if collided {
                c.collision_cost
            } else {
                c.critical_weight * critical + c.repulsion_weight * repulsive / t_n as f64
            };
            // Goal.
            if goal_dist < c.goal_threshold {
                let mean = poses
                    .iter()
                    .map(|p| (p[0] - self.goal[0]).hypot(p[1] - self.goal[1]))
                    .sum::<f64>()
                    / t_n as f64;
                cost += c.goal_weight * mean;
            }
            // Prefer forward (our robot cannot reverse: always 0, kept for completeness).
            if goal_dist > c.prefer_forward_threshold {
                let backwards: f64 = (0..t_n)
                    .map(|t| (-(self.u[t][0] + self.eps[k * t_n + t][0])).max(0.0))
                    .sum();
                cost += c.prefer_forward_weight * backwards * dt;
            }
            // Path align: mean distance of the trajectory to the path reached so far.
            if align_on {
                let (mut sum, mut n) = (0.0, 0);
                for p in poses.iter().step_by(c.path_align_step) {
                    sum += nearest_on_path(&self.path, [p[0], p[1]], idx, furthest + 1).1;
                    n += 1;
                }
                cost += c.path_align_weight * sum / f64::from(n.max(1));
            }
            // Path follow: where the trajectory ends against a point beyond the furthest.
            if goal_dist > c.path_follow_threshold {
                let end = poses[t_n - 1];
                cost += c.path_follow_weight
                    * (end[0] - follow_target[0]).hypot(end[1] - follow_target[1]);
            }
            // Path angle: turning towards the path when it lies well off the heading.
            if path_angle_on {
                let mean = poses
                    .iter()
                    .map(|&p| angle_to(p, angle_target))
                    .sum::<f64>()
                    / t_n as f64;
                cost += c.path_angle_weight * mean;
            }
            // Control cost of the noise against the previous sequence.
            let mut control = 0.0;
            for t in 0..t_n {
                let e = self.eps[k * t_n + t];
                control += self.u[t][0] * e[0] / (c.vx_std * c.vx_std).max(1e-12)
                    + self.u[t][1] * e[1] / (c.wz_std * c.wz_std).max(1e-12);
            }
            cost += c.gamma * control;
            self.costs[k] = cost;
        }
        // Softmax over the costs and the weighted mean of the sequences.
        let min = self.costs.iter().copied().fold(f64::INFINITY, f64::min);
        let mut weights: Vec<f64> = self
            .costs
            .iter()
            .map(|&s| (-(s - min) / c.temperature).exp())
            .collect();
        let total: f64 = weights.iter().sum();
        for w in &mut weights {
            *w /= total;
        }
        let mut next = vec![[0.0f64; 2]; t_n];
        for (k, &wk) in weights.iter().enumerate() {
            for (t, n) in next.iter_mut().enumerate() {
                let e = self.eps[k * t_n + t];
                n[0] += wk * (self.u[t][0] + e[0]);
                n[1] += wk * (self.u[t][1] + e[1]);
            }
        }
        for n in &mut next {
            n[0] = n[0].clamp(0.0, r.v_max);
            n[1] = n[1].clamp(-r.omega_max, r.omega_max);
        }
        let cmd = (next[0][0], next[0][1]);
        // Warm start of the next decision: shift by one control period.
        let shift = ((self.sim.episode.dt / dt).round() as usize).clamp(1, t_n);
        let tail = next[t_n - 1];
        next.rotate_left(shift);
        for n in next.iter_mut().skip(t_n - shift) {
            *n = tail;
        }
        self.u = next;
        cmd
    }
}

/// A standard normal draw (Box-Muller; 1 − u lies in (0, 1], so the logarithm is finite).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The point of `path` nearest to `p` among indices `from..to`, and its distance.
fn nearest_on_path(path: &[[f64; 2]], p: [f64; 2], from: usize, to: usize) -> (usize, f64) {
    let mut best = (from, f64::INFINITY);
    for (i, q) in path.iter().enumerate().take(to).skip(from) {
        let d = (q[0] - p[0]).hypot(q[1] - p[1]);
        if d < best.1 {
            best = (i, d);
        }
    }
    best
}

/// The global plan's polyline resampled every `step` metres (its vertices kept).
fn densify(poly: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for w in poly.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / step).ceil().max(1.0) as usize;
        for i in 0..n {
            let f = i as f64 / n as f64;
            out.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
        }
    }
    if let Some(&last) = poly.last() {
        out.push(last);
    }
    out
}

impl Policy for Mppi {
    fn name(&self) -> &str {
        "mppi"
    }

    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        let cfg = AstarConfig {
            diagonal: true,
            corner_cutting: false,
        };
        let margins = [self.cfg.inflation_margin, self.cfg.min_inflation_margin];
        let (_, goal, path) = global_plan(env, "mppi", self.sim.robot.radius, margins, cfg, true)?;
        self.goal = goal;
        self.path_idx = 0;
        (self.path, self.error) = match path {
            Ok(p) => (densify(&p, self.cfg.path_resolution), None),
            Err(e) => (Vec::new(), Some(e)),
        };
        self.u.clear();
        let seed = env.scenario().map_or(0, |s| s.seed);
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4D50_5049_0000_5EED);
        Ok(())
    }

    fn act(&mut self, env: &dyn Environment) -> usize {
        self.last = self.decide(env);
        nearest_action(&self.sim, self.last.0, self.last.1)
    }

    fn command(&mut self, env: &dyn Environment) -> Option<(f64, f64)> {
        if self.cfg.discrete {
            return None;
        }
        self.last = self.decide(env);
        Some(self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn densify_keeps_the_vertices_and_spacing() {
        let d = densify(&[[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]], 0.1);
        assert_eq!(d.first(), Some(&[0.0, 0.0]));
        assert_eq!(d.last(), Some(&[1.0, 0.5]));
        assert!(d.contains(&[1.0, 0.0]));
        for w in d.windows(2) {
            assert!((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) <= 0.1 + 1e-12);
        }
    }
}
