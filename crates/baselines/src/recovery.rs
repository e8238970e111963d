//! The recovery behaviours Nav2's default behaviour tree runs around its controller, for the
//! classic planners: a progress checker and, when it fails, the round robin of recoveries.
//!
//! Nav2's `navigate_to_pose_w_replanning_and_recovery.xml` (navigation2 @ 03e8466) retries
//! navigation 6 times (`RecoveryNode number_of_retries="6"`); each failure runs the next of
//! `RoundRobin`: clear both costmaps, `Spin spin_dist="1.57"`, `Wait wait_duration="5.0"`,
//! `BackUp backup_dist="0.30"`. Its controller fails when the progress checker does
//! (`nav2_bringup/params/nav2_params.yaml` @ 00d26e0: `SimpleProgressChecker`,
//! `required_movement_radius: 0.5`, `movement_time_allowance: 10.0`), and its spin turns at
//! `max_rotational_vel: 1.0`. The robot here cannot reverse (v ∈ [0, v_max], the learned
//! policy's limits too), so the round robin skips the back-up. Spinning and waiting command
//! pairs of the discrete action set ((0, ±ω) and (0, 0)), so every method stays within the
//! learned policy's actions. After the last retry the navigation is aborted, as Nav2 aborts
//! the goal: the robot stands still until the episode ends.
//!
//! The wrapped controller keeps running while a recovery drives (its costmap and clock stay
//! current, as Nav2's costmaps keep updating), and its command is discarded.

use nav_sim::{Environment, Policy};

/// `[baselines.recovery]`: Nav2's progress checker and recovery round robin.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecoveryConfig {
    /// Whether the classic planners run the recoveries at all.
    pub enabled: bool,
    /// Progress checker: the robot must move this far from where the check began, metres.
    pub progress_radius: f64,
    /// ... within this many seconds, or the controller has failed.
    pub progress_time: f64,
    /// The spin recovery's angle (radians) and rate (rad/s; capped at the robot's ω_max).
    pub spin_angle: f64,
    /// Spin rate, rad/s.
    pub spin_speed: f64,
    /// The wait recovery's duration, seconds.
    pub wait: f64,
    /// Recoveries before the navigation is aborted.
    pub retries: u32,
}

impl Default for RecoveryConfig {
    /// Nav2's values (see the module documentation).
    fn default() -> Self {
        Self {
            enabled: true,
            progress_radius: 0.5,
            progress_time: 10.0,
            spin_angle: 1.57,
            spin_speed: 1.0,
            wait: 5.0,
            retries: 6,
        }
    }
}

impl RecoveryConfig {
    /// No recoveries: the classic planners as every result before 2026-12-24 ran them (what
    /// a configuration without the section means).
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }
}

/// What the wrapper is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// The controller drives.
    Control,
    /// Spinning on the spot: radians still to turn.
    Spin(f64),
    /// Standing: seconds still to wait.
    Wait(f64),
    /// The navigation was aborted after the last retry.
    Aborted,
}

/// A classic controller with Nav2's progress checker and recoveries around it.
#[derive(Debug)]
pub struct Recovering<P> {
    inner: P,
    cfg: RecoveryConfig,
    mode: Mode,
    /// Where and when the progress check began.
    anchor: ([f64; 2], f64),
    last_heading: f64,
    recoveries: u32,
    pending: Option<usize>,
}

impl<P: Policy> Recovering<P> {
    /// Wraps `inner` (with `cfg.enabled = false` it only passes through).
    pub fn new(inner: P, cfg: RecoveryConfig) -> Self {
        Self {
            inner,
            cfg,
            mode: Mode::Control,
            anchor: ([0.0; 2], 0.0),
            last_heading: 0.0,
            recoveries: 0,
            pending: None,
        }
    }

    /// Recoveries run so far this episode.
    pub fn recoveries(&self) -> u32 {
        self.recoveries
    }

    /// The recovery command for this step, if a recovery drives.
    fn recovery_command(&mut self, env: &dyn Environment) -> Option<(f64, f64)> {
        let robot = env.robot()?;
        let (t, dt) = (env.time(), env.config().episode.dt);
        let pos = [robot.pose[0], robot.pose[1]];
        let turned = nav_sim::world::wrap(robot.pose[2] - self.last_heading).abs();
        self.last_heading = robot.pose[2];
        let w_max = self.cfg.spin_speed.min(env.config().robot.omega_max);
        let before = self.mode;
        self.mode = match self.mode {
            Mode::Spin(left) if left - turned > 1e-6 => Mode::Spin(left - turned),
            Mode::Wait(left) if left > dt * 0.5 => Mode::Wait(left - dt),
            Mode::Aborted => Mode::Aborted,
            _ => Mode::Control,
        };
        if before != Mode::Control && self.mode == Mode::Control {
            // The navigation restarts: so does the progress check.
            self.anchor = (pos, t);
        }
        if self.mode == Mode::Control {
            let moved = (pos[0] - self.anchor.0[0]).hypot(pos[1] - self.anchor.0[1]);
            if moved >= self.cfg.progress_radius {
                self.anchor = (pos, t);
            } else if t - self.anchor.1 >= self.cfg.progress_time - 1e-9 {
                self.mode = if self.recoveries >= self.cfg.retries {
                    Mode::Aborted
                } else {
                    let m = match self.recoveries % 3 {
                        0 => {
                            self.inner.clear_costmaps(env);
                            Mode::Control
                        }
                        1 => Mode::Spin(self.cfg.spin_angle),
                        _ => Mode::Wait(self.cfg.wait),
                    };
                    self.recoveries += 1;
                    m
                };
                self.anchor = (pos, t);
            }
        }
        match self.mode {
            Mode::Control => None,
            Mode::Spin(_) => Some((0.0, w_max)),
            Mode::Wait(_) | Mode::Aborted => Some((0.0, 0.0)),
        }
    }
}

impl<P: Policy> Policy for Recovering<P> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        self.inner.reset(env)?;
        self.mode = Mode::Control;
        self.recoveries = 0;
        self.pending = None;
        let robot = env.robot();
        let pose = robot.map_or([0.0; 3], |r| r.pose);
        self.anchor = ([pose[0], pose[1]], env.time());
        self.last_heading = pose[2];
        Ok(())
    }

    fn act(&mut self, env: &dyn Environment) -> usize {
        self.pending.take().unwrap_or_else(|| self.inner.act(env))
    }

    fn command(&mut self, env: &dyn Environment) -> Option<(f64, f64)> {
        if !self.cfg.enabled {
            return self.inner.command(env);
        }
        // The controller runs every step, so its own state (clock, costmap, warm start)
        // follows the episode.
        let inner = self.inner.command(env);
        self.pending = if inner.is_none() {
            Some(self.inner.act(env))
        } else {
            None
        };
        match self.recovery_command(env) {
            Some(c) => {
                self.pending = None;
                Some(c)
            }
            None => inner,
        }
    }

    fn clear_costmaps(&mut self, env: &dyn Environment) {
        self.inner.clear_costmaps(env);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nav2_defaults() {
        let c = RecoveryConfig::default();
        assert!(c.enabled && c.retries == 6);
        assert_eq!((c.progress_radius, c.progress_time), (0.5, 10.0));
        assert_eq!((c.spin_angle, c.wait), (1.57, 5.0));
        assert!(!RecoveryConfig::off().enabled);
    }
}
