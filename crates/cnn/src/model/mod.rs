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

mod backward;
mod build;
mod forward;
pub mod onnx;
mod params;
mod plan;
mod report;
mod spec;

pub use spec::*;

use crate::conv::ConvShape;
use crate::conv::direct::BackInput;
use crate::conv::direct::PhaseGeom;
use crate::gemm::Threads;
use crate::pool::PoolShape;
use crate::simd::Isa;

/// How a network's convolutions run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvMethod {
    /// The direct phase-plane kernels (`conv::direct`): the default, and the fast one.
    Direct,
    /// im2col and one faer GEMM per sample (`conv::im2col`): the plain method, kept as the
    /// benchmarks' baseline and the tests' cross-check.
    Im2col,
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
    /// The plans while [`Network::set_conv_method`] has them switched off (all `None` otherwise).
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
    /// Whether [`Network::backward`] also computes the gradient of the auxiliary inputs
    /// ([`Network::set_aux_grad`]).
    aux_grad: bool,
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

impl Network {
    /// The description this network was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// Chooses how convolutions run (default [`ConvMethod::Direct`]).
    pub fn set_conv_method(&mut self, method: ConvMethod) {
        if method == self.conv_method() {
            return;
        }
        std::mem::swap(&mut self.direct, &mut self.direct_off);
        self.packed_ok = false;
    }

    /// How convolutions run now.
    pub fn conv_method(&self) -> ConvMethod {
        if self.direct.iter().any(Option::is_some) {
            ConvMethod::Direct
        } else {
            ConvMethod::Im2col
        }
    }

    /// Sets the parallelism (default one thread): the faer matrix products, and the sample
    /// chunks of the direct convolutions (results do not depend on it).
    pub fn set_threads(&mut self, threads: Threads) {
        self.threads = threads;
    }

    /// Whether [`Network::backward`] also computes ∂L/∂aux, the gradient of the auxiliary
    /// inputs (read it with [`Network::aux_grad_into`]): what a soft actor-critic's actor
    /// needs from a critic that takes the action as an auxiliary input. Off by default. A
    /// convolutional network computes it at no cost (the layer after the flatten already
    /// back-propagates into it); an MLP pays one more product of its first layer.
    pub fn set_aux_grad(&mut self, on: bool) {
        self.aux_grad = on;
    }

    /// Values per input sample (C·H·W).
    pub fn input_len(&self) -> usize {
        self.lens[0]
    }

    /// Outputs per sample.
    pub fn output_len(&self) -> usize {
        self.lens[self.lens.len() - 1]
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
}
