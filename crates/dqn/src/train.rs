//! The training loop of `nav train`: ε-greedy episodes on the training layouts, a gradient step
//! every `train_every` environment steps once the buffer holds `learning_starts` transitions,
//! greedy validation every `eval_every` episodes (the best by success rate is kept), and a
//! checkpoint every `checkpoint_every` episodes.
//!
//! Determinism: every random draw comes from a ChaCha8 stream derived from the run's seed and
//! a counter (episode index for layout choice and exploration, gradient-step index for replay
//! sampling), the networks run their products on one thread, and validation episodes are
//! independent units whose results are gathered in seed order. So the same configuration and
//! seed give the same `metrics.csv` (bar the wall-time column) whatever the thread count.
//!
//! Run folder: `config.toml`, `metrics.csv` (one row per episode, appended and flushed as each
//! ends), `eval.csv`, `checkpoints/state.safetensors` (resumable state, see [`crate::state`]),
//! `checkpoints/ep<NNNNN>.safetensors` (the policy at each checkpoint), `policy.safetensors`
//! (the last policy), `best.safetensors` (best validation success rate) and `invocations.csv`
//! (one row per `train` call: start time, crate version, the kernels' instruction-set level,
//! threads, the episode it began at). The level is recorded because the bits of a training
//! depend on it: the same seed trains other weights under AVX2 than under AVX-512, so a resume
//! under another level than the previous call's is warned about.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nav_cnn::{ModelConfig, Network, checkpoint};
use nav_grid::{LocalMapConfig, ScanGeometry};
use nav_sim::{AUX_LEN, Environment, Event, NavEnv, ScenarioSpec, SimConfig, Subset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::agent::{Agent, GreedyPolicy};
use crate::config::TrainConfig;
use crate::error::{DqnError, Result, io_err};
use crate::replay::{ObsCodec, ReplayBuffer, SampledBatch};
use crate::state::{self, Counters};

const STREAM_EPISODE: u64 = 0x0E75_0DE5_0000_0001;
const STREAM_SAMPLE: u64 = 0x5A3F_1E00_0000_0002;
const STREAM_INIT: u64 = 0x1417_0000_0000_0003;

/// Everything a training run is made of.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Master seed.
    pub seed: u64,
    /// Simulator settings (the reward mode picks composite or plain).
    pub sim: SimConfig,
    /// Lidar geometry.
    pub lidar: ScanGeometry,
    /// Local map tensor.
    pub local_map: LocalMapConfig,
    /// Q-network description (its `aux_inputs` is set by the agent).
    pub model: ModelConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// The resolved configuration as TOML, written to `config.toml` and into checkpoints.
    pub config_toml: String,
}

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EpisodeRow {
    /// Episode index (0-based).
    pub episode: u64,
    /// Layout seed of the episode.
    pub layout: u64,
    /// Undiscounted return.
    pub ret: f64,
    /// Steps.
    pub length: u64,
    /// How it ended.
    pub outcome: Event,
    /// Sum of R_dist over the episode, metres.
    pub r_dist: f64,
    /// Sum of R_col.
    pub r_col: f64,
    /// Sum of R_smooth.
    pub r_smooth: f64,
    /// Terminal reward.
    pub r_terminal: f64,
    /// ε at the episode's end.
    pub epsilon: f64,
    /// Mean TD loss of the episode's gradient steps (NaN when none).
    pub loss: f64,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Gradient steps so far.
    pub grad_steps: u64,
    /// Wall time since the run began, seconds (the only non-deterministic column).
    pub wall_s: f64,
}

/// Header of `invocations.csv`.
pub const INVOCATIONS_HEADER: &str = "started_unix_s,nav_version,kernels_isa,threads,from_episode";

/// Appends this invocation's row to `invocations.csv` (created with its header if missing, as
/// in run folders older than the file) and returns the instruction-set level of the run's
/// previous invocation when it differs from this one's.
fn record_invocation(path: &Path, from_episode: u64) -> Result<Option<String>> {
    let isa = nav_cnn::simd::isa().name();
    let old = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(io_err(path)(e)),
    };
    let before = old
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(2))
        .last()
        .filter(|prev| *prev != isa)
        .map(str::to_string);
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut text = if old.is_empty() {
        format!("{INVOCATIONS_HEADER}\n")
    } else {
        old
    };
    if !text.ends_with('\n') {
        text.push('\n');
    }
    text.push_str(&format!(
        "{started},{},{isa},{},{from_episode}\n",
        env!("CARGO_PKG_VERSION"),
        rayon::current_num_threads()
    ));
    std::fs::write(path, text).map_err(io_err(path))?;
    Ok(before)
}

/// Header of `metrics.csv`.
pub const METRICS_HEADER: &str = "episode,layout,return,length,outcome,r_dist,r_col,r_smooth,r_terminal,epsilon,loss,env_steps,grad_steps,wall_s";

impl EpisodeRow {
    fn csv(&self) -> String {
        format!(
            "{},{},{:.6},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.3}",
            self.episode,
            self.layout,
            self.ret,
            self.length,
            outcome_name(self.outcome),
            self.r_dist,
            self.r_col,
            self.r_smooth,
            self.r_terminal,
            self.epsilon,
            if self.loss.is_nan() {
                String::new()
            } else {
                format!("{:.6}", self.loss)
            },
            self.env_steps,
            self.grad_steps,
            self.wall_s
        )
    }
}

/// One row of `eval.csv`: a greedy validation pass.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalRow {
    /// Episodes trained when it ran.
    pub episode: u64,
    /// Validation episodes.
    pub n: u64,
    /// Success rate.
    pub sr: f64,
    /// Collision rate.
    pub cr: f64,
    /// Timeout rate.
    pub timeout: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Mean episode length, steps.
    pub mean_length: f64,
    /// Whether this became `best.safetensors`.
    pub best: bool,
    /// The same episodes with `sim.shield` off (`train.unshielded_validation`): success,
    /// collision and timeout rates.
    pub unshielded: Option<[f64; 3]>,
}

/// Header of `eval.csv`.
pub const EVAL_HEADER: &str = "episode,n,sr,cr,timeout,mean_return,mean_length,best";

/// Header of `eval.csv` with `train.unshielded_validation`.
pub const EVAL_HEADER_UNSHIELDED: &str =
    "episode,n,sr,cr,timeout,mean_return,mean_length,best,sr_off,cr_off,timeout_off";

impl EvalRow {
    fn csv(&self) -> String {
        let mut line = format!(
            "{},{},{:.4},{:.4},{:.4},{:.6},{:.2},{}",
            self.episode,
            self.n,
            self.sr,
            self.cr,
            self.timeout,
            self.mean_return,
            self.mean_length,
            self.best
        );
        if let Some([s, c, t]) = self.unshielded {
            line.push_str(&format!(",{s:.4},{c:.4},{t:.4}"));
        }
        line
    }
}

/// `success`, `collision` or `timeout`.
pub fn outcome_name(e: Event) -> &'static str {
    match e {
        Event::Success => "success",
        Event::Collision => "collision",
        Event::Timeout => "timeout",
    }
}

/// Receives progress as the run goes (the CLI draws a progress bar).
pub trait Progress {
    /// Called once before the first episode, with the counters the run starts from and the
    /// replay buffer's size in bytes.
    fn start(&mut self, _from: &Counters, _total_episodes: u64, _replay_bytes: usize) {}
    /// Called after each episode.
    fn episode(&mut self, _row: &EpisodeRow) {}
    /// Called after each validation pass.
    fn eval(&mut self, _row: &EvalRow) {}
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Default)]
pub struct Silent;
impl Progress for Silent {}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Final counters.
    pub counters: Counters,
    /// The run folder.
    pub out: PathBuf,
    /// Episodes run in this invocation.
    pub episodes_run: u64,
    /// Wall time of this invocation, seconds.
    pub wall_s: f64,
    /// Environment steps of this invocation.
    pub env_steps_run: u64,
    /// Instruction-set level of the network kernels (`scalar`, `avx2`, `avx512`): a training's
    /// bits depend on it.
    pub kernels_isa: &'static str,
}

/// Greedy episodes of `net` on `seeds`, split into contiguous chunks run on the rayon pool
/// (each with its own environment and network copy); results come back in seed order, so they
/// do not depend on the thread count.
pub fn evaluate_greedy(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    seeds: &[u64],
) -> Result<Vec<nav_sim::EpisodeRecord>> {
    let make_policy = || Ok(GreedyPolicy::new(net.clone(), "dqn"));
    Ok(nav_sim::run_episodes(make_env, &make_policy, seeds)?)
}

/// [`evaluate_greedy`] over (layout seed, task variant) units.
pub fn evaluate_greedy_tasks(
    net: &Network,
    make_env: &(dyn Fn() -> nav_sim::Result<NavEnv> + Sync),
    units: &[(u64, Option<u64>)],
) -> Result<Vec<nav_sim::EpisodeRecord>> {
    let make_policy = || Ok(GreedyPolicy::new(net.clone(), "dqn"));
    Ok(nav_sim::run_episodes_tasks(make_env, &make_policy, units)?)
}

/// Writes the replay buffer through a temporary file and a rename.
fn write_replay(buffer: &ReplayBuffer, tag: u64, path: &Path) -> Result<()> {
    Ok(nav_core::write_atomic_with(path, |mut w| {
        buffer.write_to(tag, &mut w)
    })?)
}

/// Removes every `replay-ep*.bin` in `dir` but `keep`.
fn remove_old_replays(dir: &Path, keep: &Path) -> Result<()> {
    for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let p = e.map_err(io_err(dir))?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p != keep && name.starts_with("replay-ep") && name.ends_with(".bin") {
            std::fs::remove_file(&p).map_err(io_err(&p))?;
        }
    }
    Ok(())
}

fn append_line(path: &Path, line: &str) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(io_err(path))?;
    writeln!(f, "{line}").map_err(io_err(path))
}

/// Keeps the header and the rows whose first field (the episode) is below `episodes`.
fn truncate_csv(path: &Path, header: &str, episodes: u64, inclusive: bool) -> Result<()> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(io_err(path)(e)),
    };
    let mut out = format!("{header}\n");
    for line in text.lines().skip(1) {
        let ep: Option<u64> = line.split(',').next().and_then(|s| s.parse().ok());
        match ep {
            Some(e) if e < episodes || (inclusive && e == episodes) => {
                out.push_str(line);
                out.push('\n');
            }
            _ => {}
        }
    }
    std::fs::write(path, out).map_err(io_err(path))
}

/// What a training run's results depend on, as TOML values: the tables of [`RunSpec`] (seed,
/// sim, lidar, local_map, model, train) without the keys a resumed run may change
/// (`train.episodes`, to extend it; `train.save_replay` and `train.checkpoint_every`, which
/// change what is written to disk, not one result). Other sections (baselines, experiment
/// sizes, map rendering) do not matter to training.
fn training_values(config: &str) -> std::result::Result<toml::Table, toml::de::Error> {
    let all: toml::Table = toml::from_str(config)?;
    let mut out = toml::Table::new();
    for key in ["seed", "sim", "lidar", "local_map", "model", "train"] {
        if let Some(v) = all.get(key) {
            out.insert(key.into(), v.clone());
        }
    }
    if let Some(toml::Value::Table(t)) = out.get_mut("train") {
        for k in ["episodes", "save_replay", "checkpoint_every"] {
            t.remove(k);
        }
    }
    Ok(out)
}

/// The first dotted key whose value differs between two TOML tables (`None` if equal).
fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(d) = first_difference(x, y, &key) {
                    return Some(d);
                }
            }
            (x, y) if x != y => return Some(key),
            _ => {}
        }
    }
    None
}

/// Trains (or, with `resume`, continues training) into the run folder `out`.
pub fn train(
    spec: &RunSpec,
    out: &Path,
    resume: bool,
    progress: &mut dyn Progress,
) -> Result<TrainSummary> {
    let t = &spec.train;
    t.validate("train")?;
    let family = ScenarioSpec::load(&t.scenarios)?;
    let train_seeds = family.split.seeds(Subset::Train);
    if train_seeds.is_empty() {
        return Err(crate::error::cfg_err(
            "train.scenarios",
            format!(
                "family `{}` has no training seeds (split.train = 0)",
                t.scenarios
            ),
        ));
    }
    let val_layouts: Vec<u64> = family.split.seeds(Subset::Val).collect();
    let val_seeds: Vec<(u64, Option<u64>)> = (0..t.eval_episodes as usize)
        .filter(|_| !val_layouts.is_empty())
        .map(|i| {
            let k = i / val_layouts.len();
            (
                val_layouts[i % val_layouts.len()],
                (k > 0).then_some(k as u64),
            )
        })
        .collect();
    if t.eval_every > 0 && val_seeds.is_empty() {
        return Err(crate::error::cfg_err(
            "train.eval_every",
            format!(
                "family `{}` has no validation seeds (split.val = 0); set eval_every = 0",
                t.scenarios
            ),
        ));
    }
    let make_env = || {
        NavEnv::new(
            spec.sim.clone(),
            family.clone(),
            spec.lidar,
            spec.local_map.clone(),
        )
    };
    let make_env_unshielded = || {
        let mut sim = spec.sim.clone();
        sim.shield.horizon = 0.0;
        NavEnv::new(sim, family.clone(), spec.lidar, spec.local_map.clone())
    };
    let mut env = make_env()?;
    let na = env.num_actions();
    let mut agent = Agent::new(&spec.model, t, spec.seed ^ STREAM_INIT)?;
    if agent.online.output_len() != na {
        return Err(crate::error::cfg_err(
            "model.layers",
            format!(
                "the network has {} outputs but the action set has {na} actions",
                agent.online.output_len()
            ),
        ));
    }
    let ckpt_dir = out.join("checkpoints");
    let state_path = ckpt_dir.join("state.safetensors");
    let metrics_path = out.join("metrics.csv");
    let eval_path = out.join("eval.csv");
    let config_path = out.join("config.toml");
    let eval_header = if t.unshielded_validation {
        EVAL_HEADER_UNSHIELDED
    } else {
        EVAL_HEADER
    };
    let mut c = Counters {
        best_sr: -1.0,
        ..Default::default()
    };
    if resume && !state_path.exists() {
        return Err(DqnError::State {
            path: out.into(),
            reason: "no checkpoints/state.safetensors: nothing to resume".into(),
        });
    }
    // One writer per run folder, held until this function returns (on every path).
    let _lock = crate::lock::FolderLock::acquire(out)?;
    if resume {
        let (loaded, stored_cfg) = state::load(&mut agent, &state_path)?;
        let values = |text: &str, whose: &str| {
            training_values(text).map_err(|e| DqnError::State {
                path: state_path.clone(),
                reason: format!("{whose} configuration is not valid TOML: {e}"),
            })
        };
        let (then, now) = (
            values(&stored_cfg, "the stored")?,
            values(&spec.config_toml, "the current")?,
        );
        if let Some(key) = first_difference(&then, &now, "") {
            return Err(DqnError::State {
                path: state_path.clone(),
                reason: format!(
                    "the checkpoint was written under another configuration: `{key}` differs (only train.episodes, train.save_replay and train.checkpoint_every may change on resume)"
                ),
            });
        }
        c = loaded;
        truncate_csv(&metrics_path, METRICS_HEADER, c.episode, false)?;
        truncate_csv(&eval_path, eval_header, c.episode, true)?;
    } else {
        if state_path.exists() || metrics_path.exists() {
            return Err(DqnError::State {
                path: out.into(),
                reason: "the folder already holds a run: use --resume to continue it or choose another --out".into(),
            });
        }
        std::fs::create_dir_all(&ckpt_dir).map_err(io_err(&ckpt_dir))?;
        std::fs::write(&metrics_path, format!("{METRICS_HEADER}\n"))
            .map_err(io_err(&metrics_path))?;
        std::fs::write(&eval_path, format!("{eval_header}\n")).map_err(io_err(&eval_path))?;
    }
    std::fs::write(&config_path, &spec.config_toml).map_err(io_err(&config_path))?;
    if let Some(before) = record_invocation(&out.join("invocations.csv"), c.episode)? {
        tracing::warn!(
            "{} was trained with {before} kernels and is resumed with {} ones: the result will not equal an uninterrupted run's on either",
            out.display(),
            nav_cnn::simd::isa().name()
        );
    }

    let codec = ObsCodec::for_local_map(&spec.local_map);
    let replay_path = |episode: u64| ckpt_dir.join(format!("replay-ep{episode:05}.bin"));
    let saved = replay_path(c.episode);
    let mut buffer = if resume && t.save_replay && saved.is_file() {
        let bad = |reason: String| DqnError::State {
            path: saved.clone(),
            reason,
        };
        let f = std::fs::File::open(&saved).map_err(io_err(&saved))?;
        let (b, tag) = ReplayBuffer::read_from(
            codec,
            AUX_LEN,
            t.replay_capacity,
            &mut std::io::BufReader::with_capacity(1 << 20, f),
        )
        .map_err(bad)?;
        if tag != c.env_steps {
            return Err(bad(format!(
                "written at env step {tag}, the training state is at {}",
                c.env_steps
            )));
        }
        tracing::info!("replay buffer restored: {} transitions", b.len());
        b
    } else {
        if resume && c.env_steps > 0 {
            tracing::warn!(
                "no {}: the replay buffer starts empty, so this run will not repeat the uninterrupted one",
                saved.display()
            );
        }
        ReplayBuffer::new(codec, AUX_LEN, t.replay_capacity)
    };
    let mut batch = SampledBatch::default();
    // The filter of the acting policy: validation (GreedyPolicy) always applies sim.shield;
    // training's own greedy actions only with train.shield_acting.
    let mut shield = nav_sim::Shield::new(if t.shield_acting {
        spec.sim.shield.clone()
    } else {
        nav_sim::ShieldConfig {
            horizon: 0.0,
            ..spec.sim.shield.clone()
        }
    });
    progress.start(&c, t.episodes, buffer.memory_bytes());
    let started = Instant::now();
    let wall0 = c.wall_s;
    let (ep0, steps0) = (c.episode, c.env_steps);
    let warmup = t.learning_starts.max(t.batch_size as u64) as usize;
    let meta = |ep: u64| -> Vec<(&'static str, String)> {
        vec![
            ("config", spec.config_toml.clone()),
            ("episodes", ep.to_string()),
            ("seed", spec.seed.to_string()),
        ]
    };

    while c.episode < t.episodes {
        let ep = c.episode;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_EPISODE);
        rng.set_stream(ep);
        let layout = train_seeds.start + rng.random_range(0..train_seeds.end - train_seeds.start);
        // The task variant is drawn after the layout, so a run without random tasks keeps the
        // episode stream it always had.
        let task = t.random_tasks.then(|| rng.random::<u64>() >> 1);
        env.reset_task(layout, task)?;
        buffer.begin_episode(env.obs_map(), env.obs_aux());
        let mut row = EpisodeRow {
            episode: ep,
            layout,
            ret: 0.0,
            length: 0,
            outcome: Event::Timeout,
            r_dist: 0.0,
            r_col: 0.0,
            r_smooth: 0.0,
            r_terminal: 0.0,
            epsilon: 0.0,
            loss: f64::NAN,
            env_steps: 0,
            grad_steps: 0,
            wall_s: 0.0,
        };
        let (mut loss_sum, mut loss_n) = (0.0f64, 0u64);
        loop {
            let eps = t.epsilon.at(c.env_steps);
            let a = if rng.random::<f64>() < eps {
                rng.random_range(0..na)
            } else {
                agent.greedy_shielded(&env, &mut shield)
            };
            let step = env.step(a);
            buffer.push(
                a,
                step.reward as f32,
                step.terminated,
                step.truncated,
                env.obs_map(),
                env.obs_aux(),
            );
            c.env_steps += 1;
            row.ret += step.reward;
            row.length += 1;
            row.r_dist += step.info.terms.dist;
            row.r_col += step.info.terms.col;
            row.r_smooth += step.info.terms.smooth;
            row.r_terminal += step.info.terms.terminal;
            row.epsilon = eps;
            if buffer.len() >= warmup && c.env_steps.is_multiple_of(t.train_every) {
                let mut srng = ChaCha8Rng::seed_from_u64(spec.seed ^ STREAM_SAMPLE);
                srng.set_stream(c.grad_steps);
                buffer.sample(
                    &mut srng,
                    t.batch_size,
                    t.n_step,
                    t.gamma as f32,
                    &mut batch,
                );
                c.grad_steps += 1;
                let loss =
                    agent
                        .train_step(&batch, c.grad_steps)
                        .map_err(|d| DqnError::Diverged {
                            path: out.into(),
                            episode: ep,
                            grad_step: c.grad_steps,
                            what: d.what,
                            value: d.value,
                        })?;
                loss_sum += f64::from(loss);
                loss_n += 1;
            }
            if let Some(e) = step.info.event {
                row.outcome = e;
                break;
            }
        }
        c.episode += 1;
        c.wall_s = wall0 + started.elapsed().as_secs_f64();
        row.loss = if loss_n > 0 {
            loss_sum / loss_n as f64
        } else {
            f64::NAN
        };
        row.env_steps = c.env_steps;
        row.grad_steps = c.grad_steps;
        row.wall_s = c.wall_s;
        append_line(&metrics_path, &row.csv())?;
        progress.episode(&row);

        let last = c.episode == t.episodes;
        if t.eval_every > 0 && (c.episode.is_multiple_of(t.eval_every) || last) {
            // The same episodes as `evaluate_greedy_tasks`; a large network is read once per
            // step for several of them (`lockstep_width`).
            let recs = crate::lockstep::evaluate_greedy_lockstep(
                &agent.online,
                &make_env,
                &val_seeds,
                crate::lockstep::lockstep_width(&agent.online),
            )?;
            let rates = |recs: &[nav_sim::EpisodeRecord]| {
                let n = recs.len() as f64;
                let count = |e: Event| recs.iter().filter(|r| r.event == e).count() as f64 / n;
                [
                    count(Event::Success),
                    count(Event::Collision),
                    count(Event::Timeout),
                ]
            };
            let n = recs.len() as f64;
            let [sr, cr, timeout] = rates(&recs);
            let unshielded = if t.unshielded_validation {
                let off = crate::lockstep::evaluate_greedy_lockstep(
                    &agent.online,
                    &make_env_unshielded,
                    &val_seeds,
                    crate::lockstep::lockstep_width(&agent.online),
                )?;
                Some(rates(&off))
            } else {
                None
            };
            let mut ev = EvalRow {
                episode: c.episode,
                n: recs.len() as u64,
                sr,
                cr,
                timeout,
                mean_return: recs.iter().map(|r| r.ret).sum::<f64>() / n,
                mean_length: recs.iter().map(|r| r.steps as f64).sum::<f64>() / n,
                best: false,
                unshielded,
            };
            // The score compared: (primary SR, secondary SR, mean return), lexicographically.
            let score = match (t.best_by, ev.unshielded) {
                (crate::config::BestBy::Unshielded, Some([off, _, _])) => (off, ev.sr),
                _ => (ev.sr, 0.0),
            };
            let best = (c.best_sr, c.best_sr2);
            if score > best || (score == best && ev.mean_return > c.best_return) {
                ev.best = true;
                c.best_sr = score.0;
                c.best_sr2 = score.1;
                c.best_return = ev.mean_return;
                c.best_episode = c.episode;
                checkpoint::save(
                    &agent.online,
                    &out.join("best.safetensors"),
                    &meta(c.episode),
                )?;
            }
            append_line(&eval_path, &ev.csv())?;
            progress.eval(&ev);
        }
        if c.episode.is_multiple_of(t.checkpoint_every) || last {
            let p = ckpt_dir.join(format!("ep{:05}.safetensors", c.episode));
            checkpoint::save(&agent.online, &p, &meta(c.episode))?;
            checkpoint::save(
                &agent.online,
                &out.join("policy.safetensors"),
                &meta(c.episode),
            )?;
            if t.eval_every == 0 {
                checkpoint::save(
                    &agent.online,
                    &out.join("best.safetensors"),
                    &meta(c.episode),
                )?;
            }
            c.wall_s = wall0 + started.elapsed().as_secs_f64();
            if t.save_replay {
                // The buffer first, under its episode's name; the state that points at it
                // (by episode) next; older buffers last. A crash in between leaves the
                // previous state with its own buffer.
                let path = replay_path(c.episode);
                write_replay(&buffer, c.env_steps, &path)?;
                state::save(&agent, &c, &spec.config_toml, &state_path)?;
                remove_old_replays(&ckpt_dir, &path)?;
            } else {
                state::save(&agent, &c, &spec.config_toml, &state_path)?;
            }
        }
    }
    Ok(TrainSummary {
        counters: c,
        out: out.into(),
        episodes_run: c.episode - ep0,
        wall_s: started.elapsed().as_secs_f64(),
        env_steps_run: c.env_steps - steps0,
        kernels_isa: nav_cnn::simd::isa().name(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invocations_are_appended_and_a_change_of_level_is_reported() {
        let dir = std::env::temp_dir().join(format!("nav-invocations-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("invocations.csv");
        let _ = std::fs::remove_file(&path);
        // A fresh run: header and one row, nothing to report.
        assert_eq!(record_invocation(&path, 0).unwrap(), None);
        // Resumed under the same level: nothing to report.
        assert_eq!(record_invocation(&path, 25).unwrap(), None);
        // A run begun under another level (a name no CPU has, so this holds on every machine).
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, format!("{text}1800000000,0.0.0,sse9,1,50")).unwrap();
        assert_eq!(
            record_invocation(&path, 50).unwrap().as_deref(),
            Some("sse9")
        );
        let text = std::fs::read_to_string(&path).unwrap();
        let isa = nav_cnn::simd::isa().name();
        let froms: Vec<(&str, &str)> = text
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[2], f[4])
            })
            .collect();
        assert_eq!(
            froms,
            [(isa, "0"), (isa, "25"), ("sse9", "50"), (isa, "50")]
        );
        // A folder older than the file: the header is written first.
        let old = dir.join("old.csv");
        std::fs::write(&old, "").unwrap();
        assert_eq!(record_invocation(&old, 300).unwrap(), None);
        let text = std::fs::read_to_string(&old).unwrap();
        assert!(text.starts_with(INVOCATIONS_HEADER), "{text}");
        assert_eq!(text.lines().count(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
