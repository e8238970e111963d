//! ONNX export (`nav export`, `Network::to_onnx`): the graph's structure checked in Rust, and
//! its numbers checked in ONNX Runtime against nav-cnn on random and real observations
//! (`scripts/onnx_check.py` in the venv of `scripts/onnx-venv.sh`; skipped with a notice when
//! that venv is absent, required when `NAV_REQUIRE_ONNX=1`, as in CI).

// Test code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use nav_cnn::onnx::proto::ModelProto;
use nav_cnn::{ModelConfig, Network};
use nav_sim::{Environment, NavEnv, ScenarioSpec};
use prost::Message;

/// A small model with every layer kind (`AUX`: the number of low-dimensional inputs).
const EVERY_OP: &str = r#"
input = [2, 9, 8]
aux_inputs = AUX
init = "xavier"
layers = [
  { kind = "multi_scale", branches = [{ out = 2, kernel = 3, stride = 1, padding = 1 }, { out = 3, kernel = 5, stride = 1, padding = 2 }] },
  { kind = "max_pool", kernel = 2, stride = 2 },
  { kind = "relu" },
  { kind = "conv", out = 3, kernel = 3, stride = 2, padding = 1 },
  { kind = "relu" },
  { kind = "flatten" },
  { kind = "linear", out = 6 },
  { kind = "relu" },
  { kind = "linear", out = 4 },
]
"#;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn policy() -> Network {
    nav_cnn::checkpoint::load(&root().join("policies/cnn-dqn.safetensors"))
        .unwrap()
        .network
}

fn shipped(name: &str) -> Network {
    let cfg = nav_experiments::suite::shipped_model(name).unwrap();
    Network::new(&cfg, 7).unwrap()
}

fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        })
        .collect()
}

/// Observations of the default policy's own environment: warehouse test layout 400, every
/// 10th step of a fixed action sequence.
fn real_observations(n: usize) -> (Vec<f32>, Vec<f32>) {
    let cfg = nav_experiments::config::Config::embedded_default().unwrap();
    let mut env = NavEnv::new(
        cfg.sim.clone(),
        ScenarioSpec::load("warehouse").unwrap(),
        cfg.lidar,
        cfg.local_map.clone(),
    )
    .unwrap();
    env.reset(400).unwrap();
    let (mut maps, mut aux) = (Vec::new(), Vec::new());
    for k in 0..n * 10 {
        if k % 10 == 0 {
            maps.extend_from_slice(env.obs_map());
            aux.extend_from_slice(env.obs_aux());
        }
        let s = env.step((k * 7 + 3) % env.num_actions());
        if s.terminated || s.truncated {
            env.reset(401 + k as u64).unwrap();
        }
    }
    (maps, aux)
}

#[test]
fn the_graph_is_standard_onnx_with_every_parameter_and_the_named_inputs() {
    let net = policy();
    let bytes = net.to_onnx_bytes("test");
    let m = ModelProto::decode(bytes.as_slice()).unwrap();
    assert_eq!(m.opset_import[0].version, 17);
    assert_eq!(m.opset_import[0].domain, "");
    let g = m.graph.unwrap();
    let names: Vec<&str> = g.input.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["map", "state"]);
    assert_eq!(g.output[0].name, "q");
    let dims = |v: &nav_cnn::onnx::proto::ValueInfoProto| -> Vec<Option<i64>> {
        let t = v.r#type.as_ref().unwrap().tensor_type.as_ref().unwrap();
        t.shape
            .as_ref()
            .unwrap()
            .dim
            .iter()
            .map(|d| d.dim_value)
            .collect()
    };
    assert_eq!(dims(&g.input[0]), [None, Some(4), Some(64), Some(64)]);
    assert_eq!(dims(&g.input[1]), [None, Some(5)]);
    assert_eq!(dims(&g.output[0]), [None, Some(15)]);
    // Every parameter tensor, bit for bit.
    let mut params = Vec::new();
    net.visit_params(|_, name, shape, w| {
        params.push((name.to_string(), shape.to_vec(), w.to_vec()))
    });
    assert_eq!(g.initializer.len(), params.len());
    for (t, (name, shape, w)) in g.initializer.iter().zip(&params) {
        assert_eq!(&t.name, name);
        assert_eq!(t.dims, shape.iter().map(|&d| d as i64).collect::<Vec<_>>());
        let back: Vec<f32> = t
            .raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(&back, w, "{name}");
    }
    // The default network: the multi-scale block (two branch convolutions concatenated, one
    // ReLU), two strided convolutions, the features joined with the state, two linear layers.
    let ops: Vec<&str> = g.node.iter().map(|n| n.op_type.as_str()).collect();
    assert_eq!(
        ops,
        [
            "Conv", "Conv", "Concat", "Relu", "Conv", "Relu", "Conv", "Relu", "Flatten", "Concat",
            "Gemm", "Relu", "Gemm"
        ]
    );
    // Every node input is a graph input, a parameter or an earlier node's output.
    let mut known: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    known.extend(g.initializer.iter().map(|t| t.name.clone()));
    for n in &g.node {
        for i in &n.input {
            assert!(known.contains(i), "{} reads {i} before it exists", n.name);
        }
        known.extend(n.output.iter().cloned());
    }
    assert!(known.contains(&"q".to_string()));
}

/// What is exported: the Q-network (output `q`) or an actor's squashed mean action (output
/// `command` = offset + scale·tanh(first outputs)).
#[derive(Clone, Copy)]
enum Export<'a> {
    Q,
    Squashed { scale: &'a [f32], offset: &'a [f32] },
}

impl Export<'_> {
    fn bytes(&self, net: &Network) -> Vec<u8> {
        match self {
            Export::Q => net.to_onnx_bytes("test"),
            Export::Squashed { scale, offset } => net.to_onnx_squashed_bytes("test", scale, offset),
        }
    }

    fn output(&self) -> &'static str {
        match self {
            Export::Q => "q",
            Export::Squashed { .. } => "command",
        }
    }

    /// nav-cnn's values of the output for a batch (the squash as `SacPolicy` computes it).
    fn want(&self, net: &mut Network, map: &[f32], aux: &[f32], batch: usize) -> (Vec<f32>, usize) {
        let out = net.forward(map, aux, batch).to_vec();
        match self {
            Export::Q => (out, net.output_len()),
            Export::Squashed { scale, offset } => {
                let (d, row) = (scale.len(), net.output_len());
                let mut y = vec![0.0; d];
                let mut cmd = Vec::new();
                for r in out.chunks_exact(row) {
                    nav_cnn::squash::mean_action(&r[..d], &mut y);
                    cmd.extend((0..d).map(|i| scale[i] * y[i] + offset[i]));
                }
                (cmd, d)
            }
        }
    }
}

/// One case for the Python check: inputs and nav-cnn's outputs.
fn write_case(
    dir: &Path,
    name: &str,
    export: Export<'_>,
    net: &mut Network,
    map: &[f32],
    aux: &[f32],
    batch: usize,
) -> serde_json::Value {
    let (want, len) = export.want(net, map, aux, batch);
    let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(dir.join(format!("{name}.map.f32")), f32s(map)).unwrap();
    std::fs::write(dir.join(format!("{name}.state.f32")), f32s(aux)).unwrap();
    std::fs::write(dir.join(format!("{name}.out.f32")), f32s(&want)).unwrap();
    let cfg: &ModelConfig = net.config();
    serde_json::json!({
        "name": name, "batch": batch, "map": cfg.input, "state": cfg.aux_inputs,
        "output": export.output(), "len": len
    })
}

fn python() -> Option<PathBuf> {
    let p = std::env::var_os("NAV_ONNX_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv-onnx/bin/python"));
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("NAV_REQUIRE_ONNX").map_or(true, |v| v != "1"),
        "NAV_REQUIRE_ONNX=1 but no ONNX Runtime venv at {} (run scripts/onnx-venv.sh)",
        p.display()
    );
    eprintln!(
        "skipping: no ONNX Runtime venv at {} (run scripts/onnx-venv.sh)",
        p.display()
    );
    None
}

type Case<'a> = (&'a str, Vec<f32>, Vec<f32>, usize);

fn check_in_onnx_runtime(tag: &str, net: Network, cases: &[Case<'_>]) {
    check_export_in_onnx_runtime(tag, Export::Q, net, cases);
}

fn check_export_in_onnx_runtime(
    tag: &str,
    export: Export<'_>,
    mut net: Network,
    cases: &[Case<'_>],
) {
    let Some(py) = python() else { return };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("onnx-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.onnx"), export.bytes(&net)).unwrap();
    let list: Vec<serde_json::Value> = cases
        .iter()
        .map(|(name, map, aux, batch)| write_case(&dir, name, export, &mut net, map, aux, *batch))
        .collect();
    std::fs::write(dir.join("cases.json"), serde_json::to_vec(&list).unwrap()).unwrap();
    let out = std::process::Command::new(py)
        .arg(root().join("scripts/onnx_check.py"))
        .arg(&dir)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(
        out.status.success(),
        "{tag}: ONNX Runtime disagrees with nav-cnn:\n{text}"
    );
}

#[test]
fn onnx_runtime_matches_nav_cnn_on_the_default_policy_and_the_ablation_models() {
    let net = policy();
    let (map_len, aux_len) = (net.input_len(), net.config().aux_inputs);
    let (maps, aux) = real_observations(8);
    check_in_onnx_runtime(
        "policy",
        net,
        &[
            ("random1", noise(map_len, 1), noise(aux_len, 2), 1),
            ("random3", noise(3 * map_len, 3), noise(3 * aux_len, 4), 3),
            ("warehouse", maps, aux, 8),
        ],
    );
    // Every op kind: an unfused multi-scale block (max pooling follows), a standalone ReLU,
    // odd map sizes; with and without low-dimensional inputs.
    for aux in [3, 0] {
        let cfg: ModelConfig = toml::from_str(&EVERY_OP.replace("AUX", &aux.to_string())).unwrap();
        let net = Network::new(&cfg, 11).unwrap();
        let m = net.input_len();
        let tag = format!("every-op-aux{aux}");
        check_in_onnx_runtime(
            &tag,
            net,
            &[("random4", noise(4 * m, 7), noise(4 * aux, 8), 4)],
        );
    }
    for name in ["mlp", "single_3x3", "single_5x5"] {
        let net = shipped(name);
        let (m, a) = (net.input_len(), net.config().aux_inputs);
        check_in_onnx_runtime(
            name,
            net,
            &[("random2", noise(2 * m, 5), noise(2 * a, 6), 2)],
        );
    }
}

/// A soft actor-critic's actor on the default network (`nav_agents::sac::sac_models`), exported as
/// its mean action scaled to the default robot's limits: the graph's tail, and ONNX Runtime's
/// command against `SacPolicy`'s squash on random and real observations.
#[test]
fn the_actor_exports_its_mean_action_as_a_command_that_onnx_runtime_reproduces() {
    let cfg = nav_experiments::config::Config::embedded_default().unwrap();
    let (actor_cfg, _) = nav_agents::sac::sac_models(&cfg.model, nav_sim::AUX_LEN).unwrap();
    let net = Network::new(&actor_cfg, 13).unwrap();
    let (scale, offset) = nav_agents::ActionScale::for_robot(&cfg.sim).affine();
    assert_eq!(scale, [0.4, 1.0]);
    assert_eq!(offset, [0.4, 0.0]);
    let m = ModelProto::decode(
        net.to_onnx_squashed_bytes("test", &scale, &offset)
            .as_slice(),
    )
    .unwrap();
    let g = m.graph.unwrap();
    assert_eq!(g.output[0].name, "command");
    let ops: Vec<&str> = g.node.iter().map(|n| n.op_type.as_str()).collect();
    assert_eq!(
        ops[ops.len() - 5..],
        ["Gemm", "Slice", "Tanh", "Mul", "Add"]
    );
    let (map_len, aux_len) = (net.input_len(), net.config().aux_inputs);
    let (maps, aux) = real_observations(4);
    // Larger weights in the head, so that tanh saturates in some rows (random initial means
    // are small): the squash is checked away from its linear part too.
    let mut net = net;
    let mut count = 0;
    net.visit_params(|_, _, _, _| count += 1);
    net.visit_params_mut(|k, w, _| {
        if k + 2 >= count {
            w.iter_mut().for_each(|x| *x *= 8.0);
        }
    });
    check_export_in_onnx_runtime(
        "actor",
        Export::Squashed {
            scale: &scale,
            offset: &offset,
        },
        net,
        &[
            ("random2", noise(2 * map_len, 21), noise(2 * aux_len, 22), 2),
            ("warehouse", maps, aux, 4),
        ],
    );
}
