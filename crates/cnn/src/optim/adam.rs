//! Adam (Kingma & Ba) exactly as PyTorch's `torch.optim.Adam` (no amsgrad): with `t` the step
//! number after incrementing,
//! `m = β1·m + (1−β1)·g`, `v = β2·v + (1−β2)·g²`,
//! `p −= (lr / (1 − β1ᵗ)) · m / (√v / √(1 − β2ᵗ) + ε)`; weight decay adds `wd·p` to `g` first.

/// Adam hyper-parameters (`[train.adam]` in the config).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate (paper: 1e-4).
    pub lr: f32,
    /// First-moment decay β1 (0.9).
    pub beta1: f32,
    /// Second-moment decay β2 (0.999).
    pub beta2: f32,
    /// ε added to the bias-corrected √v (1e-8).
    pub eps: f32,
    /// L2 weight decay added to the gradient (0 = off).
    pub weight_decay: f32,
}

/// Adam state: a first and second moment per parameter tensor, and the step count.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Hyper-parameters.
    pub cfg: AdamConfig,
    /// Steps taken.
    pub step: u64,
    /// First moments, one vector per parameter tensor.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// Fresh state (step 0, zero moments) for tensors of the given sizes.
    pub fn new(cfg: AdamConfig, sizes: &[usize]) -> Self {
        Self {
            cfg,
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Starts a step: increments `t`. Call once, then [`Adam::update`] for every tensor.
    pub fn begin_step(&mut self) {
        self.step += 1;
    }

    /// Updates parameter tensor `k` in place from its gradient.
    pub fn update(&mut self, k: usize, param: &mut [f32], grad: &[f32]) {
        let c = self.cfg;
        assert_eq!(
            param.len(),
            grad.len(),
            "adam: tensor {k} param/grad lengths"
        );
        assert!(self.step > 0, "adam: begin_step() before update()");
        let t = self.step as i32;
        // Bias corrections in f64, as PyTorch computes them in Python floats.
        let bc1 = 1.0 - (c.beta1 as f64).powi(t);
        let bc2 = 1.0 - (c.beta2 as f64).powi(t);
        let step_size = (c.lr as f64 / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let (m, v) = (&mut self.m[k], &mut self.v[k]);
        assert!(
            m.len() == param.len() && v.len() == param.len(),
            "adam: tensor {k} state lengths"
        );
        // Zipped iterators carry no bounds checks, so LLVM vectorises the sqrt and the
        // division (vsqrtps / vdivps, exactly rounded per lane like the scalar ops): the
        // indexed loop this replaces ran one dependent sqrt + div per element and took most
        // of an MLP's train step (4.3M parameters).
        for (((p, &gr), mi), vi) in param
            .iter_mut()
            .zip(grad)
            .zip(m.iter_mut())
            .zip(v.iter_mut())
        {
            let g = gr + c.weight_decay * *p;
            *mi = c.beta1 * *mi + (1.0 - c.beta1) * g;
            *vi = c.beta2 * *vi + (1.0 - c.beta2) * g * g;
            let denom = vi.sqrt() / bc2_sqrt + c.eps;
            *p -= step_size * *mi / denom;
        }
    }
}
