//! `nav-cnn`: the deep-learning engine of the toolkit, small and exact: NCHW f32 kernels
//! (convolution, max pooling, linear, ReLU, the multi-scale block of paper eq. 2), networks
//! described in TOML, Adam, Q-learning losses, the tanh-squashed Gaussian of soft
//! actor-critic (`squash`) and `safetensors` checkpoints.
//!
//! Where the time goes decides what is hand-written. Convolutions run on direct kernels over
//! phase planes (`conv::direct`: forward, weight and input gradients with no im2col matrix), written once over a `Vector` trait of intrinsics (`simd`) and
//! dispatched at run time to AVX-512, AVX2+FMA or portable code: on the reference network they
//! take the batch-1 forward from 374 µs (im2col + faer, `shared/anchors.md`) to about 75 µs, and
//! `nav bench cnn` measures both in the same run. Batch-1 linear layers use a hand-written GEMV
//! (`gemv`); batched linear layers and the im2col path, kept as a baseline and cross-check,
//! use `faer`'s GEMM, which we do not beat at those shapes. Checkpoints use the `safetensors`
//! crate so PyTorch can read them. The per-sample loops allocate nothing once a batch size has
//! been seen (a batched call makes a few small bookkeeping vectors), and results are
//! bit-identical whatever the thread count. This crate knows nothing about
//! physics, grids or our other crates.
//!
//! # Quick start
//!
//! ```
//! use nav_cnn::{ModelConfig, Network};
//! let cfg = ModelConfig::paper(); // the multi-scale Q-network of the paper
//! let mut net = Network::new(&cfg, 42)?;
//! let map = vec![0.0f32; net.input_len()]; // one 4 x 64 x 64 local map
//! let q = net.infer(&map, &[], 1);
//! assert_eq!(q.len(), 15); // one Q-value per (v, ω) action
//! # Ok::<(), nav_cnn::CnnError>(())
//! ```
//!
//! More in `crates/cnn/examples/` (`cargo run --release -p nav-cnn --example q_values`).

#[cfg(feature = "bench-fixtures")]
pub mod bench_fixtures;
pub mod checkpoint;
pub mod conv;
pub mod error;
pub mod gemm;
pub mod gemv;
pub mod linear;
pub mod loss;
pub mod model;
pub mod optim;
pub mod pool;
pub mod qstep;
pub mod simd;
pub mod squash;

pub use checkpoint::Checkpoint;
pub use error::{CnnError, Result};
pub use gemm::Threads;
pub use loss::{LossKind, margin_loss, q_loss, td_targets};
pub use model::onnx;
pub use model::{ConvMethod, ConvSpec, Init, LayerSpec, ModelConfig, Network};
pub use optim::{Adam, AdamConfig, AdamPath};
