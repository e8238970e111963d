//! The policy interface shared by the learned agents and the classic planners, and the episode
//! runner that evaluates any of them with the same metrics: `nav eval --method astar|dwa|dqn`
//! goes through [`run_episode`] whatever the method.

use std::time::Instant;

use crate::env::{Environment, Event, NavEnv, Step};
use crate::error::Result;

/// A controller that picks one discrete action per control period.
///
/// A policy sees the environment through [`Environment`] only: learned policies read the
/// observation ([`Environment::obs_map`], [`Environment::obs_aux`]); planners read the
/// scenario's static map, the robot's odometry and the lidar scan (perfect localisation, as the
/// paper assumes). Nothing in the trait reveals where the moving obstacles are.
pub trait Policy {
    /// Short name used in tables (`dqn`, `astar`, `dwa`, ...).
    fn name(&self) -> &str;
    /// Called after every `env.reset`, before the first `act` (planners plan here).
    fn reset(&mut self, env: &dyn Environment) -> Result<()>;
    /// The action for the current observation.
    fn act(&mut self, env: &dyn Environment) -> usize;
    /// A continuous command (v, ω) in m/s and rad/s for the current observation, for
    /// controllers that emit one (MPPI); the episode runner then steps with
    /// [`NavEnv::step_command`] instead of [`Policy::act`]. `None` (the default): use `act`.
    fn command(&mut self, _env: &dyn Environment) -> Option<(f64, f64)> {
        None
    }
    /// Forgets what the policy remembers of obstacles (Nav2's `ClearEntireCostmap`
    /// recovery) and replans from where the robot is. The default: nothing to forget.
    fn clear_costmaps(&mut self, _env: &dyn Environment) {}
}

/// One evaluated episode: the outcome and the per-step traces the metrics need.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EpisodeRecord {
    /// Scenario seed.
    pub seed: u64,
    /// How it ended.
    pub event: Event,
    /// Control steps taken.
    pub steps: usize,
    /// Simulated time at the end, seconds.
    pub time: f64,
    /// Driven path length (sum of |Δposition|), metres.
    pub path_length: f64,
    /// Shortest path in the inflated static map from start to goal, metres.
    pub shortest_path: f64,
    /// Straight-line start-goal distance, metres.
    pub straight_distance: f64,
    /// Undiscounted return.
    pub ret: f64,
    /// Robot poses (x, y, θ), one per step plus the start.
    pub poses: Vec<[f64; 3]>,
    /// Commanded (v, ω) per step.
    pub commands: Vec<(f64, f64)>,
    /// Clearance d_obs after each step, metres.
    pub d_obs: Vec<f64>,
    /// Goal distance after each step, metres.
    pub goal_dist: Vec<f64>,
    /// Wall time of each decision (policy plus lidar and local-map building), milliseconds.
    pub decision_ms: Vec<f64>,
    /// BARN: the challenge's reference path length, metres (the score's optimal time is half
    /// of it); `None` for other families.
    pub reference_length: Option<f64>,
    /// Whether the robot was at fault in the collision that ended the episode (nuPlan's rule,
    /// [`crate::contact::at_fault`]); `None` without a collision, or when no obstacle was
    /// within reach of the contact query (an overlap found by rapier alone).
    pub at_fault: Option<bool>,
    /// What the robot touched in that collision (`None` likewise).
    pub collided_with: Option<crate::contact::Obstacle>,
}

/// Runs one episode of scenario `seed` with `policy` until it ends.
pub fn run_episode(env: &mut NavEnv, policy: &mut dyn Policy, seed: u64) -> Result<EpisodeRecord> {
    run_episode_task(env, policy, seed, None)
}

/// Runs one episode of layout `seed` with task variant `task` ([`NavEnv::reset_task`]).
pub fn run_episode_task(
    env: &mut NavEnv,
    policy: &mut dyn Policy,
    seed: u64,
    task: Option<u64>,
) -> Result<EpisodeRecord> {
    env.reset_task(seed, task)?;
    // A policy's reset is part of its first decision (A*'s global plan is made there).
    let t_reset = Instant::now();
    policy.reset(env)?;
    let reset_ms = t_reset.elapsed().as_secs_f64() * 1e3;
    let mut rec = EpisodeRecord::begin(env, seed);
    let mut observe_ms = env.last_observe_ms() + reset_ms;
    loop {
        let t0 = Instant::now();
        let command = policy.command(env);
        let action = if command.is_none() {
            policy.act(env)
        } else {
            0
        };
        let act_ms = t0.elapsed().as_secs_f64() * 1e3;
        let step = match command {
            Some((v, w)) => env.step_command(v, w),
            None => env.step(action),
        };
        let done = rec.push_step(&step, act_ms + observe_ms);
        observe_ms = env.last_observe_ms();
        if done {
            return Ok(rec);
        }
    }
}

impl EpisodeRecord {
    /// The empty record of the episode `env` was just reset to (scenario seed `seed`): the
    /// start pose, the reference lengths, no steps yet. With [`EpisodeRecord::push_step`] it
    /// lets a caller drive episodes its own way (many in lockstep) and record them as
    /// [`run_episode`] does.
    pub fn begin(env: &NavEnv, seed: u64) -> Self {
        let (shortest_path, start, goal, reference_length) = match env.scenario() {
            Some(s) => (s.shortest_path, s.start, s.goal, s.reference_length),
            None => (0.0, [0.0; 3], [0.0; 2], None),
        };
        EpisodeRecord {
            seed,
            event: Event::Timeout,
            steps: 0,
            time: 0.0,
            path_length: 0.0,
            shortest_path,
            straight_distance: ((goal[0] - start[0]).powi(2) + (goal[1] - start[1]).powi(2)).sqrt(),
            ret: 0.0,
            poses: vec![start],
            commands: Vec::new(),
            d_obs: Vec::new(),
            goal_dist: Vec::new(),
            decision_ms: Vec::new(),
            reference_length,
            at_fault: None,
            collided_with: None,
        }
    }

    /// Adds one step and the wall time of the decision that chose it (milliseconds); returns
    /// whether the episode ended with it (the event is then recorded).
    pub fn push_step(&mut self, step: &Step, decision_ms: f64) -> bool {
        self.decision_ms.push(decision_ms);
        let p = step.info.pose;
        let last = self.poses[self.poses.len() - 1];
        self.path_length += ((p[0] - last[0]).powi(2) + (p[1] - last[1]).powi(2)).sqrt();
        self.poses.push(p);
        self.commands.push(step.info.command);
        self.d_obs.push(step.info.d_obs);
        self.goal_dist.push(step.info.goal_dist);
        self.ret += step.reward;
        self.steps += 1;
        self.time = step.info.t;
        if let Some(e) = step.info.event {
            self.event = e;
            self.at_fault = step.info.contact.map(|c| c.at_fault);
            self.collided_with = step.info.contact.map(|c| c.with);
            return true;
        }
        false
    }
}

/// Runs the episodes of `seeds` on the rayon pool: the seeds are split into contiguous chunks,
/// one per thread, each with its own environment and policy from the factories; the records
/// come back in seed order. Episodes are independent, so the records do not depend on the
/// thread count (only the measured decision times do).
pub fn run_episodes<P: Policy>(
    make_env: &(dyn Fn() -> Result<NavEnv> + Sync),
    make_policy: &(dyn Fn() -> Result<P> + Sync),
    seeds: &[u64],
) -> Result<Vec<EpisodeRecord>> {
    let units: Vec<(u64, Option<u64>)> = seeds.iter().map(|&s| (s, None)).collect();
    run_episodes_tasks(make_env, make_policy, &units)
}

/// [`run_episodes`] over (layout seed, task variant) units.
pub fn run_episodes_tasks<P: Policy>(
    make_env: &(dyn Fn() -> Result<NavEnv> + Sync),
    make_policy: &(dyn Fn() -> Result<P> + Sync),
    seeds: &[(u64, Option<u64>)],
) -> Result<Vec<EpisodeRecord>> {
    use rayon::prelude::*;
    let chunk = seeds
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let parts: Vec<Result<Vec<EpisodeRecord>>> = seeds
        .par_chunks(chunk)
        .map(|part| {
            let mut env = make_env()?;
            let mut policy = make_policy()?;
            part.iter()
                .map(|&(s, t)| run_episode_task(&mut env, &mut policy, s, t))
                .collect()
        })
        .collect();
    let mut out = Vec::with_capacity(seeds.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}

impl<T: Policy + ?Sized> Policy for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self, env: &dyn Environment) -> Result<()> {
        (**self).reset(env)
    }
    fn act(&mut self, env: &dyn Environment) -> usize {
        (**self).act(env)
    }
    fn command(&mut self, env: &dyn Environment) -> Option<(f64, f64)> {
        (**self).command(env)
    }
    fn clear_costmaps(&mut self, env: &dyn Environment) {
        (**self).clear_costmaps(env)
    }
}
