//! The backward pass: parameter gradients (the input gradient is not computed).

use super::*;
use crate::conv::direct::{reduce_lanes, weight_grad_sample};
use crate::conv::{conv2d_backward_input, conv2d_backward_weight};
use crate::linear::linear_backward_into;
use crate::pool::maxpool_backward;
use crate::simd::prefetch_l2;

impl Network {
    /// Sets every parameter gradient to zero.
    pub fn zero_grad(&mut self) {
        self.for_each_param(|p| p.g.fill(0.0));
    }

    /// Back-propagates `dout` (batch x outputs, for the batch of the last forward pass) and
    /// accumulates the parameter gradients. The gradient of the network input is not computed.
    pub fn backward(&mut self, dout: &[f32]) {
        self.backward_pass(dout, false, false);
    }

    /// [`Network::zero_grad`] then [`Network::backward`], bit for bit, without the pass that
    /// zeroes the fully connected weights' gradients: their GEMM writes the gradient instead
    /// of adding to it. For an MLP on a 64x64x4 input (4.2M weights in its first layer) the
    /// zeroing was 7 % of a training step. The other tensors are zeroed as before (their
    /// kernels accumulate over samples or branches).
    pub fn backward_fresh(&mut self, dout: &[f32]) {
        for op in &mut self.ops {
            match op {
                Op::Conv { branches, .. } => {
                    for b in branches {
                        b.weight.g.fill(0.0);
                        b.bias.g.fill(0.0);
                    }
                }
                Op::Linear { bias, .. } => bias.g.fill(0.0),
                _ => {}
            }
        }
        self.backward_pass(dout, true, false);
    }

    /// Back-propagates `dout` through the layers after the flatten only, for ∂L/∂aux
    /// ([`Network::aux_grad_into`]; needs [`Network::set_aux_grad`] on): the gradients of
    /// those layers' parameters are written as [`Network::backward_fresh`] writes them, those
    /// of the layers before the flatten (a convolutional trunk) are left as they were. What a
    /// soft actor-critic's actor needs from a critic, without the trunk's backward.
    ///
    /// # Panics
    /// Without a flatten, or with `set_aux_grad` off.
    pub fn backward_to_aux(&mut self, dout: &[f32]) {
        assert!(
            self.aux_grad,
            "backward_to_aux: call set_aux_grad(true) first"
        );
        let f = self
            .flatten_op()
            .expect("backward_to_aux: the network has no flatten");
        for op in &mut self.ops[f..] {
            if let Op::Linear { bias, .. } = op {
                bias.g.fill(0.0);
            }
        }
        self.backward_pass(dout, true, true);
    }

    /// The index of the flatten op, where the auxiliary inputs join.
    fn flatten_op(&self) -> Option<usize> {
        self.ops
            .iter()
            .position(|op| matches!(op, Op::Flatten { .. }))
    }

    /// ∂L/∂aux of the last [`Network::backward`] (batch x `aux_inputs`, row-major) into `out`,
    /// for the `dout` it was given. Needs [`Network::set_aux_grad`] on before that pass.
    pub fn aux_grad_into(&self, out: &mut Vec<f32>) {
        let a = self.cfg.aux_inputs;
        out.clear();
        if a == 0 {
            return;
        }
        assert!(
            self.aux_grad,
            "aux_grad_into: call set_aux_grad(true) before the backward pass"
        );
        let f = self
            .flatten_op()
            .expect("validation requires a flatten to join aux inputs");
        let Op::Flatten { features } = self.ops[f] else {
            unreachable!("flatten_op finds a flatten");
        };
        let g = &self.grads[f + 1];
        for s in 0..self.batch {
            let row = s * (features + a) + features;
            out.extend_from_slice(&g[row..row + a]);
        }
    }

    /// The backward pass; `fresh`: the linear weights' gradients are written, not accumulated;
    /// `head_only`: it stops at the flatten (after writing the flatten's output gradient).
    fn backward_pass(&mut self, dout: &[f32], fresh: bool, head_only: bool) {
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
        let mut first = self
            .ops
            .iter()
            .position(|op| matches!(op, Op::Conv { .. } | Op::Linear { .. }))
            .unwrap_or(n);
        if self.aux_grad && self.cfg.aux_inputs > 0 {
            // The op after the flatten must back-propagate into it (an MLP's first layer).
            if let Some(f) = self.flatten_op() {
                first = first.min(f);
            }
        }
        // The leading run of direct convolutions (the forward pass went sample by sample
        // through it) goes back sample by sample too, so each sample's gradients stay in cache
        // from one op to the next.
        let run = self.direct.iter().take_while(|d| d.is_some()).count();
        let deep = first.max(run.min(n));
        let lo = match (head_only, self.flatten_op()) {
            (true, Some(f)) => f + 1,
            _ => deep,
        };
        for i in (lo..n).rev() {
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
                    linear_backward_into(
                        input,
                        &weight.w,
                        gout,
                        (batch, *inp, *out),
                        (&mut weight.g, &mut bias.g),
                        gin.map(|g| &mut g[..]),
                        !fresh,
                        threads,
                    );
                }
            }
        }
        if !head_only && deep > first {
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
}

impl RunPlan<'_> {
    /// Backward of samples `a..b` through ops `first..run`, last op first for each sample;
    /// `acts[k]` is this chunk's part of activation buffer `first + k`, `grads[k]` of gradient
    /// buffer `first + 1 + k`.
    pub(super) fn backward_chunk(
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

/// Starts the direct backward pass of convolution op `i`: packs each phase's weights when the
/// input gradient is wanted, and zeroes every chunk's gradient partials.
#[allow(clippy::too_many_arguments)]
pub(super) fn direct_backward_begin(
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
pub(super) fn direct_backward_sample(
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
pub(super) fn direct_backward_end(
    d: &DirectConv,
    branches: &mut [Branch],
    chunks: &[Chunk],
    i: usize,
) {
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
pub(super) fn lane_sum(v: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let mut chunks = v.chunks_exact(16);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += x;
        }
    }
    acc.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

pub(super) fn relu_mask(g: &mut [f32], y: &[f32]) {
    for (d, &v) in g.iter_mut().zip(y) {
        // A select, not a conditional store, so it vectorises.
        *d = if v > 0.0 { *d } else { 0.0 };
    }
}
