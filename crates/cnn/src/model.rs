//! Networks described in TOML (`[model]` in the config) and built into a sequence of fused ops
//! with preallocated activation and gradient buffers.
//!
//! A model is a list of layers: `conv`, `multi_scale` (parallel conv branches concatenated over
//! channels: the paper's eq. 2), `relu`, `max_pool`, `flatten`, `linear`. A `relu` directly
//! after a `conv`, `multi_scale` or `linear` is fused into it (bias and ReLU in the same pass).
//! `flatten` appends the `aux_inputs` low-dimensional values of each sample after the features
//! (goal distance, bearing, previous v and ω in the DQN). The last layer's outputs are the
//! Q-values. Buffers grow to the largest batch seen and are then reused: after the first call
//! at a batch size, `forward` and `backward` allocate nothing.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::conv::direct::{
    PhaseGeom, forward_sample, pack_weights, reduce_lanes, weight_grad_sample,
};
use crate::conv::direct_back::BackInput;
use crate::conv::{ConvShape, conv2d_backward_input, conv2d_backward_weight, conv2d_forward};
use crate::error::{CnnError, Result};
use crate::gemm::Threads;
use crate::linear::{linear_backward, linear_forward};
use crate::pool::{PoolShape, maxpool_backward, maxpool_forward};
use crate::simd::{Isa, isa, prefetch_l2};

/// One convolution branch or layer: output channels, square kernel, stride, zero padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvSpec {
    /// Output channels.
    pub out: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Zero padding on each side.
    pub padding: usize,
}

/// One layer of a model description.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LayerSpec {
    /// A convolution.
    Conv {
        /// Output channels.
        out: usize,
        /// Kernel side.
        kernel: usize,
        /// Stride.
        stride: usize,
        /// Zero padding.
        padding: usize,
    },
    /// Parallel convolutions over the same input, concatenated over channels (eq. 2); all
    /// branches must produce the same spatial size.
    MultiScale {
        /// The branches, in channel order.
        branches: Vec<ConvSpec>,
    },
    /// Rectified linear unit (no fields; `{}` so that stray keys are rejected).
    Relu {},
    /// Max pooling without padding.
    MaxPool {
        /// Window side.
        kernel: usize,
        /// Stride.
        stride: usize,
    },
    /// Flatten to a vector and append the auxiliary inputs.
    Flatten {},
    /// Fully connected layer.
    Linear {
        /// Output features.
        out: usize,
    },
}

/// Weight initialisation (biases start at 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// He/Kaiming uniform for ReLU nets: U(±√(6 / fan_in)).
    Kaiming,
    /// Glorot/Xavier uniform: U(±√(6 / (fan_in + fan_out))).
    Xavier,
}

/// A model description (`[model]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Input tensor shape per sample: channels, height, width.
    pub input: [usize; 3],
    /// Low-dimensional inputs appended at `flatten` (0 = none).
    pub aux_inputs: usize,
    /// Weight initialisation.
    pub init: Init,
    /// Layers, in order.
    pub layers: Vec<LayerSpec>,
}

/// The paper's multi-scale Q-network (the `[model]` table of `nav`'s default configuration,
/// checked equal to it by a test of `nav-experiments`): parallel 3x3 and 5x5 convolutions of a
/// 4 x 64 x 64 local map, two strided 3x3 convolutions, a 128-unit head, 15 Q-values.
pub const PAPER_MODEL_TOML: &str = r#"
input = [4, 64, 64]
aux_inputs = 0
init = "kaiming"

[[layers]]
kind = "multi_scale"
branches = [
  { out = 8, kernel = 3, stride = 2, padding = 1 },
  { out = 8, kernel = 5, stride = 2, padding = 2 },
]
[[layers]]
kind = "relu"
[[layers]]
kind = "conv"
out = 32
kernel = 3
stride = 2
padding = 1
[[layers]]
kind = "relu"
[[layers]]
kind = "conv"
out = 32
kernel = 3
stride = 2
padding = 1
[[layers]]
kind = "relu"
[[layers]]
kind = "flatten"
[[layers]]
kind = "linear"
out = 128
[[layers]]
kind = "relu"
[[layers]]
kind = "linear"
out = 15
"#;

impl ModelConfig {
    /// The paper's network ([`PAPER_MODEL_TOML`]): 279,199 parameters, no auxiliary inputs.
    pub fn paper() -> Self {
        #[allow(clippy::expect_used)]
        toml::from_str(PAPER_MODEL_TOML).expect("PAPER_MODEL_TOML is valid (tested)")
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shape {
    Map(usize, usize, usize),
    Vector(usize),
}

impl Shape {
    fn len(self) -> usize {
        match self {
            Shape::Map(c, h, w) => c * h * w,
            Shape::Vector(n) => n,
        }
    }
}

#[derive(Debug, Clone)]
struct Param {
    name: String,
    shape: Vec<usize>,
    w: Vec<f32>,
    g: Vec<f32>,
}

#[derive(Debug, Clone)]
struct Branch {
    shape: ConvShape,
    weight: Param,
    bias: Param,
    /// Offset of this branch's channels in the concatenated output, in values per sample.
    offset: usize,
}

#[derive(Debug, Clone)]
enum Op {
    Conv {
        branches: Vec<Branch>,
        relu: bool,
        out_len: usize,
    },
    Relu,
    MaxPool {
        shape: PoolShape,
        argmax: Vec<u32>,
    },
    Flatten {
        features: usize,
    },
    Linear {
        inp: usize,
        out: usize,
        weight: Param,
        bias: Param,
        relu: bool,
    },
}

/// How a convolution op runs on phase planes (`conv::direct`): the shared layout and each
/// branch's tap offsets.
#[derive(Debug, Clone)]
struct DirectConv {
    geom: PhaseGeom,
    taps: Vec<Vec<usize>>,
    /// Each branch's weights packed for the forward kernel (valid while `packed_ok`).
    packed: Vec<Vec<f32>>,
    /// Each branch's input-gradient plan and per-phase packed weights.
    back: Vec<BackInput>,
    back_packed: Vec<Vec<Vec<f32>>>,
}

/// Scratch of the direct input gradient.
#[derive(Debug, Clone, Default)]
struct BackScratch {
    phases: Vec<f32>,
    zeros: Vec<f32>,
}

/// Fixed number of sample chunks a batch splits into for the direct convolutions. Each chunk
/// has its own scratch and gradient partials, added in chunk order, so the results are the
/// same whatever the thread count; up to this many threads share the work.
const CHUNKS: usize = 4;

/// The scratch of one chunk of samples for the direct convolutions.
#[derive(Debug, Clone)]
struct Chunk {
    /// Per op: phase planes of one sample (zero padding written once).
    planes: Vec<Vec<f32>>,
    /// Per op, per branch: padded output-gradient planes (zero padding written once).
    back_planes: Vec<Vec<Vec<f32>>>,
    /// Per op: lane-wise weight-gradient partials and bias-gradient partials of all branches.
    dwv: Vec<Vec<f32>>,
    dbias: Vec<Vec<f32>>,
    /// One sample's output gradient with rows padded to whole vectors.
    dypad: Vec<f32>,
    back: BackScratch,
}

/// The samples of each chunk of a batch: `CHUNKS` nearly equal runs (fewer for small batches).
fn chunk_ranges(batch: usize) -> Vec<(usize, usize)> {
    let per = batch.div_ceil(CHUNKS).max(1);
    (0..batch)
        .step_by(per)
        .map(|a| (a, (a + per).min(batch)))
        .collect()
}

/// A built network: parameters, gradients and per-op buffers.
#[derive(Debug, Clone)]
pub struct Network {
    cfg: ModelConfig,
    ops: Vec<Op>,
    /// Per-sample length of each op's input (`lens[0]`) and output (`lens[i + 1]`).
    lens: Vec<usize>,
    /// For each config layer, the op whose output is that layer's output.
    layer_op: Vec<usize>,
    acts: Vec<Vec<f32>>,
    grads: Vec<Vec<f32>>,
    col: Vec<f32>,
    /// Per op: the direct-convolution plan of a convolution (always, unless its branches
    /// disagree on geometry, which validation already rejects).
    direct: Vec<Option<DirectConv>>,
    /// The plans while [`Network::set_direct`] has them switched off (all `None` otherwise).
    direct_off: Vec<Option<DirectConv>>,
    isa: Isa,
    /// Whether the last pass kept what [`Network::backward`] needs (not after `infer`).
    backward_ready: bool,
    /// Whether every op's output buffer holds the last pass's maps for every sample.
    acts_complete: bool,
    /// Whether the packed convolution weights match the parameters (cleared by any mutable
    /// access to the parameters).
    packed_ok: bool,
    /// Scratch of each sample chunk of the direct convolutions.
    chunks: Vec<Chunk>,
    /// Scratch for packing the input-gradient weights.
    pack_tmp: Vec<f32>,
    batch: usize,
    threads: Threads,
}

fn cfg_err(key: String, reason: String) -> CnnError {
    CnnError::Config { key, reason }
}

fn init_param(
    name: String,
    shape: Vec<usize>,
    fan_in: usize,
    fan_out: usize,
    init: Init,
    rng: &mut ChaCha8Rng,
    bias: bool,
) -> Param {
    let n: usize = shape.iter().product();
    let w = if bias {
        vec![0.0; n]
    } else {
        let bound = match init {
            Init::Kaiming => (6.0 / fan_in as f64).sqrt(),
            Init::Xavier => (6.0 / (fan_in + fan_out) as f64).sqrt(),
        } as f32;
        (0..n).map(|_| rng.random_range(-bound..bound)).collect()
    };
    Param {
        name,
        shape,
        w,
        g: vec![0.0; n],
    }
}

impl ModelConfig {
    /// Checks the description and computes each layer's output shape; errors name
    /// `prefix.layers.<i>.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        self.plan(prefix).map(|_| ())
    }

    fn plan(&self, prefix: &str) -> Result<Vec<Shape>> {
        let [c, h, w] = self.input;
        if c == 0 || h == 0 || w == 0 {
            return Err(cfg_err(
                format!("{prefix}.input"),
                format!("{:?} has a zero dimension", self.input),
            ));
        }
        if self.layers.is_empty() {
            return Err(cfg_err(
                format!("{prefix}.layers"),
                "a model needs at least one layer".into(),
            ));
        }
        let mut shape = Shape::Map(c, h, w);
        let mut shapes = Vec::with_capacity(self.layers.len());
        let mut flattened = false;
        for (i, layer) in self.layers.iter().enumerate() {
            let key = |f: &str| {
                format!(
                    "{prefix}.layers.{i}{}{f}",
                    if f.is_empty() { "" } else { "." }
                )
            };
            let conv = |s: &ConvSpec,
                        shape: Shape,
                        key: &dyn Fn(&str) -> String|
             -> Result<(usize, usize)> {
                let Shape::Map(c, h, w) = shape else {
                    return Err(cfg_err(
                        key(""),
                        "a convolution needs a feature map (it comes after flatten)".into(),
                    ));
                };
                if s.out == 0 {
                    return Err(cfg_err(key("out"), "0 output channels".into()));
                }
                if s.kernel == 0 || s.kernel > 15 {
                    return Err(cfg_err(
                        key("kernel"),
                        format!("{} must be in 1..=15", s.kernel),
                    ));
                }
                if s.stride == 0 || s.stride > 8 {
                    return Err(cfg_err(
                        key("stride"),
                        format!("{} must be in 1..=8", s.stride),
                    ));
                }
                if s.padding >= s.kernel {
                    return Err(cfg_err(
                        key("padding"),
                        format!("{} must be smaller than the kernel {}", s.padding, s.kernel),
                    ));
                }
                let cs = ConvShape {
                    cin: c,
                    cout: s.out,
                    kernel: s.kernel,
                    stride: s.stride,
                    padding: s.padding,
                    in_h: h,
                    in_w: w,
                };
                if cs.out_h() == 0 || cs.out_w() == 0 {
                    return Err(cfg_err(
                        key("kernel"),
                        format!("kernel {} does not fit the {h} x {w} input", s.kernel),
                    ));
                }
                Ok((cs.out_h(), cs.out_w()))
            };
            shape = match layer {
                LayerSpec::Conv {
                    out,
                    kernel,
                    stride,
                    padding,
                } => {
                    let s = ConvSpec {
                        out: *out,
                        kernel: *kernel,
                        stride: *stride,
                        padding: *padding,
                    };
                    let (oh, ow) = conv(&s, shape, &key)?;
                    Shape::Map(*out, oh, ow)
                }
                LayerSpec::MultiScale { branches } => {
                    if branches.is_empty() {
                        return Err(cfg_err(key("branches"), "needs at least one branch".into()));
                    }
                    let mut total = 0;
                    let mut size = None;
                    for (j, b) in branches.iter().enumerate() {
                        let bkey = |f: &str| {
                            format!(
                                "{prefix}.layers.{i}.branches.{j}{}{f}",
                                if f.is_empty() { "" } else { "." }
                            )
                        };
                        let hw = conv(b, shape, &bkey)?;
                        if size.is_some_and(|s| s != hw) {
                            return Err(cfg_err(
                                bkey(""),
                                format!(
                                    "output {hw:?} differs from branch 0's {:?}; choose stride/padding so sizes match",
                                    size.unwrap_or(hw)
                                ),
                            ));
                        }
                        size = Some(hw);
                        total += b.out;
                    }
                    let (oh, ow) = size.unwrap_or((0, 0));
                    Shape::Map(total, oh, ow)
                }
                LayerSpec::Relu {} => shape,
                LayerSpec::MaxPool { kernel, stride } => {
                    let Shape::Map(c, h, w) = shape else {
                        return Err(cfg_err(key(""), "max_pool needs a feature map".into()));
                    };
                    if *kernel == 0 || *stride == 0 {
                        return Err(cfg_err(
                            key("kernel"),
                            "kernel and stride must be positive".into(),
                        ));
                    }
                    let ps = PoolShape {
                        c,
                        in_h: h,
                        in_w: w,
                        kernel: *kernel,
                        stride: *stride,
                    };
                    if ps.out_h() == 0 || ps.out_w() == 0 {
                        return Err(cfg_err(
                            key("kernel"),
                            format!("window {kernel} does not fit {h} x {w}"),
                        ));
                    }
                    Shape::Map(c, ps.out_h(), ps.out_w())
                }
                LayerSpec::Flatten {} => {
                    if flattened {
                        return Err(cfg_err(key(""), "flatten appears twice".into()));
                    }
                    flattened = true;
                    Shape::Vector(shape.len() + self.aux_inputs)
                }
                LayerSpec::Linear { out } => {
                    let Shape::Vector(_) = shape else {
                        return Err(cfg_err(
                            key(""),
                            "linear needs a vector: put a flatten layer before it".into(),
                        ));
                    };
                    if *out == 0 {
                        return Err(cfg_err(key("out"), "0 outputs".into()));
                    }
                    Shape::Vector(*out)
                }
            };
            shapes.push(shape);
        }
        if !flattened && self.aux_inputs > 0 {
            return Err(cfg_err(
                format!("{prefix}.aux_inputs"),
                "aux inputs need a flatten layer to join".into(),
            ));
        }
        if !matches!(shape, Shape::Vector(_)) {
            return Err(cfg_err(
                format!("{prefix}.layers"),
                "the last layer must produce a vector (end with flatten/linear)".into(),
            ));
        }
        Ok(shapes)
    }

    /// Number of outputs (Q-values) of the last layer.
    pub fn outputs(&self) -> Result<usize> {
        let shapes = self.plan("model")?;
        Ok(shapes.last().map_or(0, |s| s.len()))
    }
}

impl Network {
    /// Builds and initialises a network from its description, seeded.
    pub fn new(cfg: &ModelConfig, seed: u64) -> Result<Self> {
        let shapes = cfg.plan("model")?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let [c, h, w] = cfg.input;
        let mut shape = Shape::Map(c, h, w);
        let mut ops: Vec<Op> = Vec::new();
        let mut lens = vec![shape.len()];
        let mut layer_op = Vec::new();
        let conv_branch = |i: usize,
                           j: Option<usize>,
                           s: &ConvSpec,
                           shape: Shape,
                           offset: usize,
                           rng: &mut ChaCha8Rng|
         -> Branch {
            let Shape::Map(c, h, w) = shape else {
                unreachable!("validated by plan()")
            };
            let cs = ConvShape {
                cin: c,
                cout: s.out,
                kernel: s.kernel,
                stride: s.stride,
                padding: s.padding,
                in_h: h,
                in_w: w,
            };
            let base = match j {
                Some(j) => format!("layers.{i}.branches.{j}"),
                None => format!("layers.{i}"),
            };
            let fan_in = cs.depth();
            let fan_out = s.out * s.kernel * s.kernel;
            Branch {
                weight: init_param(
                    format!("{base}.weight"),
                    vec![s.out, c, s.kernel, s.kernel],
                    fan_in,
                    fan_out,
                    cfg.init,
                    rng,
                    false,
                ),
                bias: init_param(
                    format!("{base}.bias"),
                    vec![s.out],
                    fan_in,
                    fan_out,
                    cfg.init,
                    rng,
                    true,
                ),
                shape: cs,
                offset,
            }
        };
        for (i, layer) in cfg.layers.iter().enumerate() {
            let next = shapes[i];
            match layer {
                LayerSpec::Conv {
                    out,
                    kernel,
                    stride,
                    padding,
                } => {
                    let s = ConvSpec {
                        out: *out,
                        kernel: *kernel,
                        stride: *stride,
                        padding: *padding,
                    };
                    let b = conv_branch(i, None, &s, shape, 0, &mut rng);
                    ops.push(Op::Conv {
                        branches: vec![b],
                        relu: false,
                        out_len: next.len(),
                    });
                }
                LayerSpec::MultiScale { branches } => {
                    let mut offset = 0;
                    let mut bs = Vec::new();
                    for (j, s) in branches.iter().enumerate() {
                        let b = conv_branch(i, Some(j), s, shape, offset, &mut rng);
                        offset += b.shape.out_len();
                        bs.push(b);
                    }
                    ops.push(Op::Conv {
                        branches: bs,
                        relu: false,
                        out_len: next.len(),
                    });
                }
                LayerSpec::Relu {} => {
                    // Fuse into the previous op when it has no ReLU yet and produced this input.
                    let last = ops.len().wrapping_sub(1);
                    let produced_input = layer_op.last() == Some(&last);
                    let fused = match ops.last_mut() {
                        Some(Op::Conv { relu, .. }) | Some(Op::Linear { relu, .. })
                            if !*relu && produced_input =>
                        {
                            *relu = true;
                            true
                        }
                        _ => false,
                    };
                    if fused {
                        layer_op.push(ops.len() - 1);
                        shape = next;
                        continue;
                    }
                    ops.push(Op::Relu);
                }
                LayerSpec::MaxPool { kernel, stride } => {
                    let Shape::Map(c, h, w) = shape else {
                        unreachable!("validated by plan()")
                    };
                    ops.push(Op::MaxPool {
                        shape: PoolShape {
                            c,
                            in_h: h,
                            in_w: w,
                            kernel: *kernel,
                            stride: *stride,
                        },
                        argmax: Vec::new(),
                    });
                }
                LayerSpec::Flatten {} => ops.push(Op::Flatten {
                    features: shape.len(),
                }),
                LayerSpec::Linear { out } => {
                    let inp = shape.len();
                    ops.push(Op::Linear {
                        inp,
                        out: *out,
                        weight: init_param(
                            format!("layers.{i}.weight"),
                            vec![*out, inp],
                            inp,
                            *out,
                            cfg.init,
                            &mut rng,
                            false,
                        ),
                        bias: init_param(
                            format!("layers.{i}.bias"),
                            vec![*out],
                            inp,
                            *out,
                            cfg.init,
                            &mut rng,
                            true,
                        ),
                        relu: false,
                    });
                }
            }
            lens.push(next.len());
            layer_op.push(ops.len() - 1);
            shape = next;
        }
        let col = ops
            .iter()
            .flat_map(|op| match op {
                Op::Conv { branches, .. } => branches
                    .iter()
                    .map(|b| b.shape.scratch_len())
                    .collect::<Vec<_>>(),
                _ => vec![],
            })
            .max()
            .unwrap_or(0);
        let n = ops.len();
        let isa = isa();
        let direct: Vec<Option<DirectConv>> = ops
            .iter()
            .map(|op| match op {
                Op::Conv { branches, .. } => {
                    let shapes: Vec<ConvShape> = branches.iter().map(|b| b.shape).collect();
                    PhaseGeom::new(&shapes, isa).map(|geom| {
                        let back: Vec<BackInput> = shapes
                            .iter()
                            .map(|s| BackInput::new(&geom, s, isa))
                            .collect();
                        DirectConv {
                            taps: shapes.iter().map(|s| geom.tap_offsets(s)).collect(),
                            packed: vec![Vec::new(); shapes.len()],
                            back_packed: vec![Vec::new(); shapes.len()],
                            back,
                            geom,
                        }
                    })
                }
                _ => None,
            })
            .collect();
        let mut dypad = 0;
        let mut back = BackScratch::default();
        for (op, d) in ops.iter().zip(&direct) {
            if let (Op::Conv { branches, .. }, Some(d)) = (op, d) {
                for (b, plan) in branches.iter().zip(&d.back) {
                    back.phases
                        .resize(back.phases.len().max(plan.scratch_len()), 0.0);
                    back.zeros.resize(back.zeros.len().max(b.shape.cin), 0.0);
                }
                dypad = dypad.max(
                    branches
                        .iter()
                        .map(|b| b.shape.cout * d.geom.oh * d.geom.owv())
                        .max()
                        .unwrap_or(0),
                );
            }
        }
        let chunk = Chunk {
            planes: direct
                .iter()
                .map(|d| d.as_ref().map_or_else(Vec::new, |d| d.geom.new_planes()))
                .collect(),
            back_planes: direct
                .iter()
                .map(|d| {
                    d.as_ref().map_or_else(Vec::new, |d| {
                        d.back.iter().map(BackInput::new_planes).collect()
                    })
                })
                .collect(),
            dwv: vec![Vec::new(); n],
            dbias: vec![Vec::new(); n],
            dypad: vec![0.0; dypad],
            back,
        };
        Ok(Self {
            cfg: cfg.clone(),
            ops,
            lens,
            layer_op,
            acts: vec![Vec::new(); n + 1],
            grads: vec![Vec::new(); n + 1],
            col: vec![0.0; col],
            direct_off: vec![None; direct.len()],
            direct,
            isa,
            packed_ok: false,
            backward_ready: false,
            acts_complete: false,
            chunks: vec![chunk; CHUNKS],
            pack_tmp: Vec::new(),
            batch: 0,
            threads: Threads::Seq,
        })
    }

    /// The description this network was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// Chooses how convolutions run: `true` (the default) by the direct phase-plane kernels
    /// (`conv::direct`), `false` by im2col and one faer GEMM per sample, the plain method
    /// kept as a baseline for benchmarks and as a cross-check in tests.
    pub fn set_direct(&mut self, on: bool) {
        if on == self.direct.iter().any(Option::is_some) {
            return;
        }
        std::mem::swap(&mut self.direct, &mut self.direct_off);
        self.packed_ok = false;
    }

    /// Sets the parallelism (default one thread): the faer matrix products, and the sample
    /// chunks of the direct convolutions (results do not depend on it).
    pub fn set_threads(&mut self, threads: Threads) {
        self.threads = threads;
    }

    /// Values per input sample (C·H·W).
    pub fn input_len(&self) -> usize {
        self.lens[0]
    }

    /// Outputs per sample.
    pub fn output_len(&self) -> usize {
        self.lens[self.lens.len() - 1]
    }

    /// Total number of parameters.
    pub fn param_count(&self) -> usize {
        let mut n = 0;
        self.for_each_param_ref(|p| n += p.w.len());
        n
    }

    /// Forward FLOPs per sample (multiply-adds of convolutions and linear layers, counted as 2).
    pub fn flops_per_sample(&self) -> u64 {
        self.ops
            .iter()
            .map(|op| match op {
                Op::Conv { branches, .. } => branches.iter().map(|b| b.shape.flops()).sum(),
                Op::Linear { inp, out, .. } => 2 * (*inp * *out) as u64,
                _ => 0,
            })
            .sum()
    }

    /// Per-layer (config layer index, description, FLOPs per sample) for reports.
    pub fn layer_flops(&self) -> Vec<(usize, String, u64)> {
        let mut out = Vec::new();
        for (i, layer) in self.cfg.layers.iter().enumerate() {
            let op = &self.ops[self.layer_op[i]];
            let first = self.layer_op.iter().position(|&o| o == self.layer_op[i]) == Some(i);
            if !first {
                continue;
            }
            let f = match op {
                Op::Conv { branches, .. } => branches.iter().map(|b| b.shape.flops()).sum(),
                Op::Linear { inp, out, .. } => 2 * (*inp * *out) as u64,
                _ => 0,
            };
            if f > 0 {
                out.push((i, format!("{layer:?}"), f));
            }
        }
        out
    }

    fn ensure_batch(&mut self, batch: usize) {
        if self.batch == batch {
            return;
        }
        for (k, &l) in self.lens.iter().enumerate() {
            self.acts[k].resize(batch * l, 0.0);
        }
        for op in &mut self.ops {
            if let Op::MaxPool { shape, argmax } = op {
                argmax.resize(batch * shape.out_len(), 0);
            }
        }
        self.batch = batch;
    }

    /// Runs `batch` samples (`x`: batch x C x H x W, `aux`: batch x aux_inputs) and returns the
    /// outputs (batch x outputs). Keeps every activation for [`Network::backward`] and
    /// [`Network::layer_output`].
    pub fn forward(&mut self, x: &[f32], aux: &[f32], batch: usize) -> &[f32] {
        self.forward_impl(x, aux, batch, true, None)
    }

    /// As [`Network::forward`] for inference only (the target network, acting): the input is
    /// read in place and the leading convolutions' intermediate maps of a batch are not kept,
    /// which saves their memory traffic. [`Network::backward`] may not follow; the captures
    /// ([`Network::layer_output`]) stay valid at batch 1.
    pub fn infer(&mut self, x: &[f32], aux: &[f32], batch: usize) -> &[f32] {
        self.forward_impl(x, aux, batch, false, None)
    }

    /// As [`Network::infer`], also recording the wall time of each fused op into `times`
    /// (one entry per op, in order; see [`Network::op_labels`]). For benchmarks.
    pub fn forward_timed(
        &mut self,
        x: &[f32],
        aux: &[f32],
        batch: usize,
        times: &mut Vec<std::time::Duration>,
    ) -> &[f32] {
        times.clear();
        self.forward_impl(x, aux, batch, false, Some(times))
    }

    /// A label and the forward FLOPs per sample of each fused op, in order.
    pub fn op_labels(&self) -> Vec<(String, u64)> {
        self.ops
            .iter()
            .map(|op| match op {
                Op::Conv { branches, relu, .. } => {
                    let k: Vec<String> = branches
                        .iter()
                        .map(|b| {
                            format!(
                                "{}x{} {}->{} s{}",
                                b.shape.kernel,
                                b.shape.kernel,
                                b.shape.cin,
                                b.shape.cout,
                                b.shape.stride
                            )
                        })
                        .collect();
                    (
                        format!(
                            "conv [{}]{}",
                            k.join(" | "),
                            if *relu { " +relu" } else { "" }
                        ),
                        branches.iter().map(|b| b.shape.flops()).sum(),
                    )
                }
                Op::Relu => ("relu".into(), 0),
                Op::MaxPool { shape, .. } => (format!("max_pool {}", shape.kernel), 0),
                Op::Flatten { .. } => ("flatten".into(), 0),
                Op::Linear { inp, out, relu, .. } => (
                    format!("linear {inp}->{out}{}", if *relu { " +relu" } else { "" }),
                    2 * (*inp * *out) as u64,
                ),
            })
            .collect()
    }

    fn forward_impl(
        &mut self,
        x: &[f32],
        aux: &[f32],
        batch: usize,
        keep: bool,
        mut times: Option<&mut Vec<std::time::Duration>>,
    ) -> &[f32] {
        assert!(batch > 0, "forward: empty batch");
        assert_eq!(
            x.len(),
            batch * self.lens[0],
            "forward: input is batch x {:?}",
            self.cfg.input
        );
        assert_eq!(
            aux.len(),
            batch * self.cfg.aux_inputs,
            "forward: aux is batch x {}",
            self.cfg.aux_inputs
        );
        self.ensure_batch(batch);
        if !self.packed_ok {
            for (op, d) in self.ops.iter().zip(&mut self.direct) {
                if let (Op::Conv { branches, .. }, Some(d)) = (op, d) {
                    for (b, pk) in branches.iter().zip(&mut d.packed) {
                        pack_weights(self.isa, &d.geom, &b.weight.w, b.shape.cout, pk);
                    }
                }
            }
            self.packed_ok = true;
        }
        // The leading run of direct convolutions goes sample by sample through all its ops,
        // so a sample's activations are still in cache when the next op reads them (layer by
        // layer, a batch of 128 streams 8 MB per layer through the L3 and back).
        let run = self.direct.iter().take_while(|d| d.is_some()).count();
        if let Some(t) = times.as_deref_mut() {
            t.clear();
            t.resize(run, std::time::Duration::ZERO);
        }
        // Inference keeps nothing for backward: op 0 reads the caller's input in place and
        // the maps inside the run go to the first slot of each chunk (cache-resident), only
        // the run's last map to each sample's own slot.
        let inference = !keep && run > 0;
        self.backward_ready = !inference;
        self.acts_complete = !inference || batch == 1 || run == 1;
        if run == 0 {
            self.acts[0].copy_from_slice(x);
        } else {
            let ranges = chunk_ranges(batch);
            let lens = &self.lens;
            let mut views: Vec<Vec<&mut [f32]>> = ranges.iter().map(|_| Vec::new()).collect();
            for (k, buf) in self.acts[..=run].iter_mut().enumerate() {
                let mut rest = &mut buf[..];
                for (v, &(a, b)) in views.iter_mut().zip(&ranges) {
                    let (head, tail) = std::mem::take(&mut rest).split_at_mut((b - a) * lens[k]);
                    v.push(head);
                    rest = tail;
                }
            }
            let plan = RunPlan {
                isa: self.isa,
                ops: &self.ops,
                direct: &self.direct,
                lens,
                run,
                inference,
            };
            if times.is_none() && self.threads.count() > 1 {
                use rayon::prelude::*;
                views
                    .into_par_iter()
                    .zip(self.chunks.par_iter_mut())
                    .zip(ranges.par_iter())
                    .for_each(|((mut v, c), &r)| plan.forward_chunk(x, r, &mut v, c, None));
            } else {
                for ((mut v, c), &r) in views.into_iter().zip(self.chunks.iter_mut()).zip(&ranges) {
                    plan.forward_chunk(x, r, &mut v, c, times.as_deref_mut());
                }
            }
        }
        let threads = self.threads;
        for i in run..self.ops.len() {
            let t0 = times.as_ref().map(|_| std::time::Instant::now());
            if let Some(d) = &self.direct[i] {
                let (l_in, l_out) = (self.lens[i], self.lens[i + 1]);
                let (head, tail) = self.acts.split_at_mut(i + 1);
                for n in 0..batch {
                    conv_forward_sample(
                        self.isa,
                        &self.ops[i],
                        d,
                        &head[i][n * l_in..(n + 1) * l_in],
                        &mut tail[0][n * l_out..(n + 1) * l_out],
                        &mut self.chunks[0].planes[i],
                    );
                }
                if let (Some(t), Some(t0)) = (times.as_deref_mut(), t0) {
                    t.push(t0.elapsed());
                }
                continue;
            }
            let (head, tail) = self.acts.split_at_mut(i + 1);
            let (input, output) = (&head[i], &mut tail[0]);
            match &mut self.ops[i] {
                Op::Conv {
                    branches,
                    relu,
                    out_len,
                } => {
                    for b in branches.iter() {
                        conv2d_forward(
                            &b.shape,
                            input,
                            &b.weight.w,
                            &b.bias.w,
                            batch,
                            &mut output[b.offset..],
                            *out_len,
                            *relu,
                            &mut self.col,
                            threads,
                        );
                    }
                }
                Op::Relu => {
                    for (o, &v) in output.iter_mut().zip(input.iter()) {
                        *o = v.max(0.0);
                    }
                }
                Op::MaxPool { shape, argmax } => {
                    maxpool_forward(shape, input, batch, output, argmax)
                }
                Op::Flatten { features } => {
                    let (f, a) = (*features, self.cfg.aux_inputs);
                    for n in 0..batch {
                        output[n * (f + a)..n * (f + a) + f]
                            .copy_from_slice(&input[n * f..(n + 1) * f]);
                        output[n * (f + a) + f..(n + 1) * (f + a)]
                            .copy_from_slice(&aux[n * a..(n + 1) * a]);
                    }
                }
                Op::Linear {
                    inp,
                    out,
                    weight,
                    bias,
                    relu,
                } => {
                    linear_forward(
                        input,
                        &weight.w,
                        &bias.w,
                        (batch, *inp, *out),
                        output,
                        *relu,
                        threads,
                    );
                }
            }
            if let (Some(t), Some(t0)) = (times.as_deref_mut(), t0) {
                t.push(t0.elapsed());
            }
        }
        &self.acts[self.ops.len()]
    }

    /// The output of config layer `layer` from the last forward pass (batch x its size); for a
    /// `multi_scale` layer the branches' maps are concatenated in branch order (post-ReLU if a
    /// ReLU follows and was fused). This is the activation capture of the interpretability study.
    pub fn layer_output(&self, layer: usize) -> &[f32] {
        assert!(
            self.acts_complete,
            "layer_output: the last pass was `infer` at batch > 1; use `forward`"
        );
        &self.acts[self.layer_op[layer] + 1]
    }

    /// The feature maps of branch `branch` of multi-scale layer `layer` for sample `n`
    /// (`cout x oh x ow`), from the last forward pass.
    pub fn branch_output(&self, layer: usize, branch: usize, n: usize) -> &[f32] {
        assert!(
            self.acts_complete || n == 0,
            "branch_output: the last pass was `infer` at batch > 1; use `forward`"
        );
        let op = self.layer_op[layer];
        let Op::Conv {
            branches, out_len, ..
        } = &self.ops[op]
        else {
            panic!("branch_output: layer {layer} is not a convolution");
        };
        let b = &branches[branch];
        &self.acts[op + 1][n * out_len + b.offset..][..b.shape.out_len()]
    }

    /// Sets every parameter gradient to zero.
    pub fn zero_grad(&mut self) {
        self.for_each_param(|p| p.g.fill(0.0));
    }

    /// Back-propagates `dout` (batch x outputs, for the batch of the last forward pass) and
    /// accumulates the parameter gradients. The gradient of the network input is not computed.
    pub fn backward(&mut self, dout: &[f32]) {
        assert!(
            self.backward_ready,
            "backward: the last pass was `infer` (or none), which keeps no activations; use `forward`"
        );
        let batch = self.batch;
        assert_eq!(
            dout.len(),
            batch * self.output_len(),
            "backward: dout is batch x outputs"
        );
        let n = self.ops.len();
        for (k, &l) in self.lens.iter().enumerate() {
            if k > 0 {
                self.grads[k].resize(batch * l, 0.0);
            }
        }
        self.grads[n].copy_from_slice(dout);
        let threads = self.threads;
        // Ops before the first one with parameters need no gradient (an MLP's flatten, say),
        // and neither does the input of that first one: skipping its dx saves a full GEMM.
        let first = self
            .ops
            .iter()
            .position(|op| matches!(op, Op::Conv { .. } | Op::Linear { .. }))
            .unwrap_or(n);
        // The leading run of direct convolutions (the forward pass went sample by sample
        // through it) goes back sample by sample too, so each sample's gradients stay in cache
        // from one op to the next.
        let run = self.direct.iter().take_while(|d| d.is_some()).count();
        let deep = first.max(run.min(n));
        for i in (deep..n).rev() {
            let (gh, gt) = self.grads.split_at_mut(i + 1);
            let gout = &mut gt[0];
            let gin = if i > first { Some(&mut gh[i]) } else { None };
            let input = &self.acts[i];
            let output = &self.acts[i + 1];
            match &mut self.ops[i] {
                Op::Conv {
                    branches,
                    relu,
                    out_len,
                } => {
                    if let Some(d) = self.direct[i].as_mut() {
                        let (in_len, isa) = (self.lens[i], self.isa);
                        direct_backward_begin(
                            isa,
                            d,
                            branches,
                            gin.is_some(),
                            &mut self.pack_tmp,
                            &mut self.chunks,
                            i,
                        );
                        let mut gin = gin;
                        for s in 0..batch {
                            direct_backward_sample(
                                isa,
                                (branches, *relu, d, i),
                                (
                                    &input[s * in_len..(s + 1) * in_len],
                                    &output[s * *out_len..(s + 1) * *out_len],
                                ),
                                &mut gout[s * *out_len..(s + 1) * *out_len],
                                gin.as_deref_mut()
                                    .map(|g| &mut g[s * in_len..(s + 1) * in_len]),
                                &mut self.chunks[0],
                            );
                        }
                        direct_backward_end(d, branches, &self.chunks, i);
                        continue;
                    }
                    if *relu {
                        relu_mask(gout, output);
                    }
                    let mut gin = gin;
                    if let Some(g) = gin.as_deref_mut() {
                        g.fill(0.0);
                    }
                    for b in branches.iter_mut() {
                        conv2d_backward_weight(
                            &b.shape,
                            input,
                            &gout[b.offset..],
                            *out_len,
                            batch,
                            &mut b.weight.g,
                            &mut b.bias.g,
                            &mut self.col,
                            threads,
                        );
                        if let Some(g) = gin.as_deref_mut() {
                            conv2d_backward_input(
                                &b.shape,
                                &b.weight.w,
                                &gout[b.offset..],
                                *out_len,
                                batch,
                                g,
                                &mut self.col,
                                threads,
                            );
                        }
                    }
                }
                Op::Relu => {
                    if let Some(g) = gin {
                        for ((d, &go), &y) in g.iter_mut().zip(gout.iter()).zip(output.iter()) {
                            *d = if y > 0.0 { go } else { 0.0 };
                        }
                    }
                }
                Op::MaxPool { shape, argmax } => {
                    if let Some(g) = gin {
                        maxpool_backward(shape, gout, argmax, batch, g);
                    }
                }
                Op::Flatten { features } => {
                    if let Some(g) = gin {
                        let (f, a) = (*features, self.cfg.aux_inputs);
                        for s in 0..batch {
                            g[s * f..(s + 1) * f]
                                .copy_from_slice(&gout[s * (f + a)..s * (f + a) + f]);
                        }
                    }
                }
                Op::Linear {
                    inp,
                    out,
                    weight,
                    bias,
                    relu,
                } => {
                    if *relu {
                        relu_mask(gout, output);
                    }
                    linear_backward(
                        input,
                        &weight.w,
                        gout,
                        (batch, *inp, *out),
                        &mut weight.g,
                        &mut bias.g,
                        gin.map(|g| &mut g[..]),
                        threads,
                    );
                }
            }
        }
        if deep > first {
            let isa = self.isa;
            for i in first..deep {
                let (Op::Conv { branches, .. }, Some(d)) = (&self.ops[i], self.direct[i].as_mut())
                else {
                    unreachable!("the leading run holds direct convolutions");
                };
                direct_backward_begin(
                    isa,
                    d,
                    branches,
                    i > first,
                    &mut self.pack_tmp,
                    &mut self.chunks,
                    i,
                );
            }
            let ranges = chunk_ranges(batch);
            let lens = &self.lens;
            let mut acts: Vec<Vec<&[f32]>> = ranges.iter().map(|_| Vec::new()).collect();
            for (k, buf) in self.acts[first..=deep].iter().enumerate() {
                for (v, &(a, b)) in acts.iter_mut().zip(&ranges) {
                    let l = lens[first + k];
                    v.push(&buf[a * l..b * l]);
                }
            }
            let mut grads: Vec<Vec<&mut [f32]>> = ranges.iter().map(|_| Vec::new()).collect();
            for (k, buf) in self.grads[first + 1..=deep].iter_mut().enumerate() {
                let l = lens[first + 1 + k];
                let mut rest = &mut buf[..];
                for (v, &(a, b)) in grads.iter_mut().zip(&ranges) {
                    let (head, tail) = std::mem::take(&mut rest).split_at_mut((b - a) * l);
                    v.push(head);
                    rest = tail;
                }
            }
            let plan = RunPlan {
                isa,
                ops: &self.ops,
                direct: &self.direct,
                lens,
                run: deep,
                inference: false,
            };
            if self.threads.count() > 1 {
                use rayon::prelude::*;
                acts.into_par_iter()
                    .zip(grads.into_par_iter())
                    .zip(self.chunks.par_iter_mut())
                    .zip(ranges.par_iter())
                    .for_each(|(((a, mut g), c), &r)| plan.backward_chunk(first, r, &a, &mut g, c));
            } else {
                for (((a, mut g), c), &r) in acts
                    .into_iter()
                    .zip(grads)
                    .zip(self.chunks.iter_mut())
                    .zip(&ranges)
                {
                    plan.backward_chunk(first, r, &a, &mut g, c);
                }
            }
            for i in first..deep {
                let (Op::Conv { branches, .. }, Some(d)) =
                    (&mut self.ops[i], self.direct[i].as_ref())
                else {
                    unreachable!("the leading run holds direct convolutions");
                };
                direct_backward_end(d, branches, &self.chunks, i);
            }
        }
    }

    fn for_each_param(&mut self, mut f: impl FnMut(&mut Param)) {
        self.packed_ok = false;
        for op in &mut self.ops {
            match op {
                Op::Conv { branches, .. } => {
                    for b in branches {
                        f(&mut b.weight);
                        f(&mut b.bias);
                    }
                }
                Op::Linear { weight, bias, .. } => {
                    f(weight);
                    f(bias);
                }
                _ => {}
            }
        }
    }

    /// Every parameter tensor, in a fixed order (the checkpoint's order).
    fn params(&self) -> Vec<&Param> {
        let mut v = Vec::new();
        for op in &self.ops {
            match op {
                Op::Conv { branches, .. } => {
                    for b in branches {
                        v.push(&b.weight);
                        v.push(&b.bias);
                    }
                }
                Op::Linear { weight, bias, .. } => {
                    v.push(weight);
                    v.push(bias);
                }
                _ => {}
            }
        }
        v
    }

    fn for_each_param_ref(&self, mut f: impl FnMut(&Param)) {
        for p in self.params() {
            f(p);
        }
    }

    /// (name, shape) of every parameter tensor in a fixed order (the checkpoint's names).
    pub fn param_specs(&self) -> Vec<(String, Vec<usize>)> {
        let mut v = Vec::new();
        self.for_each_param_ref(|p| v.push((p.name.clone(), p.shape.clone())));
        v
    }

    /// Sizes of the parameter tensors, in [`Network::param_specs`] order (for the optimiser).
    pub fn param_sizes(&self) -> Vec<usize> {
        let mut v = Vec::new();
        self.for_each_param_ref(|p| v.push(p.w.len()));
        v
    }

    /// Calls `f(k, name, values)` for each parameter tensor.
    pub fn visit_params(&self, mut f: impl FnMut(usize, &str, &[usize], &[f32])) {
        let mut k = 0;
        self.for_each_param_ref(|p| {
            f(k, &p.name, &p.shape, &p.w);
            k += 1;
        });
    }

    /// Calls `f(gradient)` for each parameter tensor, in order (summing data-parallel shards).
    pub fn visit_grads<'a>(&'a self, mut f: impl FnMut(&'a [f32])) {
        for p in self.params() {
            f(&p.g);
        }
    }

    /// Calls `f(k, values, gradient)` for each parameter tensor, mutably (optimisers, tests).
    pub fn visit_params_mut(&mut self, mut f: impl FnMut(usize, &mut [f32], &mut [f32])) {
        let mut k = 0;
        self.for_each_param(|p| {
            f(k, &mut p.w, &mut p.g);
            k += 1;
        });
    }

    /// One Adam step over all parameters from the accumulated gradients.
    pub fn adam_step(&mut self, adam: &mut crate::optim::Adam) {
        adam.begin_step();
        self.visit_params_mut(|k, w, g| adam.update(k, w, g));
    }

    /// Global L2 norm of the gradients.
    pub fn grad_norm(&self) -> f32 {
        // Eight f64 partial sums in a fixed order: vectorises, and stays deterministic.
        let mut s = 0.0f64;
        self.for_each_param_ref(|p| {
            let mut lanes = [0.0f64; 8];
            let chunks = p.g.chunks_exact(8);
            let rest = chunks.remainder();
            for c in chunks {
                for (l, &g) in lanes.iter_mut().zip(c) {
                    *l += f64::from(g) * f64::from(g);
                }
            }
            s += lanes.iter().sum::<f64>()
                + rest
                    .iter()
                    .map(|&g| f64::from(g) * f64::from(g))
                    .sum::<f64>();
        });
        s.sqrt() as f32
    }

    /// Scales the gradients so that their global norm is at most `max_norm` (as PyTorch's
    /// `clip_grad_norm_`); returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f32) -> f32 {
        let norm = self.grad_norm();
        if norm > max_norm && norm > 0.0 {
            let scale = max_norm / (norm + 1e-6);
            self.for_each_param(|p| p.g.iter_mut().for_each(|g| *g *= scale));
        }
        norm
    }

    /// Copies every parameter of `other` (same description) into `self` (hard target update).
    pub fn copy_params_from(&mut self, other: &Network) {
        self.polyak_from(other, 1.0);
    }

    /// `self = (1 − τ)·self + τ·other` for every parameter (soft target update); τ = 1 copies.
    pub fn polyak_from(&mut self, other: &Network, tau: f32) {
        assert_eq!(
            self.cfg, other.cfg,
            "polyak_from: networks of different descriptions"
        );
        let src: Vec<&[f32]> = other.params().into_iter().map(|p| &p.w[..]).collect();
        let mut k = 0;
        self.for_each_param(|p| {
            if tau == 1.0 {
                p.w.copy_from_slice(src[k]);
            } else {
                for (d, &s) in p.w.iter_mut().zip(src[k]) {
                    *d = (1.0 - tau) * *d + tau * s;
                }
            }
            k += 1;
        });
    }

    /// Replaces parameter tensor `k`'s values (checkpoint loading); the length must match.
    pub fn set_param(&mut self, k: usize, values: &[f32]) {
        let mut i = 0;
        self.for_each_param(|p| {
            if i == k {
                assert_eq!(
                    p.w.len(),
                    values.len(),
                    "set_param: tensor {k} ({}) length",
                    p.name
                );
                p.w.copy_from_slice(values);
            }
            i += 1;
        });
    }
}

/// What the chunked passes over the leading run of direct convolutions share.
struct RunPlan<'a> {
    isa: Isa,
    ops: &'a [Op],
    direct: &'a [Option<DirectConv>],
    lens: &'a [usize],
    /// Ops `0..run` are the run.
    run: usize,
    /// Forward without keeping activations (see [`Network::infer`]).
    inference: bool,
}

impl RunPlan<'_> {
    /// Forward of samples `a..b` through the run; `bufs[k]` is this chunk's part of op `k`'s
    /// input buffer (`k = 0..=run`).
    fn forward_chunk(
        &self,
        x: &[f32],
        (a, b): (usize, usize),
        bufs: &mut [&mut [f32]],
        chunk: &mut Chunk,
        mut times: Option<&mut Vec<std::time::Duration>>,
    ) {
        let (lens, run, inference) = (self.lens, self.run, self.inference);
        let l0 = lens[0];
        for n in a..b {
            let j = n - a;
            let xn = &x[n * l0..(n + 1) * l0];
            if n + 1 < b {
                prefetch_l2(&x[(n + 1) * l0..(n + 2) * l0]);
            }
            if !inference {
                bufs[0][j * l0..(j + 1) * l0].copy_from_slice(xn);
            }
            let slot = |k: usize| if !inference || k + 1 == run { j } else { 0 };
            for i in 0..run {
                let t0 = times.as_ref().map(|_| std::time::Instant::now());
                let (head, tail) = bufs.split_at_mut(i + 1);
                let input: &[f32] = if inference && i == 0 {
                    xn
                } else {
                    let si = if i == 0 { j } else { slot(i - 1) };
                    &head[i][si * lens[i]..(si + 1) * lens[i]]
                };
                let so = slot(i);
                conv_forward_sample(
                    self.isa,
                    &self.ops[i],
                    self.direct[i]
                        .as_ref()
                        .expect("the run holds direct convolutions"),
                    input,
                    &mut tail[0][so * lens[i + 1]..(so + 1) * lens[i + 1]],
                    &mut chunk.planes[i],
                );
                if let (Some(t), Some(t0)) = (times.as_deref_mut(), t0) {
                    t[i] += t0.elapsed();
                }
            }
        }
    }

    /// Backward of samples `a..b` through ops `first..run`, last op first for each sample;
    /// `acts[k]` is this chunk's part of activation buffer `first + k`, `grads[k]` of gradient
    /// buffer `first + 1 + k`.
    fn backward_chunk(
        &self,
        first: usize,
        (a, b): (usize, usize),
        acts: &[&[f32]],
        grads: &mut [&mut [f32]],
        chunk: &mut Chunk,
    ) {
        let lens = self.lens;
        for n in a..b {
            let j = n - a;
            if n + 1 < b {
                for (k, act) in acts.iter().enumerate().take(self.run - first) {
                    let l = lens[first + k];
                    prefetch_l2(&act[(j + 1) * l..(j + 2) * l]);
                }
            }
            for i in (first..self.run).rev() {
                let Op::Conv { branches, relu, .. } = &self.ops[i] else {
                    unreachable!("the run holds direct convolutions");
                };
                let d = self.direct[i]
                    .as_ref()
                    .expect("the run holds direct convolutions");
                let (li, lo) = (lens[i], lens[i + 1]);
                let (gl, gr) = grads.split_at_mut(i - first);
                let gin = if i > first {
                    Some(&mut gl[i - first - 1][j * li..(j + 1) * li])
                } else {
                    None
                };
                direct_backward_sample(
                    self.isa,
                    (branches, *relu, d, i),
                    (
                        &acts[i - first][j * li..(j + 1) * li],
                        &acts[i + 1 - first][j * lo..(j + 1) * lo],
                    ),
                    &mut gr[0][j * lo..(j + 1) * lo],
                    gin,
                    chunk,
                );
            }
        }
    }
}

/// Direct convolution `op` (plan `d`) on one sample: phase planes of `input`, then every
/// branch into its channel slice of `output`.
fn conv_forward_sample(
    isa: Isa,
    op: &Op,
    d: &DirectConv,
    input: &[f32],
    output: &mut [f32],
    planes: &mut [f32],
) {
    let Op::Conv { branches, relu, .. } = op else {
        unreachable!("conv_forward_sample on a non-convolution op");
    };
    d.geom.build(isa, input, planes);
    for ((b, taps), pk) in branches.iter().zip(&d.taps).zip(&d.packed) {
        forward_sample(
            isa,
            &d.geom,
            planes,
            taps,
            pk,
            &b.bias.w,
            &mut output[b.offset..][..b.shape.out_len()],
            *relu,
        );
    }
}

/// Starts the direct backward pass of convolution op `i`: packs each phase's weights when the
/// input gradient is wanted, and zeroes every chunk's gradient partials.
#[allow(clippy::too_many_arguments)]
fn direct_backward_begin(
    isa: Isa,
    d: &mut DirectConv,
    branches: &[Branch],
    need_gin: bool,
    tmp: &mut Vec<f32>,
    chunks: &mut [Chunk],
    i: usize,
) {
    if need_gin {
        for ((b, plan), pk) in branches.iter().zip(&d.back).zip(&mut d.back_packed) {
            plan.pack(isa, &b.weight.w, pk, tmp);
        }
    }
    let total: usize = branches
        .iter()
        .map(|b| b.shape.weight_len() * d.geom.lanes)
        .sum();
    let couts: usize = branches.iter().map(|b| b.shape.cout).sum();
    for c in chunks {
        c.dwv[i].clear();
        c.dwv[i].resize(total, 0.0);
        c.dbias[i].clear();
        c.dbias[i].resize(couts, 0.0);
    }
}

/// One sample of the direct backward pass of convolution op `i` (`branches`, fused ReLU, plan
/// `d`): applies the ReLU's mask to `gout`, adds the bias gradients and the lane-wise
/// weight-gradient partials to the chunk's (phase planes built once for all branches) and,
/// when `gin` is given, writes the input gradient.
fn direct_backward_sample(
    isa: Isa,
    (branches, relu, d, i): (&[Branch], bool, &DirectConv, usize),
    (input, output): (&[f32], &[f32]),
    gout: &mut [f32],
    gin: Option<&mut [f32]>,
    chunk: &mut Chunk,
) {
    if relu {
        relu_mask(gout, output);
    }
    let g = &d.geom;
    let lanes = g.lanes;
    let (oh, ow, owv) = (g.oh, g.ow, g.owv());
    let planes = &mut chunk.planes[i];
    g.build(isa, input, planes);
    let mut rest = &mut chunk.dwv[i][..];
    let mut bias = &mut chunk.dbias[i][..];
    for (b, taps) in branches.iter().zip(&d.taps) {
        let (part, tail) = rest.split_at_mut(b.shape.weight_len() * lanes);
        rest = tail;
        let cout = b.shape.cout;
        let (db, btail) = std::mem::take(&mut bias).split_at_mut(cout);
        bias = btail;
        let dy = &gout[b.offset..][..cout * oh * ow];
        for (db, row) in db.iter_mut().zip(dy.chunks_exact(oh * ow)) {
            *db += lane_sum(row);
        }
        // Rows already whole vectors: read the gradient in place; else pad them.
        let (dy, dys) = if ow % lanes == 0 {
            (dy, ow)
        } else {
            let pad = &mut chunk.dypad[..cout * oh * owv];
            for (dst, src) in pad.chunks_exact_mut(owv).zip(dy.chunks_exact(ow)) {
                dst[..ow].copy_from_slice(src);
                dst[ow..].fill(0.0);
            }
            (&pad[..], owv)
        };
        weight_grad_sample(isa, g, planes, taps, dy, dys, cout, part);
    }
    if let Some(dx) = gin {
        dx.fill(0.0);
        for (((b, plan), pk), bp) in branches
            .iter()
            .zip(&d.back)
            .zip(&d.back_packed)
            .zip(&mut chunk.back_planes[i])
        {
            let dy = &gout[b.offset..][..b.shape.out_len()];
            plan.sample(
                isa,
                dy,
                pk,
                bp,
                &mut chunk.back.phases,
                &chunk.back.zeros,
                dx,
            );
        }
    }
}

/// Ends the direct backward pass of convolution op `i`: adds each chunk's partials, in chunk
/// order, to the weight gradients (lanes reduced in a fixed order) and the bias gradients.
fn direct_backward_end(d: &DirectConv, branches: &mut [Branch], chunks: &[Chunk], i: usize) {
    let lanes = d.geom.lanes;
    for c in chunks {
        let (mut rest, mut bias) = (&c.dwv[i][..], &c.dbias[i][..]);
        for b in branches.iter_mut() {
            let (part, tail) = rest.split_at(b.shape.weight_len() * lanes);
            rest = tail;
            reduce_lanes(part, lanes, &mut b.weight.g);
            let (db, btail) = bias.split_at(b.shape.cout);
            bias = btail;
            for (g, &v) in b.bias.g.iter_mut().zip(db) {
                *g += v;
            }
        }
    }
}

/// `Σ v` over 16 interleaved partial sums, added in a fixed order: vectorises (a plain
/// sequential sum cannot, as float addition does not reassociate) and stays deterministic.
fn lane_sum(v: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let mut chunks = v.chunks_exact(16);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += x;
        }
    }
    acc.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

fn relu_mask(g: &mut [f32], y: &[f32]) {
    for (d, &v) in g.iter_mut().zip(y) {
        // A select, not a conditional store, so it vectorises.
        *d = if v > 0.0 { *d } else { 0.0 };
    }
}
