//! The training state file `checkpoints/state.safetensors`: online and target parameters, Adam
//! moments and the loop's counters, so `nav train --resume` continues where the last
//! checkpoint left off. Tensors: `online.<name>`, `target.<name>` (names as in nav-cnn
//! checkpoints), `adam.m.<k>`, `adam.v.<k>` (k = parameter tensor index); metadata: `format =
//! "nav-dqn-state/1"`, `model` (JSON description), `counters` (JSON [`Counters`]) and
//! `config` (the run's resolved configuration). The replay buffer goes beside it, into
//! `checkpoints/replay-epNNNNN.bin` ([`crate::ReplayBuffer::write_to`], tagged with the env-step
//! count; `train.save_replay`), so a resumed run repeats the uninterrupted one bit for bit:
//! every other random stream is derived from the seed and the counters.
//!
//! A soft actor-critic's state ([`save_sac`], [`load_sac`]; `format = "nav-sac-state/1"`)
//! holds `actor.<name>`, `critic0.<name>`, `critic1.<name>`, `target0.<name>`,
//! `target1.<name>`, the moments of its four optimisers (`adam_actor`, `adam_critic0`,
//! `adam_critic1`, `adam_alpha`, as `<optimiser>.m.<k>` and `<optimiser>.v.<k>`, each with a
//! `<optimiser>_step` metadata entry) and `log_alpha` (one value); the model metadata is the
//! actor's description.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use nav_cnn::{Adam, Network};

use crate::agent::Agent;
use crate::error::{AgentError, Result, io_err};
use crate::sac::Sac;

/// Format tag of the state file (named when the crate was `nav-dqn`, and kept so that states
/// saved before the rename still resume).
pub const STATE_FORMAT: &str = "nav-dqn-state/1";

/// Format tag of a soft actor-critic's state file.
pub const SAC_STATE_FORMAT: &str = "nav-sac-state/1";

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

/// The tensors of a state: networks and optimisers under their prefixes, and loose vectors.
struct Parts<'a> {
    nets: Vec<(&'static str, &'a Network)>,
    adams: Vec<(&'static str, &'a Adam)>,
    vectors: Vec<(&'static str, Vec<f32>)>,
}

fn dqn_parts(agent: &Agent) -> Parts<'_> {
    Parts {
        nets: vec![("online", &agent.online), ("target", &agent.target)],
        adams: vec![("adam", &agent.adam)],
        vectors: Vec::new(),
    }
}

fn sac_parts(sac: &Sac) -> Parts<'_> {
    Parts {
        nets: vec![
            ("actor", &sac.actor),
            ("critic0", &sac.critics[0]),
            ("critic1", &sac.critics[1]),
            ("target0", &sac.targets[0]),
            ("target1", &sac.targets[1]),
        ],
        adams: vec![
            ("adam_actor", &sac.adam_actor),
            ("adam_critic0", &sac.adam_critics[0]),
            ("adam_critic1", &sac.adam_critics[1]),
            ("adam_alpha", &sac.adam_alpha),
        ],
        vectors: vec![("log_alpha", vec![sac.log_alpha])],
    }
}

/// Writes the state atomically (temporary file, then rename).
pub fn save(agent: &Agent, counters: &Counters, config: &str, path: &Path) -> Result<()> {
    write_state(
        &dqn_parts(agent),
        STATE_FORMAT,
        agent.online.config(),
        counters,
        config,
        path,
    )
}

/// Writes a soft actor-critic's state atomically (temporary file, then rename).
pub fn save_sac(sac: &Sac, counters: &Counters, config: &str, path: &Path) -> Result<()> {
    write_state(
        &sac_parts(sac),
        SAC_STATE_FORMAT,
        sac.actor.config(),
        counters,
        config,
        path,
    )
}

fn write_state(
    parts: &Parts<'_>,
    format: &str,
    model: &nav_cnn::ModelConfig,
    counters: &Counters,
    config: &str,
    path: &Path,
) -> Result<()> {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (prefix, net) in &parts.nets {
        net.visit_params(|_, name, shape, w| {
            tensors.push((format!("{prefix}.{name}"), shape.to_vec(), bytes_of(w)));
        });
    }
    for (prefix, adam) in &parts.adams {
        for (k, (m, v)) in adam.m.iter().zip(&adam.v).enumerate() {
            tensors.push((format!("{prefix}.m.{k}"), vec![m.len()], bytes_of(m)));
            tensors.push((format!("{prefix}.v.{k}"), vec![v.len()], bytes_of(v)));
        }
    }
    for (name, v) in &parts.vectors {
        tensors.push((name.to_string(), vec![v.len()], bytes_of(v)));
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
    meta.insert("format".to_string(), format.to_string());
    meta.insert(
        "model".to_string(),
        serde_json::to_string(model).expect("model config serialises"),
    );
    meta.insert(
        "counters".to_string(),
        serde_json::to_string(counters).expect("counters serialise"),
    );
    for (prefix, adam) in &parts.adams {
        meta.insert(format!("{prefix}_step"), adam.step.to_string());
    }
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
    if !matches!(
        meta["format"].as_str(),
        Some(STATE_FORMAT | SAC_STATE_FORMAT)
    ) {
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
    let model = agent.online.config().clone();
    let Agent {
        online,
        target,
        adam,
        ..
    } = agent;
    let out = read_state(
        STATE_FORMAT,
        &model,
        &mut [("online", online), ("target", target)],
        &mut [("adam", adam)],
        &mut [],
        path,
    )?;
    agent.sync_replicas();
    Ok(out)
}

/// Loads a soft actor-critic's state into `sac` (whose actor model must match) and returns the
/// counters and the stored configuration text.
pub fn load_sac(sac: &mut Sac, path: &Path) -> Result<(Counters, String)> {
    let model = sac.actor.config().clone();
    let mut log_alpha = vec![0.0f32];
    let [c0, c1] = &mut sac.critics;
    let [t0, t1] = &mut sac.targets;
    let [a0, a1] = &mut sac.adam_critics;
    let out = read_state(
        SAC_STATE_FORMAT,
        &model,
        &mut [
            ("actor", &mut sac.actor),
            ("critic0", c0),
            ("critic1", c1),
            ("target0", t0),
            ("target1", t1),
        ],
        &mut [
            ("adam_actor", &mut sac.adam_actor),
            ("adam_critic0", a0),
            ("adam_critic1", a1),
            ("adam_alpha", &mut sac.adam_alpha),
        ],
        &mut [("log_alpha", &mut log_alpha)],
        path,
    )?;
    sac.log_alpha = log_alpha[0];
    Ok(out)
}

type NetSlot<'a> = (&'static str, &'a mut Network);
type AdamSlot<'a> = (&'static str, &'a mut Adam);
type VecSlot<'a> = (&'static str, &'a mut Vec<f32>);

fn read_state(
    format: &str,
    model: &nav_cnn::ModelConfig,
    nets: &mut [NetSlot<'_>],
    adams: &mut [AdamSlot<'_>],
    vectors: &mut [VecSlot<'_>],
    path: &Path,
) -> Result<(Counters, String)> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let st = SafeTensors::deserialize(&bytes)
        .map_err(|e| st_err(path, format!("not a valid safetensors file: {e}")))?;
    let (_, meta) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| st_err(path, format!("not a valid safetensors file: {e}")))?;
    let meta = meta.metadata().clone().unwrap_or_default();
    match meta.get("format") {
        Some(f) if f == format => {}
        Some(f) => {
            return Err(st_err(
                path,
                format!("format `{f}`, expected `{format}` (a state of another agent?)"),
            ));
        }
        None => {
            return Err(st_err(
                path,
                "no `format` metadata: not a nav-agents training state",
            ));
        }
    }
    let stored: nav_cnn::ModelConfig = serde_json::from_str(
        meta.get("model")
            .ok_or_else(|| st_err(path, "no `model` metadata"))?,
    )
    .map_err(|e| st_err(path, format!("model description: {e}")))?;
    if &stored != model {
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
    let config = meta.get("config").cloned().unwrap_or_default();
    // Everything is read before anything is replaced, so a damaged file leaves the agent as
    // it was.
    let mut net_values = Vec::new();
    for (prefix, net) in nets.iter() {
        let mut ws = Vec::new();
        for (name, shape) in net.param_specs() {
            ws.push(read_f32(&st, &format!("{prefix}.{name}"), &shape, path)?);
        }
        net_values.push(ws);
    }
    let mut adam_values = Vec::new();
    for (prefix, adam) in adams.iter() {
        let step: u64 = meta
            .get(&format!("{prefix}_step"))
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| st_err(path, format!("missing or malformed `{prefix}_step`")))?;
        let mut mv = Vec::new();
        for (k, m) in adam.m.iter().enumerate() {
            let n = m.len();
            mv.push((
                read_f32(&st, &format!("{prefix}.m.{k}"), &[n], path)?,
                read_f32(&st, &format!("{prefix}.v.{k}"), &[n], path)?,
            ));
        }
        adam_values.push((step, mv));
    }
    let mut vec_values = Vec::new();
    for (name, v) in vectors.iter() {
        vec_values.push(read_f32(&st, name, &[v.len()], path)?);
    }
    for ((_, net), ws) in nets.iter_mut().zip(net_values) {
        for (k, w) in ws.iter().enumerate() {
            net.set_param(k, w);
        }
    }
    for ((_, adam), (step, mv)) in adams.iter_mut().zip(adam_values) {
        adam.step = step;
        for (k, (m, v)) in mv.into_iter().enumerate() {
            adam.m[k] = m;
            adam.v[k] = v;
        }
    }
    for ((_, v), x) in vectors.iter_mut().zip(vec_values) {
        **v = x;
    }
    Ok((counters, config))
}
