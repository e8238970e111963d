//! `nav-cnn`: the deep-learning engine of the toolkit, small and exact: NCHW f32 kernels
//! (convolution, max pooling, linear, ReLU, the multi-scale block of paper eq. 2), networks
//! described in TOML, Adam, Q-learning losses and `safetensors` checkpoints.
//!
//! Matrix products run on `faer` (runtime-dispatched AVX2/AVX-512 GEMMs, no compile-time
//! target flags); the layout work around them (im2col into reused buffers, bias and ReLU fused
//! into one pass) is written here, because that is where a CPU conv net spends its time
//! (`shared/anchors.md`). Checkpoints use the `safetensors` crate so PyTorch can read them.
//! Hot paths allocate nothing once a batch size has been seen. This crate knows nothing about
//! physics, grids or our other crates.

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

pub use checkpoint::Checkpoint;
pub use error::{CnnError, Result};
pub use gemm::Threads;
pub use loss::{LossKind, q_loss, td_targets};
pub use model::{ConvSpec, Init, LayerSpec, ModelConfig, Network};
pub use optim::{Adam, AdamConfig};
