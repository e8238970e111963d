//! The forward pass: whole-batch ops and the chunked leading run of direct convolutions.

use super::*;
use crate::conv::conv2d_forward;
use crate::conv::direct::{forward_sample, pack_weights};
use crate::linear::linear_forward;
use crate::pool::maxpool_forward;
use crate::simd::prefetch_l2;

impl Network {
    /// Runs `batch` samples (`x`: batch x C x H x W, `aux`: batch x aux_inputs) and returns the
    /// outputs (batch x outputs). Keeps every activation for [`Network::backward`] and
    /// [`Network::layer_output`].
    pub fn forward(&mut self, x: &[f32], aux: &[f32], batch: usize) -> &[f32] {
        self.forward_impl(x, aux, batch, true, false, None)
    }

    /// As [`Network::forward`] for inference only (the target network, acting): the input is
    /// read in place and the leading convolutions' intermediate maps of a batch are not kept,
    /// which saves their memory traffic. [`Network::backward`] may not follow; the captures
    /// ([`Network::layer_output`]) stay valid at batch 1.
    pub fn infer(&mut self, x: &[f32], aux: &[f32], batch: usize) -> &[f32] {
        self.forward_impl(x, aux, batch, false, false, None)
    }

    /// As [`Network::infer`] for `batch` independent inputs, row `k` of `out` (`batch x`
    /// [`Network::output_len`]) getting the bits `infer` gives that input at batch 1, whatever
    /// `batch`: the fully connected layers run as matrix-vector products that share each read
    /// of the weights across the rows ([`crate::gemv::gemv_rows`]) instead of a GEMM, whose
    /// blocking may round a row differently. For lockstep evaluation of many episodes with one
    /// network. A network with an im2col convolution (not the direct kernels) runs row by row.
    pub fn infer_rows_into(&mut self, x: &[f32], aux: &[f32], batch: usize, out: &mut Vec<f32>) {
        let im2col = self
            .ops
            .iter()
            .zip(&self.direct)
            .any(|(op, d)| matches!(op, Op::Conv { .. }) && d.is_none());
        out.clear();
        if im2col {
            let (l, a) = (self.lens[0], self.cfg.aux_inputs);
            for n in 0..batch {
                let q = self.infer(&x[n * l..(n + 1) * l], &aux[n * a..(n + 1) * a], 1);
                out.extend_from_slice(q);
            }
        } else {
            let q = self.forward_impl(x, aux, batch, false, true, None);
            out.extend_from_slice(q);
        }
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
        self.forward_impl(x, aux, batch, false, false, Some(times))
    }

    pub(super) fn forward_impl(
        &mut self,
        x: &[f32],
        aux: &[f32],
        batch: usize,
        keep: bool,
        rows: bool,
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
                    if rows {
                        crate::gemv::gemv_rows(
                            crate::simd::isa(),
                            &weight.w,
                            &input[..batch * *inp],
                            *inp,
                            &bias.w,
                            &mut output[..batch * *out],
                            *relu,
                        );
                    } else {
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
}

impl RunPlan<'_> {
    /// Forward of samples `a..b` through the run; `bufs[k]` is this chunk's part of op `k`'s
    /// input buffer (`k = 0..=run`).
    pub(super) fn forward_chunk(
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
}

/// Direct convolution `op` (plan `d`) on one sample: phase planes of `input`, then every
/// branch into its channel slice of `output`.
pub(super) fn conv_forward_sample(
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
