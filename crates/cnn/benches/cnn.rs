//! Criterion benchmarks of `nav-cnn` on the reference network of `shared/anchors.md`:
//! batch-1 forward (ours and the im2col + faer baseline), batch-128 forward, and one DQN train
//! step at batch 128 (1 thread).
//! `nav bench cnn` prints the same figures with per-op GFLOP/s; `scripts/bench_torch.py` runs
//! the same shapes in PyTorch and ONNX Runtime for the side-by-side comparison.

// Benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nav_cnn::bench_fixtures::inputs;
use nav_cnn::qstep::{Batch, StepConfig, StepScratch, dqn_step};
use nav_cnn::{Adam, AdamConfig, LossKind, ModelConfig, Network};

/// The paper's network (the `[model]` table of the embedded default config).
fn reference() -> ModelConfig {
    ModelConfig::paper()
}

fn bench(c: &mut Criterion) {
    let cfg = reference();
    let mut net = Network::new(&cfg, 1).unwrap();
    let x1 = inputs(net.input_len(), 2);
    c.bench_function("forward_b1", |b| {
        b.iter(|| black_box(net.infer(black_box(&x1), &[], 1)[0]))
    });
    // Baseline: the same network with its convolutions by im2col + faer GEMM.
    let mut naive = Network::new(&cfg, 1).unwrap();
    naive.set_conv_method(nav_cnn::ConvMethod::Im2col);
    c.bench_function("forward_b1_im2col_baseline", |b| {
        b.iter(|| black_box(naive.infer(black_box(&x1), &[], 1)[0]))
    });
    let x128 = inputs(128 * net.input_len(), 3);
    let mut g = c.benchmark_group("batch128");
    g.sample_size(10);
    g.bench_function("forward_b128", |b| {
        b.iter(|| black_box(net.forward(black_box(&x128), &[], 128)[0]))
    });
    let mut target = Network::new(&cfg, 4).unwrap();
    let next = inputs(128 * net.input_len(), 5);
    let actions: Vec<usize> = (0..128).map(|i| i % 15).collect();
    let rewards = inputs(128, 6);
    let terminated: Vec<bool> = (0..128).map(|i| i % 10 == 0).collect();
    let batch = Batch {
        obs: &x128,
        obs_aux: &[],
        next_obs: &next,
        next_aux: &[],
        actions: &actions,
        rewards: &rewards,
        terminated: &terminated,
    };
    let step = StepConfig {
        gamma: 0.99,
        loss: LossKind::Mse,
        grad_clip: None,
        double_dqn: false,
    };
    let mut adam = Adam::new(
        AdamConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        },
        &net.param_sizes(),
    );
    let mut scratch = StepScratch::default();
    g.bench_function("dqn_train_step_b128", |b| {
        b.iter(|| {
            black_box(dqn_step(
                &mut net,
                &mut target,
                &mut adam,
                &batch,
                &step,
                &mut scratch,
            ))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
