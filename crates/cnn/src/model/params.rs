//! Parameter access: visitors, counts, optimiser steps, gradient norms and copies.

use super::*;

impl Network {
    /// Total number of parameters.
    pub fn param_count(&self) -> usize {
        let mut n = 0;
        self.for_each_param_ref(|p| n += p.w.len());
        n
    }

    pub(super) fn for_each_param(&mut self, mut f: impl FnMut(&mut Param)) {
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
    pub(super) fn params(&self) -> Vec<&Param> {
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

    pub(super) fn for_each_param_ref(&self, mut f: impl FnMut(&Param)) {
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
        self.for_each_param_ref(|p| s += squares(&p.g));
        s.sqrt() as f32
    }

    /// Adds the gradients of `others` (same description), in their order, to this network's
    /// and returns the global L2 norm of the sums: what summing shard by shard and then
    /// [`Network::grad_norm`] give, bit for bit, in one pass over the gradients instead of
    /// one per shard plus one (for an MLP's 4.3M parameters each pass is 17 MiB read and
    /// written).
    pub fn sum_grads_norm(&mut self, others: &[&Network]) -> f32 {
        for o in others {
            assert_eq!(
                self.cfg, o.cfg,
                "sum_grads_norm: networks of different descriptions"
            );
        }
        let srcs: Vec<Vec<&[f32]>> = others
            .iter()
            .map(|o| o.params().into_iter().map(|p| &p.g[..]).collect())
            .collect();
        let (mut s, mut k) = (0.0f64, 0);
        // Blocks of 4096 values: the sums are still in L1 when their squares are taken.
        const BLOCK: usize = 4096;
        self.for_each_param(|p| {
            // The same partial sums, in the same order, as `squares`: BLOCK is a multiple of
            // 8, so the blocks' chunks of eight are the tensor's, and only the last block
            // can leave a remainder.
            let mut lanes = [0.0f64; 8];
            let mut rest = 0.0f64;
            for (b, block) in p.g.chunks_mut(BLOCK).enumerate() {
                for src in &srcs {
                    let from = &src[k][b * BLOCK..b * BLOCK + block.len()];
                    for (d, &x) in block.iter_mut().zip(from) {
                        *d += x;
                    }
                }
                let chunks = block.chunks_exact(8);
                rest = chunks
                    .remainder()
                    .iter()
                    .map(|&x| f64::from(x) * f64::from(x))
                    .sum::<f64>();
                for c in chunks {
                    for (l, &x) in lanes.iter_mut().zip(c) {
                        *l += f64::from(x) * f64::from(x);
                    }
                }
            }
            s += lanes.iter().sum::<f64>() + rest;
            k += 1;
        });
        s.sqrt() as f32
    }

    /// Scales the gradients so that their global norm is at most `max_norm` (as PyTorch's
    /// `clip_grad_norm_`); returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f32) -> f32 {
        let norm = self.grad_norm();
        self.clip_grads(norm, max_norm);
        norm
    }

    /// [`Network::clip_grad_norm`] given the gradients' global norm `norm` (from
    /// [`Network::grad_norm`] or [`Network::sum_grads_norm`]): scales them by
    /// `max_norm / (norm + 1e-6)` when `norm > max_norm`. Returns whether it scaled.
    pub fn clip_grads(&mut self, norm: f32, max_norm: f32) -> bool {
        let clip = norm > max_norm && norm > 0.0;
        if clip {
            let scale = max_norm / (norm + 1e-6);
            self.for_each_param(|p| p.g.iter_mut().for_each(|g| *g *= scale));
        }
        clip
    }

    /// Exchanges the gradients of `self` and `other` (same description), tensor by tensor,
    /// without copying any value (a data-parallel shard run on one network keeps its
    /// gradients in another). Parameters are not touched.
    pub fn swap_grads(&mut self, other: &mut Network) {
        assert_eq!(
            self.cfg, other.cfg,
            "swap_grads: networks of different descriptions"
        );
        let mut mine = Vec::new();
        for op in &mut self.ops {
            params_of(op, &mut mine);
        }
        let mut theirs = Vec::new();
        for op in &mut other.ops {
            params_of(op, &mut theirs);
        }
        for (a, b) in mine.into_iter().zip(theirs) {
            assert_eq!(a.g.len(), b.g.len(), "swap_grads: tensor {} length", a.name);
            std::mem::swap(&mut a.g, &mut b.g);
        }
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

/// Pushes the parameter tensors of `op`, in the checkpoint's order.
fn params_of<'a>(op: &'a mut Op, out: &mut Vec<&'a mut Param>) {
    match op {
        Op::Conv { branches, .. } => {
            for b in branches {
                out.push(&mut b.weight);
                out.push(&mut b.bias);
            }
        }
        Op::Linear { weight, bias, .. } => {
            out.push(weight);
            out.push(bias);
        }
        _ => {}
    }
}

/// Sum of the squares of `g` in `f64`: eight partial sums over chunks of eight (in lane
/// order), then the remainder.
fn squares(g: &[f32]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let chunks = g.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, &x) in lanes.iter_mut().zip(c) {
            *l += f64::from(x) * f64::from(x);
        }
    }
    lanes.iter().sum::<f64>()
        + rest
            .iter()
            .map(|&x| f64::from(x) * f64::from(x))
            .sum::<f64>()
}
