//! How experiments run: independent units (one method on one chunk of scenario seeds), each
//! written atomically to `<out>/units/<id>.json` when it finishes, so a rerun skips finished
//! units and an interrupted experiment resumes; trained policies reused from `runs/` by the
//! hash of their configuration; `--shard i/n` slices of the units; and `merge`.

use std::path::{Path, PathBuf};

use nav_sim::ScenarioSpec;

use crate::config::Config;
use crate::error::{ExpError, Result, io};
use crate::eval::{Method, Protocol, fnv1a, measure, run_method, write_atomic};
use crate::metrics::EpisodeMetrics;

/// Everything an experiment run needs.
#[derive(Debug, Clone)]
pub struct Ctx {
    /// The configuration with the training profile applied (the base of every variant).
    pub cfg: Config,
    /// Name of the profile the configuration came from (`smoke`, `quick`, `paper`, a file,
    /// or `default`), shown in the tables; the sizes themselves are `cfg.experiment`.
    pub profile: String,
    /// Result folder of the experiment.
    pub out: PathBuf,
    /// Folder of trained runs (reused across experiments).
    pub runs: PathBuf,
    /// This process runs units `i` with `i % n == shard.0`, of `shard.1`.
    pub shard: (usize, usize),
    /// Commit of the binary.
    pub commit: String,
    /// Train policies but run no evaluation unit.
    pub train_only: bool,
    /// `nav convergence`: a folder of kept training logs (`<run folder name>/metrics.csv`
    /// and `config.toml`). A run whose complete log is there is not trained again; a run
    /// trained now adds its log there. Lets Figure 2 be rebuilt, or grown seed by seed,
    /// without the runs' checkpoints.
    pub logs: Option<PathBuf>,
    /// `nav crowd`, `generalize`, `barn`: evaluate this policy file instead of training (or
    /// finding) the proposed one.
    pub policy: Option<PathBuf>,
}

/// A policy to train: a name and its full configuration.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Short name (`cnn-dqn`, `mlp-dqn`, ...).
    pub name: String,
    /// Its configuration (seed included).
    pub cfg: Config,
}

impl Variant {
    /// The run folder: `runs/<name>-<hash>`, the hash covering what training depends on
    /// (seed, simulator, lidar, local map, model, training settings; not the baselines, and
    /// not `train.save_replay` or `train.checkpoint_every`, which change what is written to
    /// disk but not one result: a resumed run continues bit for bit).
    pub fn dir(&self, runs: &Path) -> Result<PathBuf> {
        let c = &self.cfg;
        let mut train = c.train.clone();
        train.save_replay = true;
        train.checkpoint_every = 25;
        let parts = (c.seed, &c.sim, &c.lidar, &c.local_map, &c.model, &train);
        let text = serde_json::to_string(&parts).map_err(|e| ExpError::Serialize {
            what: "the run's configuration",
            reason: e.to_string(),
        })?;
        Ok(runs.join(format!("{}-{}", self.name, &fnv1a(&text)[..10])))
    }
}

/// Whether `dir` holds a `metrics.csv` with a row for each of `episodes` episodes.
pub fn log_complete(dir: &Path, episodes: u64) -> bool {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .is_ok_and(|text| text.lines().count() as u64 > episodes)
}

/// The training logs of `vs`, in order: from `logs` where a complete one is kept there
/// (the folder named as the run's, [`Variant::dir`]), else trained into `runs` (or reused
/// from there) and then copied to `logs` (`metrics.csv` and `config.toml`, each written
/// atomically). Returns the folders holding each `metrics.csv`.
pub fn logs_or_train(vs: &[Variant], runs: &Path, logs: &Path) -> Result<Vec<PathBuf>> {
    let mut kept = Vec::with_capacity(vs.len());
    let mut need = Vec::new();
    for v in vs {
        let dir = v.dir(logs)?;
        if !log_complete(&dir, v.cfg.train.episodes) {
            need.push(v.clone());
        }
        kept.push(dir);
    }
    if !need.is_empty() {
        tracing::info!(
            "{} of {} training logs are not in {}: training them",
            need.len(),
            vs.len(),
            logs.display()
        );
    }
    // Each log is kept as soon as its run ends, and a run that fails does not stop the
    // others: a call stopped or failing before the last run loses none of the runs that
    // finished (the next call trains only the rest). The first failure is returned.
    use rayon::prelude::*;
    let done: Vec<Result<()>> = need
        .par_iter()
        .map(|v| keep_log(v, &ensure_trained(v, runs)?, logs))
        .collect();
    done.into_iter().collect::<Result<Vec<()>>>()?;
    Ok(kept)
}

/// Copies the finished run `run`'s `config.toml`, `eval.csv` (its validation passes),
/// `invocations.csv` (which binary and instruction-set level trained it; absent in runs older
/// than the file) and `metrics.csv` into `v`'s folder of `logs` (`metrics.csv` last: it is
/// what marks a log complete).
fn keep_log(v: &Variant, run: &Path, logs: &Path) -> Result<()> {
    let dest = v.dir(logs)?;
    // (file, required): the optional ones are copied when the run has them.
    for (name, required) in [
        ("eval.csv", false),
        ("invocations.csv", false),
        ("config.toml", true),
        ("metrics.csv", true),
    ] {
        let from = run.join(name);
        if required || from.is_file() {
            let bytes = std::fs::read(&from).map_err(io(&from))?;
            write_atomic(&dest.join(name), &bytes)?;
        }
    }
    Ok(())
}

/// Whether the run in `dir` finished: every episode logged, and the training state (written
/// last at each checkpoint, after the final validation and `best.safetensors`) at the end. A run
/// killed between its last episode row and its final checkpoint is resumed, not reused with
/// an earlier `best.safetensors`.
fn run_complete(dir: &Path, episodes: u64) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("metrics.csv")) else {
        return false;
    };
    text.lines().count() as u64 > episodes
        && dir.join("best.safetensors").is_file()
        && nav_agents::state::stored_counters(&dir.join("checkpoints/state.safetensors"))
            .is_ok_and(|c| c.episode >= episodes)
}

/// Trains `v` into its run folder unless a finished run with the same configuration is
/// there (a partial one is resumed). Returns the run folder.
pub fn ensure_trained(v: &Variant, runs: &Path) -> Result<PathBuf> {
    let dir = v.dir(runs)?;
    if run_complete(&dir, v.cfg.train.episodes) {
        tracing::info!("reusing {}", dir.display());
        return Ok(dir);
    }
    let resume = dir.join("checkpoints/state.safetensors").is_file();
    if !resume && dir.exists() {
        // A run killed before its first checkpoint: start it again, but never under a live
        // process that is training it (its lock refuses).
        let lock = nav_agents::lock::FolderLock::acquire(&dir)?;
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
        drop(lock);
    }
    tracing::info!("training {} into {}", v.name, dir.display());
    let spec = v.cfg.run_spec().map_err(|e| ExpError::Serialize {
        what: "the run's configuration",
        reason: e.to_string(),
    })?;
    nav_agents::train(&spec, &dir, resume, &mut nav_agents::Silent)?;
    Ok(dir)
}

/// Trains every variant (independent units, in parallel on the rayon pool).
pub fn ensure_all(vs: &[Variant], runs: &Path) -> Result<Vec<PathBuf>> {
    use rayon::prelude::*;
    vs.par_iter().map(|v| ensure_trained(v, runs)).collect()
}

/// One evaluation unit: a method (and policy) on a chunk of seeds of a family.
#[derive(Debug, Clone)]
pub struct EvalUnit {
    /// Row label in the tables (`A*`, `CNN-DQN`, ...).
    pub label: String,
    /// Group (the scenario family or a variant) for tables that have one.
    pub group: String,
    /// Controller.
    pub method: Method,
    /// Policy file for DQN methods.
    pub policy: Option<PathBuf>,
    /// The configuration the episodes run under (its simulator and reward).
    pub cfg: Config,
    /// Scenario family (name or path).
    pub scenarios: String,
    /// Seeds of this unit.
    pub seeds: Vec<u64>,
}

/// What a finished unit stores.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct UnitResult {
    /// Row label.
    pub label: String,
    /// Group.
    pub group: String,
    /// Seeds, in order.
    pub seeds: Vec<u64>,
    /// Per-episode metrics.
    pub episodes: Vec<EpisodeMetrics>,
    /// Every decision latency, microseconds.
    pub decision_us: Vec<u32>,
    /// Fingerprint of everything the episodes depend on ([`EvalUnit::fingerprint`]): a
    /// cached unit is reused only while it matches. Absent in older files (empty), which are
    /// then run again.
    #[serde(default)]
    pub inputs: String,
}

impl EvalUnit {
    /// A stable file name for the unit.
    pub fn id(&self) -> String {
        let clean = |s: &str| {
            s.chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect::<String>()
        };
        format!(
            "{}-{}-{}-{}",
            clean(&self.group),
            clean(&self.label),
            self.seeds.first().copied().unwrap_or(0),
            self.seeds.len()
        )
    }

    /// Fingerprint (FNV-1a, hex) of what this unit's episodes depend on beyond its id: the
    /// method, the configuration sections an evaluation reads (master seed, simulator,
    /// lidar, local map, map loading, model, baselines), the loaded scenario family (`spec`,
    /// so a family file edited in place counts), the bytes of its map file (a ROS map's
    /// image too) and of the policy file. Files that cannot be read count by their path
    /// alone; running the unit then reports them. BARN's data folder is not read.
    pub fn fingerprint(&self, spec: &ScenarioSpec) -> Result<String> {
        let c = &self.cfg;
        let parts = (
            self.method,
            c.seed,
            &c.sim,
            &c.lidar,
            &c.local_map,
            &c.map,
            &c.model,
            &c.baselines,
            spec,
        );
        let text = serde_json::to_string(&parts).map_err(|e| ExpError::Serialize {
            what: "a unit's inputs",
            reason: e.to_string(),
        })?;
        let mut h = nav_core::fnv1a(&text);
        // Each file ends with a 0xff byte, so that two files' bytes do not run into each other.
        let mut fold =
            |bytes: &[u8]| h = nav_core::fnv1a_extend(nav_core::fnv1a_extend(h, bytes), &[0xff]);
        let mut file = |p: &Path| match std::fs::read(p) {
            Ok(bytes) => fold(&bytes),
            Err(_) => fold(p.display().to_string().as_bytes()),
        };
        if let Some(m) = &spec.map {
            let path = Path::new(&m.path);
            file(path);
            let lower = m.path.to_ascii_lowercase();
            let ros = lower.ends_with(".yaml") || lower.ends_with(".yml");
            if let Some(meta) = ros
                .then(|| std::fs::read_to_string(path).ok())
                .flatten()
                .and_then(|t| nav_grid::ros::RosMapMeta::parse(&t, path).ok())
            {
                let dir = path.parent().unwrap_or(Path::new("."));
                file(&dir.join(&meta.image));
            }
        }
        if let Some(p) = &self.policy {
            file(p);
        }
        Ok(format!("{h:016x}"))
    }
}

fn read_unit(path: &Path) -> Result<UnitResult> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    serde_json::from_slice(&bytes).map_err(|e| ExpError::Format {
        path: path.into(),
        reason: e.to_string(),
    })
}

/// Splits `seeds` into units of `chunk` seeds of one method (each argument is a field of
/// [`EvalUnit`], hence their number).
#[allow(clippy::too_many_arguments)]
pub fn chunked(
    label: &str,
    group: &str,
    method: Method,
    policy: Option<PathBuf>,
    cfg: &Config,
    scenarios: &str,
    seeds: &[u64],
    chunk: usize,
) -> Vec<EvalUnit> {
    seeds
        .chunks(chunk.max(1))
        .map(|c| EvalUnit {
            label: label.into(),
            group: group.into(),
            method,
            policy: policy.clone(),
            cfg: cfg.clone(),
            scenarios: scenarios.into(),
            seeds: c.to_vec(),
        })
        .collect()
}

/// Loads a scenario family by name, `.toml` path, or map file (a ROS `.yaml` or Moving AI
/// `.map` becomes a static layout with the office family's task settings).
pub fn load_family(name: &str) -> Result<ScenarioSpec> {
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".yaml") || lower.ends_with(".yml") || lower.ends_with(".map") {
        let template = ScenarioSpec::load("office")?;
        return Ok(ScenarioSpec::from_map(Path::new(name), &template));
    }
    Ok(ScenarioSpec::load(name)?)
}

/// Runs this shard's unfinished units (in order; each unit's episodes run on the rayon
/// pool) and returns every finished unit's result found in `<out>/units`.
pub fn run_units(ctx: &Ctx, units: &[EvalUnit]) -> Result<Vec<UnitResult>> {
    let dir = ctx.out.join("units");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let inputs = units
        .iter()
        .map(|u| u.fingerprint(&load_family(&u.scenarios)?))
        .collect::<Result<Vec<_>>>()?;
    // A finished unit counts only while its inputs are the ones it was run on.
    let current = |path: &Path, inputs: &str| -> Result<bool> {
        if !path.is_file() {
            return Ok(false);
        }
        Ok(read_unit(path)?.inputs == inputs)
    };
    for (i, u) in units.iter().enumerate() {
        if i % ctx.shard.1 != ctx.shard.0 || ctx.train_only {
            continue;
        }
        let path = dir.join(format!("{}.json", u.id()));
        if current(&path, &inputs[i])? {
            continue;
        }
        if path.is_file() {
            tracing::warn!(
                "unit {} was run on other inputs (configuration, scenario file, map or policy); running it again",
                u.id()
            );
        }
        // One worker per unit: a unit another live worker holds is left to it (it is not
        // in this call's results unless it finishes first). A killed worker's lock is gone
        // with it.
        let locks = ctx.out.join(".locks");
        std::fs::create_dir_all(&locks).map_err(io(&locks))?;
        let lock_path = locks.join(format!("{}.lock", u.id()));
        let _lock = match nav_agents::lock::FolderLock::acquire_file(&lock_path, &path) {
            Ok(l) => l,
            Err(nav_agents::AgentError::Locked { holder, .. }) => {
                tracing::warn!(
                    "unit {} is being run by {}; skipped here",
                    u.id(),
                    holder.map_or("another process".into(), |p| format!("process {p}"))
                );
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        if current(&path, &inputs[i])? {
            // Finished by another worker between the check above and the lock.
            continue;
        }
        let spec = load_family(&u.scenarios)?;
        let recs = run_method(u.method, u.policy.as_deref(), &u.cfg, &spec, &u.seeds)?;
        let (m, _) = measure(&recs, &u.cfg);
        let r = UnitResult {
            label: u.label.clone(),
            group: u.group.clone(),
            seeds: u.seeds.clone(),
            episodes: m,
            decision_us: recs
                .iter()
                .flat_map(|r| r.decision_ms.iter().map(|ms| (ms * 1000.0).round() as u32))
                .collect(),
            inputs: inputs[i].clone(),
        };
        let json = serde_json::to_vec(&r).map_err(|e| ExpError::Serialize {
            what: "a unit's result",
            reason: e.to_string(),
        })?;
        write_atomic(&path, &json)?;
        tracing::info!("unit {} done ({}/{})", u.id(), i + 1, units.len());
    }
    let mut out = Vec::new();
    for (u, inputs) in units.iter().zip(&inputs) {
        let path = dir.join(format!("{}.json", u.id()));
        if !path.is_file() {
            continue;
        }
        let r = read_unit(&path)?;
        if &r.inputs == inputs {
            out.push(r);
        } else {
            // Another shard's unit made from other inputs: left out, as if not yet run.
            tracing::warn!("unit {} was run on other inputs; left out", u.id());
        }
    }
    Ok(out)
}

/// Writes `<out>/protocol.json`, or checks that the one there matches (a result folder holds
/// results of one protocol only).
pub fn write_protocol(ctx: &Ctx, p: &Protocol) -> Result<()> {
    let path = ctx.out.join("protocol.json");
    let json = serde_json::to_string_pretty(p).map_err(|e| ExpError::Serialize {
        what: "the protocol",
        reason: e.to_string(),
    })?;
    if let Ok(old) = std::fs::read_to_string(&path) {
        let old: Protocol = serde_json::from_str(&old).map_err(|e| ExpError::Format {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        if let Some((field, theirs, ours)) = protocol_difference(&old, p) {
            return Err(ExpError::ProtocolMismatch {
                path,
                what: "the folder holds results of another protocol".into(),
                difference: format!("{field} is {theirs} there, {ours} here"),
                advice: "use another --out",
            });
        }
        return Ok(());
    }
    write_atomic(&path, json.as_bytes())
}

/// Whether two protocols describe the same episodes (the commit may differ).
pub fn same_protocol(a: &Protocol, b: &Protocol) -> bool {
    protocol_difference(a, b).is_none()
}

/// The first field in which two protocols differ, with its value in `a` and in `b`, or `None`
/// when they describe the same episodes (the commit may differ). `collision` is not compared:
/// its threshold is part of `config_hash`, and its wording may change between commits.
pub fn protocol_difference(a: &Protocol, b: &Protocol) -> Option<(&'static str, String, String)> {
    fn d<T: PartialEq + std::fmt::Debug>(
        f: &'static str,
        x: &T,
        y: &T,
    ) -> Option<(&'static str, String, String)> {
        (x != y).then(|| (f, format!("{x:?}"), format!("{y:?}")))
    }
    d("config_hash", &a.config_hash, &b.config_hash)
        .or_else(|| d("scenarios", &a.scenarios, &b.scenarios))
        .or_else(|| d("split", &a.split, &b.split))
        .or_else(|| d("seeds", &a.seeds, &b.seeds))
        .or_else(|| d("goal_radius", &a.goal_radius, &b.goal_radius))
        .or_else(|| d("timeout", &a.timeout, &b.timeout))
        .or_else(|| d("dt", &a.dt, &b.dt))
        .or_else(|| d("tasks", &a.tasks, &b.tasks))
        .or_else(|| d("movers", &a.movers, &b.movers))
}

/// Joins the finished units of `sources` into `dest` (shards of one experiment). Refuses
/// sources whose protocol differs from the destination's.
pub fn merge(dest: &Path, sources: &[PathBuf]) -> Result<usize> {
    let read = |p: &Path| -> Result<Protocol> {
        let f = p.join("protocol.json");
        let text = std::fs::read_to_string(&f).map_err(io(&f))?;
        serde_json::from_str(&text).map_err(|e| ExpError::Format {
            path: f,
            reason: e.to_string(),
        })
    };
    let mine = if dest.join("protocol.json").is_file() {
        Some(read(dest)?)
    } else {
        None
    };
    let units = dest.join("units");
    std::fs::create_dir_all(&units).map_err(io(&units))?;
    let mut copied = 0;
    for s in sources {
        let theirs = read(s)?;
        match &mine {
            Some(m) => {
                if let Some((field, theirs, ours)) = protocol_difference(&theirs, m) {
                    return Err(ExpError::ProtocolMismatch {
                        path: s.clone(),
                        what: format!("protocol differs from {}'s", dest.display()),
                        difference: format!("{field} is {theirs} there, {ours} here"),
                        advice: "not merging",
                    });
                }
            }
            None => {
                let f = dest.join("protocol.json");
                std::fs::copy(s.join("protocol.json"), &f).map_err(io(&f))?;
            }
        }
        let (from, to) = (s.join("experiment.json"), dest.join("experiment.json"));
        if from.is_file() && !to.is_file() {
            std::fs::copy(&from, &to).map_err(io(&to))?;
        }
        let dir = s.join("units");
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in rd {
            let e = e.map_err(io(&dir))?;
            let to = units.join(e.file_name());
            if !to.exists() {
                std::fs::copy(e.path(), &to).map_err(io(&to))?;
                copied += 1;
            }
        }
    }
    Ok(copied)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_is_complete_only_once_its_final_state_is_written() {
        let cfg =
            crate::config::load_with_profile(Some("smoke"), None, &[]).expect("smoke profile");
        let v = Variant {
            name: "cnn-dqn".into(),
            cfg,
        };
        let runs = std::env::temp_dir().join(format!("nav-run-complete-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&runs);
        let dir = ensure_trained(&v, &runs).expect("smoke training");
        let episodes = v.cfg.train.episodes;
        assert!(run_complete(&dir, episodes));
        // Killed after the last episode's row but before the final checkpoint: every row is
        // there and an earlier best.safetensors too, but the state is an earlier one's.
        let state = dir.join("checkpoints/state.safetensors");
        let agent = nav_agents::Agent::new(&v.cfg.model, &v.cfg.train, 1).expect("agent");
        let earlier = nav_agents::Counters {
            episode: episodes - 2,
            ..Default::default()
        };
        nav_agents::state::save(&agent, &earlier, "", &state).expect("state");
        assert!(!run_complete(&dir, episodes));
        std::fs::remove_file(&state).expect("remove");
        assert!(!run_complete(&dir, episodes));
        std::fs::remove_dir_all(&runs).expect("clean up");
    }

    fn protocol(seeds: &str, hash: &str) -> Protocol {
        serde_json::from_str(&format!(
            r#"{{"scenarios": "warehouse", "split": "train", "seeds": {seeds}, "goal_radius": 0.3,
            "collision": "c", "timeout": 60.0, "dt": 0.1, "config_hash": "{hash}",
            "commit": "abc", "tasks": 1, "movers": "reactive"}}"#
        ))
        .expect("protocol literal")
    }

    #[test]
    fn a_protocol_difference_names_the_field_and_both_values() {
        let a = protocol("[42, 43, 44]", "h1");
        let mut same = protocol("[42, 43, 44]", "h1");
        same.commit = "other".into();
        assert_eq!(protocol_difference(&a, &same), None);
        assert!(same_protocol(&a, &same));
        let more = protocol("[42, 43, 44, 45]", "h1");
        assert_eq!(
            protocol_difference(&a, &more),
            Some(("seeds", "[42, 43, 44]".into(), "[42, 43, 44, 45]".into()))
        );
        assert!(!same_protocol(&a, &more));
        let (field, ..) = protocol_difference(&a, &protocol("[42]", "h2")).expect("differs");
        assert_eq!(field, "config_hash");
        let mut three_tasks = protocol("[42, 43, 44]", "h1");
        three_tasks.tasks = 3;
        assert_eq!(
            protocol_difference(&a, &three_tasks),
            Some(("tasks", "1".into(), "3".into()))
        );
        let mut reworded = protocol("[42, 43, 44]", "h1");
        reworded.collision = "another wording".into();
        assert_eq!(protocol_difference(&a, &reworded), None);
    }
}
