//! FLOP counts and op labels for reports and benchmarks.

use super::*;

impl Op {
    /// Forward FLOPs per sample (multiply-adds of convolutions and linear layers, counted as 2).
    fn flops(&self) -> u64 {
        match self {
            Op::Conv { branches, .. } => branches.iter().map(|b| b.shape.flops()).sum(),
            Op::Linear { inp, out, .. } => 2 * (*inp * *out) as u64,
            Op::Relu | Op::MaxPool { .. } | Op::Flatten { .. } => 0,
        }
    }

    /// A short description for reports (`conv [3x3 4->16 s1 | 5x5 4->16 s1] +relu`).
    fn label(&self) -> String {
        let relu = |on: bool| if on { " +relu" } else { "" };
        match self {
            Op::Conv {
                branches, relu: r, ..
            } => {
                let k: Vec<String> = branches
                    .iter()
                    .map(|b| {
                        let s = &b.shape;
                        format!(
                            "{}x{} {}->{} s{}",
                            s.kernel, s.kernel, s.cin, s.cout, s.stride
                        )
                    })
                    .collect();
                format!("conv [{}]{}", k.join(" | "), relu(*r))
            }
            Op::Relu => "relu".into(),
            Op::MaxPool { shape, .. } => format!("max_pool {}", shape.kernel),
            Op::Flatten { .. } => "flatten".into(),
            Op::Linear {
                inp, out, relu: r, ..
            } => format!("linear {inp}->{out}{}", relu(*r)),
        }
    }
}

impl Network {
    /// Forward FLOPs per sample (multiply-adds of convolutions and linear layers, counted as 2).
    pub fn flops_per_sample(&self) -> u64 {
        self.ops.iter().map(Op::flops).sum()
    }

    /// Per-layer (config layer index, description, FLOPs per sample) for reports.
    pub fn layer_flops(&self) -> Vec<(usize, String, u64)> {
        let mut out = Vec::new();
        for (i, layer) in self.cfg.layers.iter().enumerate() {
            let first = self.layer_op.iter().position(|&o| o == self.layer_op[i]) == Some(i);
            let f = self.ops[self.layer_op[i]].flops();
            if first && f > 0 {
                out.push((i, format!("{layer:?}"), f));
            }
        }
        out
    }

    /// A label and the forward FLOPs per sample of each fused op, in order.
    pub fn op_labels(&self) -> Vec<(String, u64)> {
        self.ops.iter().map(|op| (op.label(), op.flops())).collect()
    }
}
