//! Whole networks: the reference CNN-DQN's size, batch-1 against a row of batch 128, the
//! multi-scale branches' capture, end-to-end gradients (fused ReLU, pooling, flatten with aux)
//! against finite differences (the aux inputs' too), target-network copies, and config errors naming the key.

use nav_cnn::{ConvMethod, ModelConfig, Network};

use crate::{REFERENCE, rand_vec};

pub fn reference() -> ModelConfig {
    toml::from_str(REFERENCE).unwrap()
}

#[test]
fn reference_network_has_the_anchor_size() {
    let net = Network::new(&reference(), 42).unwrap();
    assert_eq!(net.param_count(), 279_199);
    assert_eq!(net.flops_per_sample(), 6_295_296); // "6.30 MFLOP" in shared/anchors.md
    assert_eq!(net.output_len(), 15);
}

#[test]
fn batch_one_equals_a_row_of_batch_128() {
    let mut net = Network::new(&reference(), 1).unwrap();
    let x = rand_vec(128 * net.input_len(), 3)
        .iter()
        .map(|v| v.abs())
        .collect::<Vec<_>>();
    let big = net.forward(&x, &[], 128).to_vec();
    for n in [0usize, 17, 127] {
        let one = net.forward(&x[n * 16384..(n + 1) * 16384], &[], 1).to_vec();
        for (a, b) in one.iter().zip(&big[n * 15..(n + 1) * 15]) {
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                "sample {n}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn branch_capture_is_the_concatenation() {
    let mut net = Network::new(&reference(), 2).unwrap();
    let x = rand_vec(2 * net.input_len(), 4);
    net.forward(&x, &[], 2);
    let cat = net.layer_output(0);
    assert_eq!(cat.len(), 2 * 16 * 32 * 32);
    let b3 = net.branch_output(0, 0, 1);
    let b5 = net.branch_output(0, 1, 1);
    assert_eq!(b3.len(), 8 * 1024);
    assert_eq!(b3, &cat[16 * 1024..24 * 1024]);
    assert_eq!(b5, &cat[24 * 1024..32 * 1024]);
    assert!(b3.iter().all(|&v| v >= 0.0), "ReLU is fused into the block");
}

const SMALL: &str = r#"
input = [2, 9, 8]
aux_inputs = 3
init = "xavier"
[[layers]]
kind = "multi_scale"
branches = [{ out = 2, kernel = 3, stride = 1, padding = 1 }, { out = 3, kernel = 5, stride = 1, padding = 2 }]
[[layers]]
kind = "max_pool"
kernel = 2
stride = 2
[[layers]]
kind = "relu"
[[layers]]
kind = "conv"
out = 3
kernel = 3
stride = 2
padding = 1
[[layers]]
kind = "relu"
[[layers]]
kind = "flatten"
[[layers]]
kind = "linear"
out = 6
[[layers]]
kind = "relu"
[[layers]]
kind = "linear"
out = 4
"#;

#[test]
fn end_to_end_gradients_match_finite_differences() {
    // Max pooling comes before the ReLU: pooling over ReLU zeros makes ties that finite
    // differences cannot resolve; this order also exercises an unfused ReLU.
    let cfg: ModelConfig = toml::from_str(SMALL).unwrap();
    let mut net = Network::new(&cfg, 9).unwrap();
    let batch = 3;
    let x = rand_vec(batch * net.input_len(), 11);
    let aux = rand_vec(batch * 3, 12);
    let up = rand_vec(batch * 4, 13);
    net.forward(&x, &aux, batch);
    net.zero_grad();
    net.backward(&up);
    let mut analytic: Vec<Vec<f32>> = Vec::new();
    net.visit_params_mut(|_, _, g| analytic.push(g.to_vec()));
    let loss = |net: &mut Network| -> f64 {
        net.forward(&x, &aux, batch)
            .iter()
            .zip(&up)
            .map(|(a, b)| *a as f64 * *b as f64)
            .sum()
    };
    // A ReLU kink within eps of a pre-activation spoils one difference quotient, so each
    // gradient must match the central difference at one of two step sizes (a wrong gradient
    // matches neither).
    let fd_at = |net: &mut Network, k: usize, i: usize, eps: f32| -> f64 {
        let mut base = Vec::new();
        net.visit_params_mut(|j, w, _| {
            if j == k {
                base = w.to_vec()
            }
        });
        let mut plus = base.clone();
        plus[i] += eps;
        net.set_param(k, &plus);
        let lp = loss(net);
        let mut minus = base.clone();
        minus[i] -= eps;
        net.set_param(k, &minus);
        let lm = loss(net);
        net.set_param(k, &base);
        (lp - lm) / (2.0 * eps as f64)
    };
    let mut checked = 0;
    for (k, grad) in analytic.iter().enumerate() {
        let n = grad.len();
        for i in (0..n).step_by((n / 5).max(1)) {
            let a = grad[i] as f64;
            let fds = [fd_at(&mut net, k, i, 1e-3), fd_at(&mut net, k, i, 1e-4)];
            let ok = fds
                .iter()
                .any(|fd| (a - fd).abs() <= 2e-3 + 2e-2 * fd.abs());
            assert!(
                ok,
                "tensor {k} [{i}]: analytic {a} vs finite differences {fds:?}"
            );
            checked += 1;
        }
    }
    assert!(checked > 40);
}

#[test]
fn target_copy_and_polyak() {
    let cfg = reference();
    let mut online = Network::new(&cfg, 1).unwrap();
    let mut target = Network::new(&cfg, 2).unwrap();
    let x = rand_vec(online.input_len(), 5);
    let a = online.forward(&x, &[], 1).to_vec();
    assert_ne!(a, target.forward(&x, &[], 1).to_vec());
    target.copy_params_from(&online);
    assert_eq!(a, target.forward(&x, &[], 1).to_vec());
    let mut other = Network::new(&cfg, 3).unwrap();
    let mut w0 = Vec::new();
    other.visit_params(|k, _, _, w| {
        if k == 0 {
            w0 = w.to_vec()
        }
    });
    other.polyak_from(&online, 0.25);
    let mut w1 = Vec::new();
    other.visit_params(|k, _, _, w| {
        if k == 0 {
            w1 = w.to_vec()
        }
    });
    let mut wo = Vec::new();
    online.visit_params(|k, _, _, w| {
        if k == 0 {
            wo = w.to_vec()
        }
    });
    for i in 0..w0.len() {
        assert!((w1[i] - (0.75 * w0[i] + 0.25 * wo[i])).abs() < 1e-6);
    }
}

#[test]
fn bad_descriptions_name_the_key() {
    let cases = [
        (
            REFERENCE.replace("kernel = 5", "kernel = 0"),
            "model.layers.0.branches.1.kernel",
        ),
        (
            REFERENCE.replace("padding = 2", "padding = 1"),
            "model.layers.0.branches.1",
        ),
        (
            REFERENCE.replace("kind = \"flatten\"", "kind = \"relu\""),
            "model.layers.7",
        ),
        (
            REFERENCE.replace("input = [4, 64, 64]", "input = [0, 64, 64]"),
            "model.input",
        ),
    ];
    for (text, key) in cases {
        let cfg: ModelConfig = toml::from_str(&text).unwrap();
        let e = Network::new(&cfg, 0).unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
    assert!(
        toml::from_str::<ModelConfig>(
            &REFERENCE.replace("kind = \"flatten\"", "kind = \"flatten\"\nsize = 3")
        )
        .is_err()
    );
    assert!(
        toml::from_str::<ModelConfig>(
            &REFERENCE.replace("kind = \"flatten\"", "kind = \"unflatten\"")
        )
        .is_err()
    );
}

#[test]
fn infer_equals_forward_and_refuses_backward() {
    let mut net = Network::new(&reference(), 5).unwrap();
    let x = rand_vec(6 * net.input_len(), 8);
    let full = net.forward(&x, &[], 6).to_vec();
    let fast = net.infer(&x, &[], 6).to_vec();
    assert_eq!(full, fast, "same kernels, same order: bit-identical");
    let dout = vec![1.0; 6 * 15];
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| net.backward(&dout)));
    assert!(r.is_err(), "backward after infer must refuse");
    // At batch 1 the captures stay valid after infer.
    let one = net.forward(&x[..16384], &[], 1).to_vec();
    let cap = net.layer_output(0).to_vec();
    assert_eq!(net.infer(&x[..16384], &[], 1), &one[..]);
    assert_eq!(net.layer_output(0), &cap[..]);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let x = rand_vec(37 * 16384, 9);
    let run = |threads: nav_cnn::Threads| {
        let mut net = Network::new(&reference(), 6).unwrap();
        net.set_threads(threads);
        let y = net.forward(&x, &[], 37).to_vec();
        let dout: Vec<f32> = (0..37 * 15)
            .map(|i| ((i % 7) as f32 - 3.0) * 0.01)
            .collect();
        net.zero_grad();
        net.backward(&dout);
        let mut g = Vec::new();
        net.visit_grads(|s| g.extend_from_slice(s));
        let yi = net.infer(&x, &[], 37).to_vec();
        (y, g, yi)
    };
    let one = run(nav_cnn::Threads::Seq);
    let two = run(nav_cnn::Threads::Rayon(2));
    assert_eq!(one.0, two.0, "forward");
    assert_eq!(one.1, two.1, "gradients");
    assert_eq!(one.2, two.2, "infer");
    assert_eq!(one.0, one.2, "infer equals forward");
}

#[test]
fn direct_kernels_match_im2col_on_whole_networks() {
    let small: ModelConfig = toml::from_str(SMALL).unwrap();
    for (cfg, batch, aux) in [(reference(), 5, 0), (small, 4, 3)] {
        let mut net = Network::new(&cfg, 3).unwrap();
        let x = rand_vec(batch * net.input_len(), 21);
        let a = rand_vec(batch * aux, 22);
        let dout = rand_vec(batch * net.output_len(), 23);
        let mut pass = |method: ConvMethod| {
            net.set_conv_method(method);
            let y = net.forward(&x, &a, batch).to_vec();
            net.zero_grad();
            net.backward(&dout);
            let mut g = Vec::new();
            net.visit_grads(|s| g.extend_from_slice(s));
            (y, g)
        };
        let (y0, g0) = pass(ConvMethod::Im2col);
        let (y1, g1) = pass(ConvMethod::Direct);
        for (a, b) in y0.iter().zip(&y1).chain(g0.iter().zip(&g1)) {
            assert!((a - b).abs() <= 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}

/// An MLP whose first weight tensor (7500 x 13) is neither a multiple of the 4096-value blocks
/// of `sum_grads_norm` nor of its chunks of eight.
const ODD_MLP: &str = r#"
input = [3, 50, 50]
aux_inputs = 0
init = "kaiming"
[[layers]]
kind = "flatten"
[[layers]]
kind = "linear"
out = 13
[[layers]]
kind = "relu"
[[layers]]
kind = "linear"
out = 5
"#;

fn grads(net: &Network) -> Vec<u32> {
    let mut g = Vec::new();
    net.visit_grads(|s| g.extend(s.iter().map(|v| v.to_bits())));
    g
}

/// The training step's fused passes (`backward_fresh`, `sum_grads_norm`, `clip_grads`) give
/// the bits of the separate ones they replace (`zero_grad` + `backward`, summing the shards
/// tensor by tensor, `grad_norm`, `clip_grad_norm`), over stale gradients, on a CNN with
/// direct and im2col convolutions, the small CNN with aux inputs, and an MLP.
#[test]
fn fused_gradient_passes_are_bit_identical_to_the_separate_ones() {
    let cfgs: [ModelConfig; 3] = [
        reference(),
        toml::from_str(SMALL).unwrap(),
        toml::from_str(ODD_MLP).unwrap(),
    ];
    for cfg in cfgs {
        let (batch, aux) = (5, cfg.aux_inputs);
        let make = || {
            (0..3)
                .map(|_| Network::new(&cfg, 5).unwrap())
                .collect::<Vec<_>>()
        };
        let (mut sep, mut fused) = (make(), make());
        for (k, (a, b)) in sep.iter_mut().zip(fused.iter_mut()).enumerate() {
            let k = k as u64;
            let x = rand_vec(batch * a.input_len(), 30 + k);
            let xa = rand_vec(batch * aux, 40 + k);
            let stale = rand_vec(batch * a.output_len(), 50 + k);
            let dout = rand_vec(batch * a.output_len(), 60 + k);
            for net in [&mut *a, &mut *b] {
                net.forward(&x, &xa, batch);
                net.backward(&stale);
                net.forward(&x, &xa, batch);
            }
            a.zero_grad();
            a.backward(&dout);
            b.backward_fresh(&dout);
            assert_eq!(grads(a), grads(b), "shard {k}: backward_fresh");
        }
        let (p, reps) = sep.split_at_mut(1);
        for rep in reps.iter() {
            let mut g: Vec<&[f32]> = Vec::new();
            rep.visit_grads(|s| g.push(s));
            p[0].visit_params_mut(|k, _, d| d.iter_mut().zip(g[k]).for_each(|(d, s)| *d += s));
        }
        let norm = p[0].grad_norm();
        let (q, qreps) = fused.split_at_mut(1);
        let fnorm = q[0].sum_grads_norm(&qreps.iter().collect::<Vec<_>>());
        assert_eq!(norm.to_bits(), fnorm.to_bits(), "norm of the sum");
        assert_eq!(grads(&p[0]), grads(&q[0]), "summed gradients");
        let max = 0.5 * norm;
        assert_eq!(p[0].clip_grad_norm(max).to_bits(), norm.to_bits());
        assert!(q[0].clip_grads(fnorm, max), "clips at half the norm");
        assert_eq!(grads(&p[0]), grads(&q[0]), "clipped gradients");
        assert!(!q[0].clip_grads(q[0].grad_norm(), 2.0 * norm));
    }
}

/// `infer_rows_into` gives every row the bits of `infer` at batch 1, for any batch: the
/// reference CNN (direct kernels, then the fully connected head), the small CNN with aux
/// inputs, an MLP whose layers are not multiples of the SIMD widths, and a network with
/// im2col convolutions (run row by row).
#[test]
fn infer_rows_gives_every_row_its_batch_one_bits() {
    let cfgs: [(ModelConfig, Option<ConvMethod>); 4] = [
        (reference(), None),
        (toml::from_str(SMALL).unwrap(), None),
        (toml::from_str(ODD_MLP).unwrap(), None),
        (reference(), Some(ConvMethod::Im2col)),
    ];
    for (c, (cfg, method)) in cfgs.into_iter().enumerate() {
        let mut net = Network::new(&cfg, 11).unwrap();
        if let Some(m) = method {
            net.set_conv_method(m);
        }
        let (l, a, o) = (net.input_len(), cfg.aux_inputs, net.output_len());
        for batch in [1usize, 2, 3, 5, 9, 16] {
            let x = rand_vec(batch * l, 70 + batch as u64);
            let xa = rand_vec(batch * a, 80 + batch as u64);
            let mut rows = Vec::new();
            net.infer_rows_into(&x, &xa, batch, &mut rows);
            assert_eq!(rows.len(), batch * o);
            for n in 0..batch {
                let one = net.infer(&x[n * l..(n + 1) * l], &xa[n * a..(n + 1) * a], 1);
                let want: Vec<u32> = one.iter().map(|v| v.to_bits()).collect();
                let got: Vec<u32> = rows[n * o..(n + 1) * o]
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                assert_eq!(got, want, "network {c}, batch {batch}, row {n}");
            }
        }
    }
}

/// ∂L/∂aux against central differences, for L = Σ up·out.
fn check_aux_grad(cfg: &ModelConfig, seed: u64) {
    let mut net = Network::new(cfg, seed).unwrap();
    let (batch, a, outs) = (3, cfg.aux_inputs, net.output_len());
    let x = rand_vec(batch * net.input_len(), seed + 1);
    let aux = rand_vec(batch * a, seed + 2);
    let up = rand_vec(batch * outs, seed + 3);
    net.set_aux_grad(true);
    net.forward(&x, &aux, batch);
    net.backward_fresh(&up);
    let mut got = Vec::new();
    net.aux_grad_into(&mut got);
    assert_eq!(got.len(), batch * a);
    let mut loss = |aux: &[f32]| -> f64 {
        net.forward(&x, aux, batch)
            .iter()
            .zip(&up)
            .map(|(o, u)| f64::from(*o) * f64::from(*u))
            .sum()
    };
    for i in 0..batch * a {
        // A ReLU kink within eps spoils one quotient: either step size must match.
        let ok = [1e-3f32, 1e-4].iter().any(|&h| {
            let (mut p, mut m) = (aux.clone(), aux.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&p) - loss(&m)) / (2.0 * f64::from(h));
            (f64::from(got[i]) - fd).abs() <= 2e-3 + 2e-2 * fd.abs()
        });
        assert!(ok, "aux input {i}: analytic {}", got[i]);
    }
    assert!(
        got.iter().any(|g| g.abs() > 1e-4),
        "the gradient is not all zero"
    );
}

#[test]
fn aux_input_gradients_match_finite_differences() {
    // A convolutional trunk (the critic of soft actor-critic takes the action as aux inputs).
    check_aux_grad(&toml::from_str(SMALL).unwrap(), 21);
    // An MLP, whose first layer must then back-propagate into the flatten.
    let mlp: ModelConfig = toml::from_str(
        r#"
input = [1, 3, 3]
aux_inputs = 2
init = "xavier"
[[layers]]
kind = "flatten"
[[layers]]
kind = "linear"
out = 5
[[layers]]
kind = "relu"
[[layers]]
kind = "linear"
out = 2
"#,
    )
    .unwrap();
    check_aux_grad(&mlp, 31);
}

#[test]
fn aux_gradients_leave_the_parameter_gradients_unchanged() {
    let cfg: ModelConfig = toml::from_str(SMALL).unwrap();
    let (mut plain, mut with) = (
        Network::new(&cfg, 5).unwrap(),
        Network::new(&cfg, 5).unwrap(),
    );
    with.set_aux_grad(true);
    let x = rand_vec(2 * plain.input_len(), 6);
    let aux = rand_vec(2 * 3, 7);
    let up = rand_vec(2 * 4, 8);
    for net in [&mut plain, &mut with] {
        net.forward(&x, &aux, 2);
        net.backward_fresh(&up);
    }
    assert_eq!(grads(&plain), grads(&with));
}

#[test]
fn the_head_only_backward_gives_the_full_backwards_aux_gradient() {
    let cfg: ModelConfig = toml::from_str(SMALL).unwrap();
    let mut net = Network::new(&cfg, 5).unwrap();
    net.set_aux_grad(true);
    let x = rand_vec(3 * net.input_len(), 6);
    let aux = rand_vec(3 * 3, 7);
    let up = rand_vec(3 * 4, 8);
    net.forward(&x, &aux, 3);
    net.backward_fresh(&up);
    let (mut full, mut head) = (Vec::new(), Vec::new());
    net.aux_grad_into(&mut full);
    let after_full = grads(&net);
    // Another pass's gradients in the buffers, then the head-only pass: the head's gradients
    // and the aux gradient are the full pass's, the trunk's stay as the other pass left them.
    let up2 = rand_vec(3 * 4, 9);
    net.forward(&x, &aux, 3);
    net.backward_fresh(&up2);
    let before = grads(&net);
    net.forward(&x, &aux, 3);
    net.backward_to_aux(&up);
    net.aux_grad_into(&mut head);
    assert_eq!(full, head);
    let after_head = grads(&net);
    let mut tensors = Vec::new();
    net.visit_grads(|g| tensors.push(g.len()));
    // SMALL: two multi-scale branches and a conv (weight, bias each), then two linear layers.
    let trunk: usize = tensors[..6].iter().sum();
    assert_eq!(
        after_head[..trunk],
        before[..trunk],
        "the trunk's gradients were touched"
    );
    assert_eq!(
        after_head[trunk..],
        after_full[trunk..],
        "the head's gradients differ"
    );
}
