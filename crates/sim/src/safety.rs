//! A safety filter between a policy and the robot (`[sim.shield]`): every candidate command
//! is rolled forward for `horizon` seconds with the simulator's acceleration limits and
//! checked against the current lidar end points; the policy's most preferred command whose
//! rollout keeps `radius + margin` from every point is executed, or, when none does, the one
//! with the most room. A policy that emits continuous commands (the soft actor-critic) goes
//! through the same check ([`Shield::choose_command`]): its command when clear, else the clear
//! discrete action nearest to it.
//!
//! A progress check (`stuck_time`, `stuck_distance`) adds the recovery a navigation stack
//! runs when its controller makes no headway (Nav2's progress checker): when the robot has
//! moved less than `stuck_distance` over the last `stuck_time` seconds, a clear command that
//! drives (v > 0) is preferred to any that does not, and turning on the spot to standing, each
//! group still in the policy's order. The policy keeps choosing; the filter only stops it from
//! idling in a deadlock (a blocked favourite with "stop" next, or a stop it prefers itself).
//!
//! This is the check the A* navigator has always made on its pure-pursuit command
//! (`baselines.astar.collision_horizon`), here for the learned policies, which rank the actions
//! by their Q-values. It reads only the lidar and the robot's own state, so it gives the
//! learned planner no input the A* baseline lacks. The rollout and distance helpers are the
//! ones the baselines use.

pub use crate::config::ShieldConfig;
use crate::config::SimConfig;
use crate::env::Environment;
use crate::world::{RobotState, unicycle};

/// Lidar end points (beams that hit something) of the environment's last scan, world frame.
pub fn lidar_points(env: &dyn Environment, out: &mut Vec<[f64; 2]>) {
    out.clear();
    let Some(robot) = env.robot() else { return };
    let [x, y, th] = robot.pose;
    let scan = env.scan();
    for i in 0..scan.ranges.len() {
        if scan.is_hit(i) {
            let a = th + f64::from(scan.geometry.angle(i));
            let r = f64::from(scan.ranges[i]);
            out.push([x + r * a.cos(), y + r * a.sin()]);
        }
    }
}

/// Rolls the command (v, ω) forward from the robot's state for `steps` control periods with
/// the acceleration limits the simulator applies, pushing each pose into `out`.
pub fn rollout(
    robot: &RobotState,
    cfg: &SimConfig,
    cmd: (f64, f64),
    steps: usize,
    out: &mut Vec<[f64; 3]>,
) {
    out.clear();
    let r = &cfg.robot;
    let dt = cfg.episode.dt;
    let (mut pose, mut v, mut w) = (robot.pose, robot.v, robot.omega);
    for _ in 0..steps {
        v += (cmd.0 - v).clamp(-r.accel_max * dt, r.accel_max * dt);
        w += (cmd.1 - w).clamp(-r.alpha_max * dt, r.alpha_max * dt);
        pose = unicycle(pose, v, w, dt);
        out.push(pose);
    }
}

/// Smallest distance from the poses to the points, metres (infinity without points).
pub fn min_distance(poses: &[[f64; 3]], points: &[[f64; 2]]) -> f64 {
    let mut best = f64::INFINITY;
    for p in poses {
        for q in points {
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
            if d2 < best {
                best = d2;
            }
        }
    }
    best.sqrt()
}

/// The filter with its scratch buffers (no allocation once warmed up).
#[derive(Debug, Clone, Default)]
pub struct Shield {
    cfg: ShieldConfig,
    points: Vec<[f64; 2]>,
    near: Vec<[f64; 2]>,
    /// Near points the static map does not explain (with `mover_speed` or `mover_margin`).
    movers: Vec<[f64; 2]>,
    roll: Vec<[f64; 3]>,
    order: Vec<usize>,
    /// Nearness of each discrete action to a continuous command ([`Shield::choose_command`]).
    scores: Vec<f32>,
    /// (episode time s, x m, y m) of the robot at recent decisions, oldest first.
    trail: std::collections::VecDeque<[f64; 3]>,
    /// Decisions taken in recovery since the last reset.
    recoveries: u64,
}

impl Shield {
    /// A filter with the given settings.
    pub fn new(cfg: ShieldConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// The settings.
    pub fn config(&self) -> &ShieldConfig {
        &self.cfg
    }

    /// Decisions the progress check switched to recovery since the filter was made.
    pub fn recoveries(&self) -> u64 {
        self.recoveries
    }

    /// Collects the lidar points a rollout of the horizon can reach (static ones in `near`,
    /// with `mover_speed` or `mover_margin` the ones the static map does not explain in
    /// `movers`); returns the
    /// rollout's steps and the clearance it must keep, metres.
    fn gather(
        &mut self,
        env: &dyn Environment,
        robot: &RobotState,
        layout: &crate::geometry::Layout,
    ) -> (usize, f64) {
        let sim = env.config();
        let steps = (self.cfg.horizon / sim.episode.dt).ceil() as usize;
        lidar_points(env, &mut self.points);
        // Only points the rollout can reach matter: within the horizon's travel and the
        // clearance of the robot's position.
        let safe = sim.robot.radius + self.cfg.margin;
        let speed = self.cfg.mover_speed;
        let extra = self.cfg.mover_margin;
        let reach = (sim.robot.v_max + speed) * self.cfg.horizon + safe + extra + 0.1;
        let [x, y, _] = robot.pose;
        self.near.clear();
        self.movers.clear();
        for q in &self.points {
            if (q[0] - x).powi(2) + (q[1] - y).powi(2) > reach * reach {
                continue;
            }
            // A hit more than 0.1 m from every static rectangle is a mover.
            if (speed > 0.0 || extra > 0.0) && layout.distance(*q, 0.2) > 0.1 {
                self.movers.push(*q);
            } else {
                self.near.push(*q);
            }
        }
        (steps, safe)
    }

    /// The least room, metres, that the rollout of `cmd` leaves to the gathered points.
    fn clearance(
        &mut self,
        robot: &RobotState,
        sim: &SimConfig,
        cmd: (f64, f64),
        steps: usize,
    ) -> f64 {
        let (speed, extra) = (self.cfg.mover_speed, self.cfg.mover_margin);
        rollout(robot, sim, cmd, steps, &mut self.roll);
        let mut d = min_distance(&self.roll, &self.near);
        if !self.movers.is_empty() {
            // Room left against movers that close in at `speed`, with `extra` more kept from
            // them: d - speed · t - extra.
            let dt = sim.episode.dt;
            for (k, p) in self.roll.iter().enumerate() {
                let grow = speed * dt * (k + 1) as f64 + extra;
                let dm = min_distance(std::slice::from_ref(p), &self.movers) - grow;
                d = d.min(dm);
            }
        }
        d
    }

    /// The filter's verdict on every action of the set at the environment's current state:
    /// bit `a` is set when the rollout of action `a` comes nearer than `radius + margin` to a
    /// lidar point (the actions [`Shield::choose`] would pass over). 0 with the filter off,
    /// before a reset, or for actions beyond the 64th. The progress check plays no part and
    /// its trail is left as it was.
    pub fn unsafe_actions(&mut self, env: &dyn Environment) -> u64 {
        let (Some(robot), Some(scenario)) = (env.robot(), env.scenario()) else {
            return 0;
        };
        if !self.cfg.enabled() {
            return 0;
        }
        let (steps, safe) = self.gather(env, &robot, &scenario.layout);
        let sim = env.config();
        let mut mask = 0u64;
        for a in 0..sim.num_actions().min(64) {
            if self.clearance(&robot, sim, sim.action(a), steps) < safe {
                mask |= 1 << a;
            }
        }
        mask
    }

    /// Updates the trail and says whether the robot has moved less than `stuck_distance` over
    /// the last `stuck_time` seconds. A decision at episode time 0 starts a new trail.
    fn stuck(&mut self, env: &dyn Environment, robot: &RobotState) -> bool {
        if self.cfg.stuck_time <= 0.0 {
            return false;
        }
        let t = env.time();
        let [x, y, _] = robot.pose;
        if t <= 0.0 || self.trail.back().is_some_and(|b| b[0] > t) {
            self.trail.clear();
        }
        self.trail.push_back([t, x, y]);
        // Keep the newest entry at least `stuck_time` old as the reference.
        while self.trail.len() > 1 && t - self.trail[1][0] >= self.cfg.stuck_time - 1e-9 {
            self.trail.pop_front();
        }
        let old = self.trail[0];
        t - old[0] >= self.cfg.stuck_time - 1e-9
            && (old[1] - x).hypot(old[2] - y) < self.cfg.stuck_distance
    }

    /// The action to execute given the policy's action `scores` (higher is preferred; NaN
    /// last): the best-scored action whose rollout is clear, else the roomiest. With the filter
    /// off, or before a reset, the best-scored action.
    pub fn choose(&mut self, env: &dyn Environment, scores: &[f32]) -> usize {
        // Without a continuous command every candidate is a discrete action.
        self.choose_after(env, scores, None).unwrap_or(0)
    }

    /// The command to execute for a policy that emits continuous commands (v m/s, ω rad/s):
    /// `cmd` itself when its rollout is clear (and, while the progress check says the robot
    /// is stuck, it drives), else the discrete action of `sim.actions` nearest to `cmd` (in
    /// units of v_max and ω_max) among the clear ones, chosen as [`Shield::choose`] chooses
    /// with nearness as the score. With the filter off, or before a reset, `cmd`.
    pub fn choose_command(&mut self, env: &dyn Environment, cmd: (f64, f64)) -> (f64, f64) {
        if !self.cfg.enabled() || env.robot().is_none() || env.scenario().is_none() {
            return cmd;
        }
        let sim = env.config();
        let (vm, wm) = (sim.robot.v_max.max(1e-9), sim.robot.omega_max.max(1e-9));
        let mut scores = std::mem::take(&mut self.scores);
        scores.clear();
        scores.extend((0..sim.num_actions()).map(|a| {
            let (v, w) = sim.action(a);
            -(((v - cmd.0) / vm).powi(2) + ((w - cmd.1) / wm).powi(2)) as f32
        }));
        let a = self.choose_after(env, &scores, Some(cmd));
        self.scores = scores;
        match a {
            None => cmd,
            Some(a) => sim.action(a),
        }
    }

    /// [`Shield::choose`] with an optional continuous command `cmd` ranked before every
    /// discrete action (within its group while stuck): the chosen action, or None for `cmd`.
    fn choose_after(
        &mut self,
        env: &dyn Environment,
        scores: &[f32],
        cmd: Option<(f64, f64)>,
    ) -> Option<usize> {
        /// The order's stand-in for the continuous command.
        const CMD: usize = usize::MAX;
        self.order.clear();
        self.order.extend(0..scores.len());
        self.order.sort_by(|&a, &b| {
            let (x, y) = (scores[a], scores[b]);
            // Descending, NaN last, ties to the lower index (as argmax).
            match (x.is_nan(), y.is_nan()) {
                (true, true) => a.cmp(&b),
                (true, false) => std::cmp::Ordering::Greater,
                (false, true) => std::cmp::Ordering::Less,
                _ => y.total_cmp(&x).then(a.cmp(&b)),
            }
        });
        if cmd.is_some() {
            self.order.insert(0, CMD);
        }
        let pick = |a: usize| (a != CMD).then_some(a);
        let first = self.order.first().copied().unwrap_or(0);
        let (Some(robot), Some(scenario)) = (env.robot(), env.scenario()) else {
            return pick(first);
        };
        if !self.cfg.enabled() {
            return pick(first);
        }
        let (steps, safe) = self.gather(env, &robot, &scenario.layout);
        let sim = env.config();
        let command = |a: usize| match cmd {
            Some(c) if a == CMD => c,
            _ => sim.action(a),
        };
        if self.stuck(env, &robot) {
            self.recoveries += 1;
            // Drive first, then turn on the spot, then stand (stable: Q order within a group).
            let group = |a: usize| {
                let (v, w) = command(a);
                if v > 0.0 {
                    0
                } else if w != 0.0 {
                    1
                } else {
                    2
                }
            };
            self.order.sort_by_key(|&a| group(a));
        }
        let mut roomiest = (f64::NEG_INFINITY, first);
        for i in 0..self.order.len() {
            let a = self.order[i];
            let d = self.clearance(&robot, sim, command(a), steps);
            if d >= safe {
                return pick(a);
            }
            if d > roomiest.0 {
                roomiest = (d, a);
            }
        }
        pick(roomiest.1)
    }
}
