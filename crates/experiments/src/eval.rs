//! Evaluation of any method on any scenario split with the same metrics: the policy
//! factories (trained DQN, A*, DWA), the parallel episode runner, per-episode CSV, summaries
//! and the protocol a result was measured under.

use std::path::Path;

use nav_sim::{Environment, EpisodeRecord, NavEnv, Policy, ScenarioSpec, Subset};

use crate::config::Config;
use crate::error::{ExpError, Result, io};
use crate::metrics::{EpisodeMetrics, Summary, episode_metrics, summarize};

/// Which controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// A trained Q-network acting greedily (`--policy FILE`).
    Dqn,
    /// Global A* + regulated pure pursuit + replanning.
    Astar,
    /// The Dynamic Window Approach.
    Dwa,
    /// Model Predictive Path Integral control as Nav2 ships it (continuous commands).
    Mppi,
    /// Uniformly random actions (a floor for every table), seeded per episode.
    Random,
    /// Never moves (the action nearest to (v, ω) = (0, 0)): how often the moving obstacles
    /// alone end an episode in a collision, the share of a collision rate no robot avoids by
    /// standing still.
    Stand,
}

impl Method {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Dqn => "dqn",
            Method::Astar => "astar",
            Method::Dwa => "dwa",
            Method::Mppi => "mppi",
            Method::Random => "random",
            Method::Stand => "stand",
        }
    }
}

/// Which seeds of a family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Training seeds.
    Train,
    /// Validation seeds.
    Val,
    /// Test seeds (the default).
    Test,
}

impl Split {
    /// The subset of a family's seeds.
    pub fn subset(self) -> Subset {
        match self {
            Split::Train => Subset::Train,
            Split::Val => Subset::Val,
            Split::Test => Subset::Test,
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// A boxed policy that can move to a worker thread.
pub type BoxPolicy = Box<dyn Policy + Send>;

use nav_baselines::Recovering;

/// A factory of fresh policies of `method` (one per worker).
pub fn policy_factory(
    method: Method,
    policy: Option<&Path>,
    cfg: &Config,
) -> Result<Box<dyn Fn() -> nav_sim::Result<BoxPolicy> + Sync>> {
    Ok(match method {
        Method::Dqn => {
            let path = policy.ok_or(ExpError::MissingPolicy)?;
            let ck = nav_cnn::checkpoint::load(path)?;
            check_observation(path, &ck.metadata, cfg)?;
            let net = ck.network;
            // A soft actor-critic's actor (metadata `agent = "sac"`): its mean action as a
            // continuous command, through `sim.shield` when it is on (`Shield::choose_command`).
            if nav_agents::is_sac_actor(&ck.metadata) {
                let scale = nav_agents::ActionScale::for_robot(&cfg.sim);
                return Ok(Box::new(move || {
                    Ok(Box::new(nav_agents::SacPolicy::new(net.clone(), scale)) as BoxPolicy)
                }));
            }
            Box::new(move || {
                Ok(Box::new(nav_agents::GreedyPolicy::new(net.clone(), "dqn")) as BoxPolicy)
            })
        }
        // The classic planners run inside Nav2's progress checker and recoveries
        // (`baselines.recovery`).
        Method::Astar => {
            let (a, sim) = (cfg.baselines.astar.clone(), cfg.sim.clone());
            let r = cfg.baselines.recovery.clone();
            Box::new(move || {
                Ok(Box::new(Recovering::new(
                    nav_baselines::AstarNavigator::new(a.clone(), sim.clone()),
                    r.clone(),
                )) as BoxPolicy)
            })
        }
        Method::Dwa => {
            let (d, sim) = (cfg.baselines.dwa.clone(), cfg.sim.clone());
            let r = cfg.baselines.recovery.clone();
            Box::new(move || {
                Ok(Box::new(Recovering::new(
                    nav_baselines::Dwa::new(d.clone(), sim.clone()),
                    r.clone(),
                )) as BoxPolicy)
            })
        }
        Method::Mppi => {
            let (m, sim) = (cfg.baselines.mppi.clone(), cfg.sim.clone());
            let r = cfg.baselines.recovery.clone();
            Box::new(move || {
                Ok(Box::new(Recovering::new(
                    nav_baselines::Mppi::new(m.clone(), sim.clone()),
                    r.clone(),
                )) as BoxPolicy)
            })
        }
        Method::Random => Box::new(|| Ok(Box::new(RandomPolicy::default()) as BoxPolicy)),
        Method::Stand => Box::new(|| Ok(Box::new(StandPolicy::default()) as BoxPolicy)),
    })
}

/// The keys that define what a policy observes and how it acts: a policy evaluated under
/// other values sees inputs it was never trained on (same tensor shapes, other meaning).
const OBSERVATION_KEYS: &[&str] = &[
    "sim.guidance.mode",
    "sim.guidance.lookahead",
    "sim.guidance.path_length",
    "sim.guidance.inflation",
    "sim.guidance.wall_cost",
    "sim.actions",
    "local_map",
    "lidar.rays",
    "lidar.fov",
    "lidar.range_max",
];

fn lookup<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// The keys that scale a soft actor-critic's action to a command (`nav_agents::ActionScale`).
const ACTOR_KEYS: &[&str] = &["sim.robot.v_max", "sim.robot.omega_max"];

/// Checks that `cfg` gives a policy the observation its checkpoint (`path`, metadata `meta`)
/// was trained with (and a soft actor-critic's actor its robot limits): an error naming the
/// first differing key otherwise. A checkpoint without
/// a stored configuration passes; a stored configuration without `[sim.guidance]` predates
/// it and means no guidance.
pub fn check_observation(
    path: &Path,
    meta: &std::collections::HashMap<String, String>,
    cfg: &Config,
) -> Result<()> {
    let Some(stored) = meta.get("config") else {
        return Ok(());
    };
    let bad = |reason: String| ExpError::Format {
        path: path.into(),
        reason,
    };
    let stored: toml::Table =
        toml::from_str(stored).map_err(|e| bad(format!("stored configuration: {e}")))?;
    let current: toml::Table = toml::from_str(
        &cfg.to_toml()
            .map_err(|e| bad(format!("current configuration: {e}")))?,
    )
    .map_err(|e| bad(format!("current configuration: {e}")))?;
    let default_guidance: toml::Table =
        toml::from_str(&toml::to_string(&nav_sim::GuidanceConfig::default()).unwrap_or_default())
            .unwrap_or_default();
    // A soft actor-critic's actor acts in the robot's limits (its squashed action is scaled
    // by them): under other limits the same network would command other speeds.
    let actor_keys: &[&str] = if nav_agents::is_sac_actor(meta) {
        ACTOR_KEYS
    } else {
        &[]
    };
    for key in OBSERVATION_KEYS.iter().chain(actor_keys) {
        let now = lookup(&current, key);
        let then = lookup(&stored, key).or_else(|| {
            key.strip_prefix("sim.guidance.")
                .and_then(|k| default_guidance.get(k))
        });
        if let (Some(a), Some(b)) = (now, then)
            && a != b
        {
            return Err(ExpError::ObservationMismatch {
                path: path.into(),
                key: (*key).into(),
                trained: b.to_string(),
                current: a.to_string(),
            });
        }
    }
    Ok(())
}

/// Uniformly random actions; the stream restarts from the scenario seed at every reset, so
/// an episode's actions depend only on its seed.
#[derive(Debug, Default)]
pub struct RandomPolicy {
    rng: Option<rand_chacha::ChaCha8Rng>,
}

impl Policy for RandomPolicy {
    fn name(&self) -> &str {
        "random"
    }
    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        use rand::SeedableRng;
        let seed = env.scenario().map_or(0, |s| s.seed);
        self.rng = Some(rand_chacha::ChaCha8Rng::seed_from_u64(
            seed ^ 0x00AA_0D0A_C710_5EED,
        ));
        Ok(())
    }
    fn act(&mut self, env: &dyn Environment) -> usize {
        use rand::Rng;
        let n = env.num_actions();
        self.rng.as_mut().map_or(0, |r| r.random_range(0..n))
    }
}

/// Stands still: always the action whose command is nearest to (v, ω) = (0, 0) (the first
/// such action in index order), found from the environment's action set at every reset.
#[derive(Debug, Default)]
pub struct StandPolicy {
    action: usize,
}

impl Policy for StandPolicy {
    fn name(&self) -> &str {
        "stand"
    }
    fn reset(&mut self, env: &dyn Environment) -> nav_sim::Result<()> {
        let cfg = env.config();
        let size = |a: usize| {
            let (v, w) = cfg.action(a);
            v.abs() + w.abs()
        };
        self.action =
            (0..cfg.num_actions()).fold(0, |best, a| if size(a) < size(best) { a } else { best });
        Ok(())
    }
    fn act(&mut self, _env: &dyn Environment) -> usize {
        self.action
    }
}

/// FNV-1a of a text in 16 hex digits (a stable fingerprint of a configuration).
pub fn fnv1a(text: &str) -> String {
    format!("{:016x}", nav_core::fnv1a(text))
}

/// The episode protocol a result was measured under (`protocol.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Protocol {
    /// Scenario family.
    pub scenarios: String,
    /// Split name.
    pub split: String,
    /// Scenario seeds, in order.
    pub seeds: Vec<u64>,
    /// Success radius, metres.
    pub goal_radius: f64,
    /// Collision rule.
    pub collision: String,
    /// Time limit, seconds.
    pub timeout: f64,
    /// Control period, seconds.
    pub dt: f64,
    /// Fingerprint of the resolved configuration's simulator, lidar and local-map sections.
    pub config_hash: String,
    /// Commit the binary was built from.
    pub commit: String,
    /// Episodes per seed: the layout's own task, then task variants 1, 2, ... (variant-major
    /// order in `episodes.csv`; absent in older files: 1).
    #[serde(default = "one_task")]
    pub tasks: u64,
    /// How the moving obstacles relate to the robot (`sim.episode.movers`): `reactive` (they
    /// react to it, so methods share the initial states only) or `replayed` (the same motion
    /// for every method). Absent in older files: reactive.
    #[serde(default = "reactive")]
    pub movers: String,
}

fn one_task() -> u64 {
    1
}

fn reactive() -> String {
    nav_sim::MoverMode::Reactive.name().into()
}

impl Protocol {
    /// The protocol of `cfg` on these seeds.
    pub fn new(cfg: &Config, scenarios: &str, split: &str, seeds: Vec<u64>, commit: &str) -> Self {
        let env_part = format!(
            "{}\n{}\n{}",
            toml::to_string(&cfg.sim).unwrap_or_default(),
            toml::to_string(&cfg.lidar).unwrap_or_default(),
            toml::to_string(&cfg.local_map).unwrap_or_default()
        );
        Self {
            scenarios: scenarios.into(),
            split: split.into(),
            seeds,
            goal_radius: cfg.sim.episode.goal_radius,
            collision: format!(
                "rapier contact or d_obs <= {} m (precedence over success)",
                cfg.sim.reward.d_min
            ),
            timeout: cfg.sim.episode.timeout,
            dt: cfg.sim.episode.dt,
            config_hash: fnv1a(&env_part),
            commit: commit.into(),
            tasks: 1,
            movers: cfg.sim.episode.movers.name().into(),
        }
    }

    /// The same protocol with `tasks` episodes per seed.
    pub fn with_tasks(mut self, tasks: u64) -> Self {
        self.tasks = tasks;
        self
    }
}

/// The (layout seed, task variant) units of `seeds` with `tasks` episodes per seed,
/// variant-major: every seed's own task first, then every seed's variant 1, and so on.
pub fn task_units(seeds: &[u64], tasks: u64) -> Vec<(u64, Option<u64>)> {
    (0..tasks.max(1))
        .flat_map(|k| seeds.iter().map(move |&s| (s, (k > 0).then_some(k))))
        .collect()
}

/// Runs `method` on `seeds` of `spec` and returns the records.
pub fn run_method(
    method: Method,
    policy: Option<&Path>,
    cfg: &Config,
    spec: &ScenarioSpec,
    seeds: &[u64],
) -> Result<Vec<EpisodeRecord>> {
    run_method_tasks(method, policy, cfg, spec, &task_units(seeds, 1))
}

/// [`run_method`] over (layout seed, task variant) units (see [`task_units`]).
pub fn run_method_tasks(
    method: Method,
    policy: Option<&Path>,
    cfg: &Config,
    spec: &ScenarioSpec,
    units: &[(u64, Option<u64>)],
) -> Result<Vec<EpisodeRecord>> {
    let factory = policy_factory(method, policy, cfg)?;
    let make_env = || {
        NavEnv::new(
            cfg.sim.clone(),
            spec.clone(),
            cfg.lidar,
            cfg.local_map.clone(),
        )
    };
    let make_policy = || factory();
    Ok(nav_sim::run_episodes_tasks(&make_env, &make_policy, units)?)
}

/// Per-episode metrics and the summary of `records`.
pub fn measure(records: &[EpisodeRecord], cfg: &Config) -> (Vec<EpisodeMetrics>, Summary) {
    let m: Vec<EpisodeMetrics> = records
        .iter()
        .map(|r| episode_metrics(r, cfg.sim.episode.dt, cfg.sim.reward.d_safe))
        .collect();
    let all: Vec<f64> = records
        .iter()
        .flat_map(|r| r.decision_ms.iter().copied())
        .collect();
    let s = summarize(&m, &all);
    (m, s)
}

/// Header of `episodes.csv`.
pub const EPISODES_HEADER: &str = "seed,outcome,path_length,shortest_path,spl,time,mavv,mean_abs_domega,peak_alpha,under_safe,min_d_obs,near_miss,failure,pl_mean_ms,return,steps,barn_score_2024,at_fault,collided_with";

/// Writes every command of every episode as CSV (`seed,task,step,v,omega`, m/s and rad/s, in
/// the shortest decimal that reads back to the same `f64`): what a controller outside the
/// simulator (the ROS 2 node) is checked against, command for command.
pub fn write_commands_csv(
    path: &Path,
    units: &[(u64, Option<u64>)],
    records: &[EpisodeRecord],
) -> Result<()> {
    let mut s = String::from("seed,task,step,v,omega\n");
    for ((seed, task), r) in units.iter().zip(records) {
        let task = task.map_or(String::new(), |t| t.to_string());
        for (k, (v, w)) in r.commands.iter().enumerate() {
            s.push_str(&format!("{seed},{task},{k},{v},{w}\n"));
        }
    }
    write_atomic(path, s.as_bytes())
}

/// Writes per-episode metrics as CSV.
pub fn write_episodes_csv(path: &Path, m: &[EpisodeMetrics]) -> Result<()> {
    let mut s = format!("{EPISODES_HEADER}\n");
    for e in m {
        let failure = serde_json::to_string(&e.failure)
            .unwrap_or_default()
            .trim_matches('"')
            .to_string();
        s.push_str(&format!(
            "{},{},{:.4},{:.4},{:.4},{:.2},{:.5},{:.5},{:.4},{:.4},{:.4},{},{},{:.4},{:.4},{},{},{},{}\n",
            e.seed,
            nav_agents::train::outcome_name(e.outcome),
            e.path_length,
            e.shortest_path,
            e.spl,
            e.time,
            e.mavv,
            e.mean_abs_domega,
            e.peak_alpha,
            e.under_safe,
            e.min_d_obs,
            e.near_miss,
            failure,
            e.pl_mean_ms,
            e.ret,
            e.steps,
            e.barn_score.map_or(String::new(), |b| format!("{b:.4}")),
            e.at_fault,
            e.collided_with
        ));
    }
    write_atomic(path, s.as_bytes())
}

/// Writes a file through a temporary name and a rename ([`nav_core::write_atomic`]), creating
/// its folder first.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    nav_core::write_atomic(path, bytes)
        .map_err(|nav_core::WriteError { path, err }| ExpError::Io { path, err })
}

/// The summary as text lines (what `nav eval` prints).
pub fn summary_lines(name: &str, s: &Summary) -> Vec<String> {
    vec![
        format!("{name}: n = {}", s.n),
        format!("  SR       {:.1} %", s.sr.scaled(100.0)),
        format!(
            "  CR       {:.1} %, at fault {:.1} %",
            s.cr.scaled(100.0),
            s.cr_at_fault.scaled(100.0)
        ),
        format!("  timeout  {:.1} %", s.timeout.scaled(100.0)),
        format!("  APL      {:.2} m (successful episodes)", s.apl),
        format!(
            "  PL       {:.3} ms mean, {:.3} ms p99, {:.3} ms first decision",
            s.pl_ms, s.pl_p99_ms, s.pl_first_ms
        ),
        format!("  MAVV     {:.3} (rad/s)^2", s.mavv),
        format!(
            "  |dω|     {:.3} rad/s mean, peak α {:.2} rad/s^2",
            s.mean_abs_domega, s.peak_alpha
        ),
        format!("  SPL      {:.3}", s.spl),
        match &s.barn_score {
            Some(b) => format!("  BARN     {b:.4} ({})", nav_grid::barn::SCORE_VERSION),
            None => String::new(),
        },
        format!("  time     {:.1} s to goal", s.time_to_goal),
        format!(
            "  <d_safe  {:.1} % of the time; near misses {:.1} %",
            s.under_safe.scaled(100.0),
            s.near_miss.scaled(100.0)
        ),
        format!(
            "  failures stuck {:.0} %, oscillation {:.0} %, slow {:.0} %",
            s.stuck * 100.0,
            s.oscillation * 100.0,
            s.slow * 100.0
        ),
    ]
    .into_iter()
    .filter(|l| !l.is_empty())
    .collect()
}
