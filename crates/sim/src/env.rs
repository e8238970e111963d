//! The Gymnasium-style environment: `reset(seed)` and `step(action)`, with `terminated`
//! (success, collision) kept apart from `truncated` (timeout) all the way to the caller, the
//! reward terms reported separately, and the observation as the CNN sees it.

use nav_grid::{LocalMapConfig, Scan, ScanGeometry};

use crate::config::{RewardMode, SimConfig};
use crate::error::{Result, SimError};
use crate::guidance::{GeodesicField, ProgressMeasure};
use crate::observe::Observer;
use crate::scenario::{Scenario, ScenarioSpec};
use crate::world::{RobotState, World};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Event {
    /// The goal is nearer than the goal radius (terminated).
    Success,
    /// d_obs ≤ d_min or rapier reported a contact (terminated).
    Collision,
    /// The time limit was reached (truncated: the state is not terminal).
    Timeout,
}

/// The reward of one step, term by term, each measured whatever `sim.reward.mode`: the
/// composite reward is their weighted sum; the plain one pays `dist`, the success bonus and
/// the collision penalty only.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RewardTerms {
    /// R_dist = d_{t−1} − d_t, metres.
    pub dist: f64,
    /// R_col (eq. 5).
    pub col: f64,
    /// R_smooth = −η |ω_t − ω_{t−1}|.
    pub smooth: f64,
    /// Terminal success bonus (the collision penalty is in `col`).
    pub terminal: f64,
    /// Minus the per-step time cost (`sim.reward.time_cost`; 0 in the paper's reward).
    pub time: f64,
}

/// What a step reports besides the reward.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Info {
    /// The end of the episode, if it ended.
    pub event: Option<Event>,
    /// Clearance to the nearest obstacle, metres (capped at 5 m).
    pub d_obs: f64,
    /// Distance to the goal, metres.
    pub goal_dist: f64,
    /// The point the observation's goal inputs show: the goal, or the guidance waypoint.
    pub target: [f64; 2],
    /// Reward terms.
    pub terms: RewardTerms,
    /// Robot pose x, y (metres), heading (radians).
    pub pose: [f64; 3],
    /// Measured linear velocity, m/s.
    pub v: f64,
    /// Measured angular velocity, rad/s.
    pub omega: f64,
    /// Commanded (v, ω) of this step.
    pub command: (f64, f64),
    /// Simulated time, seconds.
    pub t: f64,
    /// On a collision: the contact and whether the robot was at fault (parry2d's contact
    /// query on the nearest obstacle; [`crate::contact`]).
    pub contact: Option<crate::contact::CollisionContact>,
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Step {
    /// The reward.
    pub reward: f64,
    /// True on success or collision: a terminal state, no bootstrapping.
    pub terminated: bool,
    /// True on timeout: the episode was cut, the state is not terminal.
    pub truncated: bool,
    /// Details.
    pub info: Info,
}

pub use crate::observe::AUX_LEN;

/// How each low-dimensional state value changes when the scene is mirrored across the robot's
/// heading (y to −y): the bearing's sine and the commanded ω change sign, the rest stay.
pub const AUX_MIRROR_SIGN: [f32; AUX_LEN] = [1.0, 1.0, -1.0, 1.0, -1.0];

/// The environment interface the agents and baselines use, and all that a [`crate::Policy`]
/// sees: the observation, the static scenario, the lidar and the robot's own odometry, never
/// the moving obstacles' positions (the fairness rule of DESIGN.md, enforced by the type).
pub trait Environment {
    /// Starts episode `seed` and returns its first observation.
    fn reset(&mut self, seed: u64) -> Result<()>;
    /// Applies discrete action `action` for one control period.
    fn step(&mut self, action: usize) -> Step;
    /// The local map of the current observation (C x S x S).
    fn obs_map(&self) -> &[f32];
    /// The low-dimensional state of the current observation ([`AUX_LEN`] values).
    fn obs_aux(&self) -> &[f32];
    /// Number of discrete actions.
    fn num_actions(&self) -> usize;
    /// The current scenario's static part (layout, start, goal, the family's settings): what a
    /// planner may plan on. `None` before the first reset.
    fn scenario(&self) -> Option<&Scenario>;
    /// The robot's own state (pose, measured v and ω): its odometry. `None` before the first
    /// reset.
    fn robot(&self) -> Option<RobotState>;
    /// The last lidar scan (robot frame).
    fn scan(&self) -> &Scan;
    /// The simulator configuration (actions, control period, robot limits, shield).
    fn config(&self) -> &SimConfig;
    /// Simulated time since the episode's start, seconds.
    fn time(&self) -> f64;
}

/// The navigation environment of one scenario family.
pub struct NavEnv {
    cfg: SimConfig,
    spec: ScenarioSpec,
    /// The observation pipeline (local map, state, guidance field).
    observer: Observer,
    scan: Scan,
    world: Option<World>,
    scenario: Option<Scenario>,
    /// Generated scenarios by seed (generation runs a Dijkstra over the 0.1 m planning grid,
    /// milliseconds; training revisits the same 350 layouts). Bounded to 1,024 entries.
    cache: std::collections::HashMap<u64, Scenario>,
    /// Progress potential at the previous step (Euclidean or geodesic goal distance).
    prev_goal_dist: f64,
    prev_omega_cmd: f64,
    /// Clearance d_obs before the current step, metres (the approach penalty's reference).
    prev_d_obs: f64,
    t: f64,
    done: bool,
    observe_ms: f64,
}

impl std::fmt::Debug for NavEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NavEnv")
            .field("family", &self.spec.family)
            .field("t", &self.t)
            .finish()
    }
}

impl NavEnv {
    /// Advances one control period under the continuous command (v, ω) (m/s, rad/s), clamped
    /// to the robot's limits; [`Environment::step`] is this with the action's pair, so a
    /// controller that emits continuous commands (MPPI) and one that picks actions meet the
    /// same dynamics, reward and events.
    ///
    /// # Panics
    /// After the episode ended (call `reset`), or on a non-finite command.
    pub fn step_command(&mut self, v: f64, w: f64) -> Step {
        assert!(
            !self.done,
            "step() after the episode ended: call reset() first"
        );
        assert!(
            v.is_finite() && w.is_finite(),
            "non-finite command ({v}, {w})"
        );
        let rc = &self.cfg.robot;
        let (v_cmd, w_cmd) = (v.clamp(0.0, rc.v_max), w.clamp(-rc.omega_max, rc.omega_max));
        let dt = self.cfg.episode.dt;
        let contact = self
            .world
            .as_mut()
            .map(|w| w.step(v_cmd, w_cmd, dt))
            .unwrap_or(false);
        self.t += dt;
        let world = self.world.as_ref().expect("reset() before step()");
        let d_obs = world.clearance();
        let goal_dist = self.goal_dist();
        let progress = self.progress_dist();
        let r = &self.cfg.reward;
        let collision = contact || d_obs <= r.d_min;
        let sc = self.scenario.as_ref();
        let goal_radius = sc
            .and_then(|s| s.goal_radius)
            .unwrap_or(self.cfg.episode.goal_radius);
        let time_limit = sc
            .and_then(|s| s.timeout)
            .unwrap_or(self.cfg.episode.timeout);
        let success = !collision && goal_dist < goal_radius;
        let timeout = !collision && !success && self.t >= time_limit - 1e-9;
        let event = if collision {
            Some(Event::Collision)
        } else if success {
            Some(Event::Success)
        } else if timeout {
            Some(Event::Timeout)
        } else {
            None
        };
        let mut terms = RewardTerms {
            dist: self.prev_goal_dist - progress,
            time: -r.time_cost,
            ..Default::default()
        };
        // Every term is measured whatever the mode (so any run's return can be recomputed under
        // another reward, as Figure 2 does); the mode decides which of them are paid.
        terms.col = if collision {
            -r.collision_penalty
        } else if d_obs <= r.d_safe {
            -r.mu / d_obs
        } else {
            0.0
        };
        if r.approach > 0.0 && !collision && d_obs <= r.approach_distance {
            terms.col -= r.approach * ((self.prev_d_obs - d_obs) / dt).max(0.0);
        }
        terms.smooth = -r.eta * (w_cmd - self.prev_omega_cmd).abs();
        terms.terminal = if success { r.success_bonus } else { 0.0 };
        let reward = match r.mode {
            RewardMode::Composite => {
                r.lambda_dist * terms.dist
                    + r.lambda_col * terms.col
                    + r.lambda_smooth * terms.smooth
                    + terms.terminal
                    + terms.time
            }
            RewardMode::Plain => {
                // The success bonus or the collision penalty, nothing in between.
                let end = if success {
                    r.success_bonus
                } else if collision {
                    -r.collision_penalty
                } else {
                    0.0
                };
                r.lambda_dist * terms.dist + end + terms.time
            }
        };
        let info = Info {
            event,
            d_obs,
            goal_dist,
            target: self.observer.target(),
            terms,
            pose: world.robot.pose,
            v: world.robot.v,
            omega: world.robot.omega,
            command: (v_cmd, w_cmd),
            t: self.t,
            contact: if collision {
                world.collision_contact()
            } else {
                None
            },
        };
        self.prev_goal_dist = progress;
        self.prev_omega_cmd = w_cmd;
        self.prev_d_obs = d_obs;
        self.done = event.is_some();
        self.observe();
        Step {
            reward,
            terminated: collision || success,
            truncated: timeout,
            info,
        }
    }

    /// An environment for `spec` with the given simulator, lidar and local-map settings.
    pub fn new(
        cfg: SimConfig,
        spec: ScenarioSpec,
        lidar: ScanGeometry,
        local_map: LocalMapConfig,
    ) -> Result<Self> {
        cfg.validate("sim")?;
        spec.validate()?;
        let observer = Observer::new(&cfg, local_map)?;
        Ok(Self {
            cfg,
            spec,
            observer,
            scan: lidar.empty_scan(),
            world: None,
            scenario: None,
            cache: std::collections::HashMap::new(),
            prev_goal_dist: 0.0,
            prev_omega_cmd: 0.0,
            prev_d_obs: 0.0,
            t: 0.0,
            done: true,
            observe_ms: 0.0,
        })
    }

    /// The simulator settings.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    /// The current scenario (after a reset).
    pub fn scenario(&self) -> Option<&Scenario> {
        self.scenario.as_ref()
    }
    /// The current world (after a reset).
    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }
    /// The current world, mutably (benchmarks and tools; stepping it directly bypasses the
    /// episode bookkeeping).
    pub fn world_mut(&mut self) -> Option<&mut World> {
        self.world.as_mut()
    }
    /// The last lidar scan (robot frame).
    pub fn scan(&self) -> &Scan {
        &self.scan
    }
    /// Wall time of the last observation (lidar scan and local map), milliseconds: the part of
    /// a decision's latency spent before the policy runs.
    pub fn last_observe_ms(&self) -> f64 {
        self.observe_ms
    }
    /// Time since the episode's reset, seconds.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// [`Environment::step`] without its panics: an action out of range, or a step before the
    /// first reset or after the episode ended, is a [`SimError::Step`].
    pub fn try_step(&mut self, action: usize) -> Result<Step> {
        if action >= self.cfg.num_actions() {
            return Err(SimError::Step(format!(
                "action {action} out of 0..{}",
                self.cfg.num_actions()
            )));
        }
        let (v, w) = self.cfg.action(action);
        self.try_step_command(v, w)
    }

    /// [`NavEnv::step_command`] without its panics: a non-finite command, or a step before
    /// the first reset or after the episode ended, is a [`SimError::Step`].
    pub fn try_step_command(&mut self, v: f64, w: f64) -> Result<Step> {
        if self.done || self.world.is_none() {
            return Err(SimError::Step(
                "before reset, or after the episode ended: call reset() first".into(),
            ));
        }
        if !(v.is_finite() && w.is_finite()) {
            return Err(SimError::Step(format!("non-finite command ({v}, {w})")));
        }
        Ok(self.step_command(v, w))
    }

    /// Whether the episode has ended (or not started): `step` needs a `reset` first.
    pub fn is_done(&self) -> bool {
        self.done
    }

    fn goal_dist(&self) -> f64 {
        let (w, s) = (self.world.as_ref(), self.scenario.as_ref());
        match (w, s) {
            (Some(w), Some(s)) => ((s.goal[0] - w.robot.pose[0]).powi(2)
                + (s.goal[1] - w.robot.pose[1]).powi(2))
            .sqrt(),
            _ => 0.0,
        }
    }

    /// The geodesic field of the current episode, if the guidance computes one.
    pub fn field(&self) -> Option<&GeodesicField> {
        self.observer.field()
    }

    /// The progress potential R_dist differences: the Euclidean goal distance, or the
    /// geodesic field's value at the robot (`sim.guidance.progress`), metres.
    fn progress_dist(&self) -> f64 {
        match (
            self.cfg.guidance.progress,
            self.observer.field(),
            &self.world,
        ) {
            (ProgressMeasure::Geodesic, Some(f), Some(w)) => {
                f.value([w.robot.pose[0], w.robot.pose[1]])
            }
            _ => self.goal_dist(),
        }
    }

    fn observe(&mut self) {
        let t0 = std::time::Instant::now();
        let (Some(world), Some(sc)) = (self.world.as_mut(), self.scenario.as_ref()) else {
            return;
        };
        world.scan(&mut self.scan, self.cfg.lidar_noise);
        self.observer.observe(
            &self.scan,
            world.robot.pose,
            world.robot.v,
            self.prev_omega_cmd,
            sc.goal,
        );
        self.observe_ms = t0.elapsed().as_secs_f64() * 1e3;
    }
}

impl NavEnv {
    /// Sets the family's number of pedestrians for the episodes started from now on (a
    /// training's crowd curriculum, `train.crowd_training`); the cached layouts are dropped
    /// when it changes, since a scenario holds its people. At most 500, as a scenario file.
    pub fn set_pedestrians(&mut self, n: usize) -> Result<()> {
        if n > 500 {
            return Err(crate::error::cfg_err(
                "obstacles.pedestrians",
                format!("{n}: at most 500 pedestrians"),
            ));
        }
        if n != self.spec.obstacles.pedestrians {
            self.spec.obstacles.pedestrians = n;
            self.cache.clear();
        }
        Ok(())
    }

    /// Starts an episode on a scenario built by the caller (a hand-made layout, a task the
    /// generator would reject), with moving obstacles placed from `seed`.
    pub fn reset_scenario(&mut self, sc: Scenario, seed: u64) -> Result<()> {
        self.start(sc, seed)
    }

    /// Starts an episode on layout `seed` of the family with task variant `task`: the same
    /// static layout as `reset(seed)`, but a start, goal and obstacle placement drawn from
    /// `task` ([`Scenario::generate_task`]). `None` is `reset(seed)`.
    pub fn reset_task(&mut self, seed: u64, task: Option<u64>) -> Result<()> {
        match task {
            None => self.reset(seed),
            Some(t) => {
                let sc = Scenario::generate_task(&self.spec, seed, Some(t), self.cfg.robot.radius)?;
                self.start(sc, task_world_seed(seed, t))
            }
        }
    }

    fn start(&mut self, sc: Scenario, seed: u64) -> Result<()> {
        let mut world = World::new(&sc, &self.cfg.robot, seed)?;
        world.set_mover_mode(self.cfg.episode.movers);
        self.world = Some(world);
        // The field is this episode's global plan: its time counts in the first decision's
        // latency, as a planner's global plan would.
        let t0 = std::time::Instant::now();
        self.observer.start(&sc.layout, sc.goal);
        let plan_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.scenario = Some(sc);
        self.prev_omega_cmd = 0.0;
        self.prev_d_obs = self.world.as_ref().map_or(0.0, |w| w.clearance());
        self.t = 0.0;
        self.done = false;
        self.prev_goal_dist = self.progress_dist();
        self.observe();
        self.observe_ms += plan_ms;
        Ok(())
    }
}

/// The obstacle seed of task variant `task` of layout `seed` (a fixed mix, so variants do not
/// share their movers with the layout's own episode).
fn task_world_seed(seed: u64, task: u64) -> u64 {
    seed ^ task.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

impl Environment for NavEnv {
    fn reset(&mut self, seed: u64) -> Result<()> {
        let sc = match self.cache.get(&seed) {
            Some(sc) => sc.clone(),
            None => {
                let sc = Scenario::generate(&self.spec, seed, self.cfg.robot.radius)?;
                if self.cache.len() >= 1024 {
                    self.cache.clear();
                }
                self.cache.insert(seed, sc.clone());
                sc
            }
        };
        self.start(sc, seed)
    }

    fn step(&mut self, action: usize) -> Step {
        assert!(
            action < self.cfg.num_actions(),
            "action {action} out of {}",
            self.cfg.num_actions()
        );
        let (v, w) = self.cfg.action(action);
        self.step_command(v, w)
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
        NavEnv::scenario(self)
    }

    fn robot(&self) -> Option<RobotState> {
        NavEnv::world(self).map(|w| w.robot)
    }

    fn scan(&self) -> &Scan {
        NavEnv::scan(self)
    }

    fn config(&self) -> &SimConfig {
        NavEnv::config(self)
    }

    fn time(&self) -> f64 {
        NavEnv::time(self)
    }
}

/// Many environments stepped together; with more than `parallel_min` of them the steps run on
/// the rayon pool. Each environment owns its seed and state, so the results do not depend on
/// the number of threads.
#[derive(Debug)]
pub struct VecEnv {
    /// The environments.
    pub envs: Vec<NavEnv>,
    /// Batch size from which stepping goes parallel.
    pub parallel_min: usize,
}

impl VecEnv {
    /// Steps environment `i` with `actions[i]` for every i.
    pub fn step_all(&mut self, actions: &[usize]) -> Vec<Step> {
        use rayon::prelude::*;
        assert_eq!(actions.len(), self.envs.len(), "one action per environment");
        if self.envs.len() >= self.parallel_min {
            self.envs
                .par_iter_mut()
                .zip(actions.par_iter())
                .map(|(e, &a)| e.step(a))
                .collect()
        } else {
            self.envs
                .iter_mut()
                .zip(actions)
                .map(|(e, &a)| e.step(a))
                .collect()
        }
    }
}
