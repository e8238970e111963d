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
