//! The training state file `checkpoints/state.safetensors`: online and target parameters, Adam
//! moments and the loop's counters, so `nav train --resume` continues where the last
//! checkpoint left off. Tensors: `online.<name>`, `target.<name>` (names as in nav-cnn
//! checkpoints), `adam.m.<k>`, `adam.v.<k>` (k = parameter tensor index); metadata: `format =
//! "nav-dqn-state/1"`, `model` (JSON description), `counters` (JSON [`Counters`]) and
//! `config` (the run's resolved configuration). The replay buffer goes beside it, into
//! `checkpoints/replay-epNNNNN.bin` ([`crate::ReplayBuffer::write_to`], tagged with the env-step
//! count; `train.save_replay`), so a resumed run repeats the uninterrupted one bit for bit:
//! every other random stream is derived from the seed and the counters.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::agent::Agent;
use crate::error::{AgentError, Result, io_err};

/// Format tag of the state file (named when the crate was `nav-dqn`, and kept so that states
/// saved before the rename still resume).
pub const STATE_FORMAT: &str = "nav-dqn-state/1";

/// Where the training loop is.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    /// Episodes finished (the next episode's index).
    pub episode: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Gradient steps taken.
    pub grad_steps: u64,
    /// Best validation success rate so far (−1: none yet).
    pub best_sr: f64,
    /// The best score's second success rate (`train.best_by = "unshielded"`: the shielded
    /// one; else 0, and not written).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub best_sr2: f64,
    /// Mean validation return at the best success rate.
    pub best_return: f64,
    /// Episode after which the best validation was measured.
    pub best_episode: u64,
    /// Training wall time so far, seconds.
    pub wall_s: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn bytes_of(v: &[f32]) -> Vec<u8> {
    let mut b = Vec::with_capacity(v.len() * 4);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b
}

fn st_err(path: &Path, reason: impl Into<String>) -> AgentError {
    AgentError::State {
        path: path.into(),
        reason: reason.into(),
    }
}

/// Writes the state atomically (temporary file, then rename).
pub fn save(agent: &Agent, counters: &Counters, config: &str, path: &Path) -> Result<()> {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    agent.online.visit_params(|_, name, shape, w| {
        tensors.push((format!("online.{name}"), shape.to_vec(), bytes_of(w)));
    });
    agent.target.visit_params(|_, name, shape, w| {
        tensors.push((format!("target.{name}"), shape.to_vec(), bytes_of(w)));
    });
    for (k, (m, v)) in agent.adam.m.iter().zip(&agent.adam.v).enumerate() {
        tensors.push((format!("adam.m.{k}"), vec![m.len()], bytes_of(m)));
        tensors.push((format!("adam.v.{k}"), vec![v.len()], bytes_of(v)));
    }
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).expect("shape matches data"),
            )
        })
        .collect();
    let mut meta = HashMap::new();
    meta.insert("format".to_string(), STATE_FORMAT.to_string());
    meta.insert(
        "model".to_string(),
        serde_json::to_string(agent.online.config()).expect("model config serialises"),
    );
    meta.insert(
        "counters".to_string(),
        serde_json::to_string(counters).expect("counters serialise"),
    );
    meta.insert("adam_step".to_string(), agent.adam.step.to_string());
    meta.insert("config".to_string(), config.to_string());
    let mut bytes = safetensors::tensor::serialize(views, Some(meta))
        .map_err(|e| st_err(path, format!("serialising: {e}")))?;
    nav_cnn::checkpoint::canonical_header(&mut bytes);
    Ok(nav_core::write_atomic(path, &bytes)?)
}

fn read_f32(st: &SafeTensors<'_>, name: &str, shape: &[usize], path: &Path) -> Result<Vec<f32>> {
    let t = st
        .tensor(name)
        .map_err(|_| st_err(path, format!("tensor `{name}` is missing")))?;
    if t.dtype() != Dtype::F32 {
        return Err(st_err(
            path,
            format!("tensor `{name}` is {:?}, expected F32", t.dtype()),
        ));
    }
    if t.shape() != shape {
        return Err(st_err(
            path,
            format!(
                "tensor `{name}` has shape {:?}, expected {shape:?}",
                t.shape()
            ),
        ));
    }
    let v: Vec<f32> = t
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(st_err(
            path,
            format!("tensor `{name}` holds NaN or infinity"),
        ));
    }
    Ok(v)
}

/// The counters stored in a training state, read from its header alone (no tensors): how far
/// the run that wrote it had got. The state is written last at each checkpoint, so a run whose
/// state has `episode` equal to `train.episodes` finished everything, its final validation and
/// `best.safetensors` included.
pub fn stored_counters(path: &Path) -> Result<Counters> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(io_err(path))?;
    let mut len = [0u8; 8];
    f.read_exact(&mut len).map_err(io_err(path))?;
    let n = u64::from_le_bytes(len);
    if n > 100_000_000 {
        return Err(st_err(
            path,
            format!("a header of {n} bytes: not a training state"),
        ));
    }
    let mut header = vec![0u8; n as usize];
    f.read_exact(&mut header).map_err(io_err(path))?;
    let v: serde_json::Value = serde_json::from_slice(&header)
        .map_err(|e| st_err(path, format!("not a valid safetensors header: {e}")))?;
    let meta = &v["__metadata__"];
    if meta["format"].as_str() != Some(STATE_FORMAT) {
        return Err(st_err(
            path,
            "no nav-agents training-state `format` metadata",
        ));
    }
    let counters = meta["counters"]
        .as_str()
        .ok_or_else(|| st_err(path, "no `counters` metadata"))?;
    serde_json::from_str(counters).map_err(|e| st_err(path, format!("counters: {e}")))
}

/// Loads the state into `agent` (whose model must match) and returns the counters and the
/// stored configuration text.
pub fn load(agent: &mut Agent, path: &Path) -> Result<(Counters, String)> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let st = SafeTensors::deserialize(&bytes)
        .map_err(|e| st_err(path, format!("not a valid safetensors file: {e}")))?;
    let (_, meta) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| st_err(path, format!("not a valid safetensors file: {e}")))?;
    let meta = meta.metadata().clone().unwrap_or_default();
    match meta.get("format") {
        Some(f) if f == STATE_FORMAT => {}
        Some(f) => {
            return Err(st_err(
                path,
                format!("format `{f}`, expected `{STATE_FORMAT}`"),
            ));
        }
        None => {
            return Err(st_err(
                path,
                "no `format` metadata: not a nav-agents training state",
            ));
        }
    }
    let model: nav_cnn::ModelConfig = serde_json::from_str(
        meta.get("model")
            .ok_or_else(|| st_err(path, "no `model` metadata"))?,
    )
    .map_err(|e| st_err(path, format!("model description: {e}")))?;
    if &model != agent.online.config() {
        return Err(st_err(
            path,
            "the stored model differs from the configured model",
        ));
    }
    let counters: Counters = serde_json::from_str(
        meta.get("counters")
            .ok_or_else(|| st_err(path, "no `counters` metadata"))?,
    )
    .map_err(|e| st_err(path, format!("counters: {e}")))?;
    let adam_step: u64 = meta
        .get("adam_step")
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| st_err(path, "missing or malformed `adam_step`"))?;
    let config = meta.get("config").cloned().unwrap_or_default();
    let specs = agent.online.param_specs();
    for (k, (name, shape)) in specs.iter().enumerate() {
        let w = read_f32(&st, &format!("online.{name}"), shape, path)?;
        agent.online.set_param(k, &w);
        let w = read_f32(&st, &format!("target.{name}"), shape, path)?;
        agent.target.set_param(k, &w);
        let n = agent.adam.m[k].len();
        agent.adam.m[k] = read_f32(&st, &format!("adam.m.{k}"), &[n], path)?;
        agent.adam.v[k] = read_f32(&st, &format!("adam.v.{k}"), &[n], path)?;
    }
    agent.adam.step = adam_step;
    agent.sync_replicas();
    Ok((counters, config))
}
