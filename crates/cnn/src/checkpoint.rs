//! Checkpoints in the `safetensors` format, loadable from PyTorch with
//! `safetensors.torch.load_file`.
//!
//! Tensor names follow the model description: `layers.<i>.weight` / `layers.<i>.bias` for a
//! `conv` or `linear` layer `i`, `layers.<i>.branches.<j>.weight` / `.bias` for branch `j` of a
//! `multi_scale` layer. Shapes are PyTorch's: conv `[out, in, k, k]`, linear `[out, in]`, bias
//! `[out]`; dtype F32. The header's metadata holds `format = "nav-cnn/1"`, `model` (the model
//! description as JSON) and any caller entries (e.g. the run's config and step). Loading checks
//! the format, the description, every name and shape, and rejects truncated, corrupt or
//! mismatched files with an error naming the file, never a panic.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{CnnError, Result};
use crate::model::{ModelConfig, Network};

/// Format tag stored in the metadata.
pub const FORMAT: &str = "nav-cnn/1";

fn ck(path: &Path, reason: impl Into<String>) -> CnnError {
    CnnError::Checkpoint {
        path: path.into(),
        reason: reason.into(),
    }
}

/// Serialises `net`'s parameters with `extra` metadata entries into safetensors bytes.
pub fn to_bytes(net: &Network, extra: &[(&str, String)]) -> Vec<u8> {
    let mut bytes: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    net.visit_params(|_, name, shape, w| {
        let mut b = Vec::with_capacity(w.len() * 4);
        for v in w {
            b.extend_from_slice(&v.to_le_bytes());
        }
        bytes.push((name.to_string(), shape.to_vec(), b));
    });
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b)
                    .expect("shape matches data by construction"),
            )
        })
        .collect();
    let mut meta: HashMap<String, String> = HashMap::new();
    meta.insert("format".into(), FORMAT.into());
    meta.insert(
        "model".into(),
        serde_json::to_string(net.config()).expect("model config serialises"),
    );
    for (k, v) in extra {
        meta.insert((*k).into(), v.clone());
    }
    let mut bytes = safetensors::tensor::serialize(views, Some(meta))
        .expect("in-memory serialisation cannot fail");
    canonical_header(&mut bytes);
    bytes
}

/// Rewrites a serialised safetensors file's JSON header with its keys (tensor names and the
/// `__metadata__` entries) in sorted order, so that the same tensors and metadata always give
/// the same bytes (the `safetensors` crate writes the metadata map in `HashMap` order, which
/// changes from process to process). The header keeps its length (same entries, other
/// order; the padding is refilled with spaces), so the tensor data does not move. A buffer
/// that is not a safetensors file is left as it is.
pub fn canonical_header(bytes: &mut [u8]) {
    use std::collections::BTreeMap;
    let Some(n) = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
    else {
        return;
    };
    let Some(header) = bytes.get(8..8 + n) else {
        return;
    };
    let Ok(map) = serde_json::from_slice::<BTreeMap<String, serde_json::Value>>(header) else {
        return;
    };
    let mut text = String::from("{");
    for (i, (k, v)) in map.iter().enumerate() {
        let v = match v.as_object() {
            Some(o) if k == "__metadata__" => {
                let inner: BTreeMap<&String, &serde_json::Value> = o.iter().collect();
                serde_json::to_string(&inner)
            }
            _ => serde_json::to_string(v),
        };
        let (Ok(key), Ok(v)) = (serde_json::to_string(k), v) else {
            return;
        };
        if i > 0 {
            text.push(',');
        }
        text.push_str(&key);
        text.push(':');
        text.push_str(&v);
    }
    text.push('}');
    if text.len() > n {
        return;
    }
    let out = &mut bytes[8..8 + n];
    out[..text.len()].copy_from_slice(text.as_bytes());
    out[text.len()..].fill(b' ');
}

/// Writes a checkpoint atomically (temporary file, then rename), so a crash mid-write never
/// leaves a truncated file under `path`.
pub fn save(net: &Network, path: &Path, extra: &[(&str, String)]) -> Result<()> {
    let bytes = to_bytes(net, extra);
    nav_core::write_atomic(path, &bytes)
        .map_err(|nav_core::WriteError { path, err }| CnnError::Io { path, err })
}

/// A loaded checkpoint: the network and the metadata entries.
#[derive(Debug)]
pub struct Checkpoint {
    /// The network, built from the stored description and filled with the stored values.
    pub network: Network,
    /// All metadata entries (including `format` and `model`).
    pub metadata: HashMap<String, String>,
}

/// Parses checkpoint bytes; `path` names the file in errors.
pub fn from_bytes(bytes: &[u8], path: &Path, seed_for_build: u64) -> Result<Checkpoint> {
    let (_, meta) = SafeTensors::read_metadata(bytes)
        .map_err(|e| ck(path, format!("not a safetensors file: {e}")))?;
    let metadata = meta.metadata().clone().unwrap_or_default();
    match metadata.get("format") {
        Some(f) if f == FORMAT => {}
        Some(f) => return Err(ck(path, format!("format `{f}`, expected `{FORMAT}`"))),
        None => return Err(ck(path, "no `format` metadata: not a nav-cnn checkpoint")),
    }
    let model = metadata
        .get("model")
        .ok_or_else(|| ck(path, "no `model` metadata"))?;
    let cfg: ModelConfig =
        serde_json::from_str(model).map_err(|e| ck(path, format!("model description: {e}")))?;
    cfg.validate("model")
        .map_err(|e| ck(path, format!("stored model description is invalid: {e}")))?;
    let mut network = Network::new(&cfg, seed_for_build)?;
    fill(&mut network, bytes, path)?;
    Ok(Checkpoint { network, metadata })
}

/// Loads a checkpoint file.
pub fn load(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|err| CnnError::Io {
        path: path.into(),
        err,
    })?;
    from_bytes(&bytes, path, 0)
}

/// Loads a checkpoint into an existing network, which must have the same description.
pub fn load_into(net: &mut Network, path: &Path) -> Result<HashMap<String, String>> {
    let bytes = std::fs::read(path).map_err(|err| CnnError::Io {
        path: path.into(),
        err,
    })?;
    let c = from_bytes(&bytes, path, 0)?;
    if c.network.config() != net.config() {
        return Err(ck(
            path,
            "the stored model description differs from the configured model",
        ));
    }
    fill(net, &bytes, path)?;
    Ok(c.metadata)
}

fn fill(net: &mut Network, bytes: &[u8], path: &Path) -> Result<()> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| ck(path, format!("corrupt: {e}")))?;
    let specs = net.param_specs();
    let expected: std::collections::HashSet<&str> = specs.iter().map(|(n, _)| n.as_str()).collect();
    for name in st.names() {
        if !expected.contains(name) {
            return Err(ck(path, format!("unexpected tensor `{name}`")));
        }
    }
    for (k, (name, shape)) in specs.iter().enumerate() {
        let t = st
            .tensor(name)
            .map_err(|_| ck(path, format!("missing tensor `{name}`")))?;
        if t.dtype() != Dtype::F32 {
            return Err(ck(
                path,
                format!("tensor `{name}` is {:?}, expected F32", t.dtype()),
            ));
        }
        if t.shape() != shape.as_slice() {
            return Err(ck(
                path,
                format!(
                    "tensor `{name}` has shape {:?}, expected {shape:?}",
                    t.shape()
                ),
            ));
        }
        let vals: Vec<f32> = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Some(i) = vals.iter().position(|v| !v.is_finite()) {
            return Err(ck(
                path,
                format!("tensor `{name}` holds a non-finite value at {i}"),
            ));
        }
        net.set_param(k, &vals);
    }
    Ok(())
}
