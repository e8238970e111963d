//! Building a [`Network`] from its description: parameters, ops, buffers and plans.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::simd::isa;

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
            aux_grad: false,
        })
    }
}
