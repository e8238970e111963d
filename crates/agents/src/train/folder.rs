//! The run folder on disk: creating or resuming it (the configuration a resumed run must
//! share), `invocations.csv`, the replay buffer files and appending to the CSV logs.

use std::io::Write;
use std::path::{Path, PathBuf};

use nav_sim::AUX_LEN;

use crate::config::TrainConfig;
use crate::error::{AgentError, Result, io_err};
use crate::lock::FolderLock;
use crate::replay::{ObsCodec, ReplayBuffer};
use crate::state::Counters;

/// Header of `invocations.csv`.
pub const INVOCATIONS_HEADER: &str = "started_unix_s,nav_version,kernels_isa,threads,from_episode";

/// Appends this invocation's row to `invocations.csv` (created with its header if missing, as
/// in run folders older than the file) and returns the instruction-set level of the run's
/// previous invocation when it differs from this one's.
pub(super) fn record_invocation(path: &Path, from_episode: u64) -> Result<Option<String>> {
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

/// Writes the replay buffer through a temporary file and a rename.
/// Writes the checkpoint after episode `c.episode`: `checkpoints/epNNNNN.safetensors` and
/// `policy.safetensors` (the policy network `net`), `best.safetensors` too when the run does not
/// validate; then, with `train.save_replay`, the replay buffer under its episode's name, the
/// resumable state (`save_state`, which points at that buffer by episode) and the removal of
/// older buffers, in that order, so that a crash in between leaves the previous state with its
/// own buffer.
#[allow(clippy::too_many_arguments)]
pub(super) fn save_checkpoint(
    files: &RunFiles,
    out: &Path,
    net: &nav_cnn::Network,
    meta: &[(&str, String)],
    t: &TrainConfig,
    buffer: &ReplayBuffer,
    c: &Counters,
    save_state: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    let p = files
        .ckpt_dir
        .join(format!("ep{:05}.safetensors", c.episode));
    nav_cnn::checkpoint::save(net, &p, meta)?;
    nav_cnn::checkpoint::save(net, &out.join("policy.safetensors"), meta)?;
    if t.eval_every == 0 {
        nav_cnn::checkpoint::save(net, &out.join("best.safetensors"), meta)?;
    }
    if t.save_replay {
        let path = files.replay(c.episode);
        write_replay(buffer, c.env_steps, &path)?;
        save_state(&files.state)?;
        remove_old_replays(&files.ckpt_dir, &path)?;
    } else {
        save_state(&files.state)?;
    }
    Ok(())
}

pub(super) fn write_replay(buffer: &ReplayBuffer, tag: u64, path: &Path) -> Result<()> {
    Ok(nav_core::write_atomic_with(path, |mut w| {
        buffer.write_to(tag, &mut w)
    })?)
}

/// Removes every `replay-ep*.bin` in `dir` but `keep`.
pub(super) fn remove_old_replays(dir: &Path, keep: &Path) -> Result<()> {
    for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let p = e.map_err(io_err(dir))?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p != keep && name.starts_with("replay-ep") && name.ends_with(".bin") {
            std::fs::remove_file(&p).map_err(io_err(&p))?;
        }
    }
    Ok(())
}

pub(super) fn append_line(path: &Path, line: &str) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(io_err(path))?;
    writeln!(f, "{line}").map_err(io_err(path))
}

/// Keeps the header and the rows whose first field (the episode) is below `episodes`.
pub(super) fn truncate_csv(
    path: &Path,
    header: &str,
    episodes: u64,
    inclusive: bool,
) -> Result<()> {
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
pub(super) fn training_values(config: &str) -> std::result::Result<toml::Table, toml::de::Error> {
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
pub(super) fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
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

/// The files of a run folder.
pub(super) struct RunFiles {
    /// `checkpoints/`.
    pub ckpt_dir: PathBuf,
    /// `checkpoints/state.safetensors`, the resumable state.
    pub state: PathBuf,
    /// `metrics.csv`.
    pub metrics: PathBuf,
    /// `eval.csv`.
    pub eval: PathBuf,
    /// `config.toml`.
    pub config: PathBuf,
    /// `invocations.csv`.
    pub invocations: PathBuf,
}

impl RunFiles {
    pub(super) fn new(out: &Path) -> Self {
        let ckpt_dir = out.join("checkpoints");
        Self {
            state: ckpt_dir.join("state.safetensors"),
            ckpt_dir,
            metrics: out.join("metrics.csv"),
            eval: out.join("eval.csv"),
            config: out.join("config.toml"),
            invocations: out.join("invocations.csv"),
        }
    }

    /// The replay buffer saved at the checkpoint of `episode`.
    pub(super) fn replay(&self, episode: u64) -> PathBuf {
        self.ckpt_dir.join(format!("replay-ep{episode:05}.bin"))
    }
}

/// Starts a run in `out` or, with `resume`, loads the agent and the counters from its state
/// with `load` (the state must have been written under the same training configuration) and
/// cuts the CSV logs (of these headers) back to them; then writes `config.toml` and this
/// invocation's row. Returns the counters the run continues from and the folder's lock (one
/// writer per run folder; hold it while training).
pub(super) fn open(
    files: &RunFiles,
    out: &Path,
    config_toml: &str,
    resume: bool,
    load: impl FnOnce(&Path) -> Result<(Counters, String)>,
    (metrics_header, eval_header): (&str, &str),
) -> Result<(Counters, FolderLock)> {
    if resume && !files.state.exists() {
        return Err(AgentError::State {
            path: out.into(),
            reason: "no checkpoints/state.safetensors: nothing to resume".into(),
        });
    }
    let lock = FolderLock::acquire(out)?;
    let (metrics_path, eval_path, state_path) = (&files.metrics, &files.eval, &files.state);
    let mut c = Counters {
        best_sr: -1.0,
        ..Default::default()
    };
    if resume {
        let (loaded, stored_cfg) = load(state_path)?;
        let values = |text: &str, whose: &str| {
            training_values(text).map_err(|e| AgentError::State {
                path: state_path.clone(),
                reason: format!("{whose} configuration is not valid TOML: {e}"),
            })
        };
        let (then, now) = (
            values(&stored_cfg, "the stored")?,
            values(config_toml, "the current")?,
        );
        if let Some(key) = first_difference(&then, &now, "") {
            return Err(AgentError::State {
                path: state_path.clone(),
                reason: format!(
                    "the checkpoint was written under another configuration: `{key}` differs (only train.episodes, train.save_replay and train.checkpoint_every may change on resume)"
                ),
            });
        }
        c = loaded;
        truncate_csv(metrics_path, metrics_header, c.episode, false)?;
        truncate_csv(eval_path, eval_header, c.episode, true)?;
    } else {
        if state_path.exists() || metrics_path.exists() {
            return Err(AgentError::State {
                path: out.into(),
                reason: "the folder already holds a run: use --resume to continue it or choose another --out".into(),
            });
        }
        std::fs::create_dir_all(&files.ckpt_dir).map_err(io_err(&files.ckpt_dir))?;
        std::fs::write(metrics_path, format!("{metrics_header}\n"))
            .map_err(io_err(metrics_path))?;
        std::fs::write(eval_path, format!("{eval_header}\n")).map_err(io_err(eval_path))?;
    }
    std::fs::write(&files.config, config_toml).map_err(io_err(&files.config))?;
    if let Some(before) = record_invocation(&files.invocations, c.episode)? {
        tracing::warn!(
            "{} was trained with {before} kernels and is resumed with {} ones: the result will not equal an uninterrupted run's on either",
            out.display(),
            nav_cnn::simd::isa().name()
        );
    }

    Ok((c, lock))
}

/// The replay buffer a run continues with: on resume with `train.save_replay`, the one saved at
/// the checkpoint (its tag must be the state's env step), else an empty one (warned about on a
/// resume, since the run then departs from the uninterrupted one).
pub(super) fn replay_buffer(
    files: &RunFiles,
    resume: bool,
    c: &Counters,
    codec: ObsCodec,
    t: &TrainConfig,
) -> Result<ReplayBuffer> {
    let saved = files.replay(c.episode);
    Ok(if resume && t.save_replay && saved.is_file() {
        let bad = |reason: String| AgentError::State {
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
