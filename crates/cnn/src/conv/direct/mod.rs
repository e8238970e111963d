//! Direct convolution on phase planes: the forward pass and the weight gradient without an
//! im2col matrix (`shared/anchors.md`: a naive im2col spent 225 of 374 µs of the batch-1
//! forward writing and re-reading that matrix).
//!
//! One sample's input is zero-padded and split into `s²` phase planes per channel,
//! `P[ci][py][px][r][c] = Xpad[r·s + py][c·s + px]`, once for all branches of a multi-scale
//! block. Tap `(ky, kx)` of output `(oy, ox)` then reads `P[ci][ky % s][kx % s][oy + ky / s][ox +
//! kx / s]`, so `W` neighbouring outputs along `ox` read one contiguous vector: every tap of the
//! kernel is a plain unaligned load at a precomputed offset, with no bounds tests (the padding
//! holds the zeros) and no stride-`s` gathers. Branches with less padding than the block's
//! widest one read the same planes with their taps shifted by the difference.
//!
//! The forward kernel keeps a tile of `CB` output channels x `R` output vectors in registers;
//! per tap it does `R` loads, `CB` weight broadcasts and `CB·R` fused multiply-adds, then adds
//! the bias and applies the ReLU while storing (one pass over the output). The weight-gradient
//! kernel keeps `CB` channels x `RT` taps of lane-wise partial sums in registers over all output
//! positions, adds them to a lane-wise buffer per sample and reduces the lanes once per batch, in
//! a fixed order: results do not depend on anything but the inputs.
//!
//! Files: `planes` (the phase-plane layout, shared by every pass), `forward`, `backward_weight`
//! and `backward_input` (the input gradient, which runs the forward kernel on each phase).

mod backward_input;
mod backward_weight;
mod forward;
mod planes;

pub use backward_input::BackInput;
pub use backward_weight::{reduce_lanes, weight_grad_sample};
pub use forward::{channel_tile, forward_sample, pack_weights};
pub use planes::PhaseGeom;

#[cfg(test)]
pub(crate) mod tests;
