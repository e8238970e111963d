//! Against PyTorch: conv forward/backward (3x3 s1 p1, 5x5 s2 p2, 3x3 s2 p1 batch 2), linear
//! forward/backward, Adam (first step, from a state, three steps) and the DQN TD loss.
//! Vectors and their generating protocol: `shared/vectors/README.md` (f64 references from f32
//! inputs; tolerance atol = rtol = 1e-5 as that README suggests).

use nav_cnn::conv::{ConvShape, conv2d_backward_input, conv2d_backward_weight, conv2d_forward};
use nav_cnn::linear::{linear_backward, linear_forward};
use nav_cnn::{Adam, AdamConfig, LossKind, Threads, q_loss, td_targets};
use serde_json::Value;

fn load(name: &str) -> Option<Value> {
    let dir = nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), "vectors")?;
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    Some(serde_json::from_str(&text).unwrap())
}

fn tensor(v: &Value) -> (Vec<usize>, Vec<f32>) {
    let shape = v["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let data = v["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    (shape, data)
}

fn close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-5 + 1e-5 * w.abs(),
            "{what}[{i}]: {g} vs {w}"
        );
    }
}

fn conv_case(name: &str) {
    let Some(v) = load(name) else { return };
    let (xs, x) = tensor(&v["input"]);
    let (ws, w) = tensor(&v["weight"]);
    let (_, b) = tensor(&v["bias"]);
    let (_, up) = tensor(&v["upstream"]);
    let sh = ConvShape {
        cin: xs[1],
        cout: ws[0],
        kernel: ws[2],
        stride: v["stride"][0].as_u64().unwrap() as usize,
        padding: v["padding"][0].as_u64().unwrap() as usize,
        in_h: xs[2],
        in_w: xs[3],
    };
    let batch = xs[0];
    let mut col = vec![0.0; sh.scratch_len()];
    let mut out = vec![0.0; batch * sh.out_len()];
    conv2d_forward(
        &sh,
        &x,
        &w,
        &b,
        batch,
        &mut out,
        sh.out_len(),
        false,
        &mut col,
        Threads::Seq,
    );
    close(&out, &tensor(&v["output"]).1, &format!("{name} output"));
    let (mut dw, mut db) = (vec![0.0; w.len()], vec![0.0; b.len()]);
    conv2d_backward_weight(
        &sh,
        &x,
        &up,
        sh.out_len(),
        batch,
        &mut dw,
        &mut db,
        &mut col,
        Threads::Seq,
    );
    close(
        &dw,
        &tensor(&v["grad_weight"]).1,
        &format!("{name} grad_weight"),
    );
    close(
        &db,
        &tensor(&v["grad_bias"]).1,
        &format!("{name} grad_bias"),
    );
    let mut dx = vec![0.0; x.len()];
    conv2d_backward_input(
        &sh,
        &w,
        &up,
        sh.out_len(),
        batch,
        &mut dx,
        &mut col,
        Threads::Seq,
    );
    close(
        &dx,
        &tensor(&v["grad_input"]).1,
        &format!("{name} grad_input"),
    );
}

#[test]
fn conv_3x3_stride1_pad1() {
    conv_case("conv2d_3x3_s1_p1.json");
}

#[test]
fn conv_5x5_stride2_pad2() {
    conv_case("conv2d_5x5_s2_p2.json");
}

#[test]
fn conv_3x3_stride2_pad1_batch2() {
    conv_case("conv2d_3x3_s2_p1_batch2.json");
}

#[test]
fn linear_forward_backward() {
    let Some(v) = load("linear.json") else { return };
    let (xs, x) = tensor(&v["input"]);
    let (ws, w) = tensor(&v["weight"]);
    let (_, b) = tensor(&v["bias"]);
    let (_, up) = tensor(&v["upstream"]);
    let dims = (xs[0], xs[1], ws[0]);
    let mut y = vec![0.0; xs[0] * ws[0]];
    linear_forward(&x, &w, &b, dims, &mut y, false, Threads::Seq);
    close(&y, &tensor(&v["output"]).1, "linear output");
    let (mut dw, mut db, mut dx) = (vec![0.0; w.len()], vec![0.0; b.len()], vec![0.0; x.len()]);
    linear_backward(
        &x,
        &w,
        &up,
        dims,
        &mut dw,
        &mut db,
        Some(&mut dx),
        Threads::Seq,
    );
    close(&dw, &tensor(&v["grad_weight"]).1, "linear grad_weight");
    close(&db, &tensor(&v["grad_bias"]).1, "linear grad_bias");
    close(&dx, &tensor(&v["grad_input"]).1, "linear grad_input");
}

fn adam_case(name: &str) {
    let Some(v) = load(name) else { return };
    let h = &v["hyper"];
    let cfg = AdamConfig {
        lr: h["lr"].as_f64().unwrap() as f32,
        beta1: h["betas"][0].as_f64().unwrap() as f32,
        beta2: h["betas"][1].as_f64().unwrap() as f32,
        eps: h["eps"].as_f64().unwrap() as f32,
        weight_decay: h["weight_decay"].as_f64().unwrap() as f32,
    };
    let (_, mut p) = tensor(&v["param"]);
    let mut adam = Adam::new(cfg, &[p.len()]);
    adam.step = v["step_before"].as_u64().unwrap();
    adam.m[0] = tensor(&v["exp_avg"]).1;
    adam.v[0] = tensor(&v["exp_avg_sq"]).1;
    let grads: Vec<Vec<f32>> = match v.get("grads") {
        Some(gs) => gs.as_array().unwrap().iter().map(|g| tensor(g).1).collect(),
        None => vec![tensor(&v["grad"]).1],
    };
    let after = v["after"].as_array().unwrap();
    assert_eq!(after.len(), grads.len());
    for (g, a) in grads.iter().zip(after) {
        adam.begin_step();
        adam.update(0, &mut p, g);
        assert_eq!(adam.step, a["step"].as_u64().unwrap());
        close(&p, &tensor(&a["param"]).1, &format!("{name} param"));
        close(
            &adam.m[0],
            &tensor(&a["exp_avg"]).1,
            &format!("{name} exp_avg"),
        );
        close(
            &adam.v[0],
            &tensor(&a["exp_avg_sq"]).1,
            &format!("{name} exp_avg_sq"),
        );
    }
}

#[test]
fn adam_first_step() {
    adam_case("adam_first_step.json");
}

#[test]
fn adam_from_state_bias_correction() {
    adam_case("adam_from_state.json");
}

#[test]
fn adam_three_steps() {
    adam_case("adam_three_steps.json");
}

#[test]
fn dqn_td_targets_and_losses() {
    let Some(v) = load("dqn_td_loss.json") else {
        return;
    };
    let (qs, q) = tensor(&v["q_online"]);
    let (_, qn) = tensor(&v["q_target_next"]);
    let (_, r) = tensor(&v["rewards"]);
    let (_, done) = tensor(&v["done"]);
    let terminated: Vec<bool> = done.iter().map(|&d| d != 0.0).collect();
    let actions: Vec<usize> = v["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_u64().unwrap() as usize)
        .collect();
    let na = qs[1];
    let mut y = vec![0.0; qs[0]];
    td_targets(
        &r,
        &qn,
        &terminated,
        v["gamma"].as_f64().unwrap() as f32,
        na,
        &mut y,
    );
    close(&y, &tensor(&v["target_y"]).1, "target_y");
    let mut dq = vec![0.0; q.len()];
    let l = q_loss(&q, &actions, &y, na, LossKind::Mse, &mut dq);
    assert!((l as f64 - v["loss_mse"].as_f64().unwrap()).abs() < 1e-5);
    close(&dq, &tensor(&v["grad_q_online_mse"]).1, "grad mse");
    let l = q_loss(&q, &actions, &y, na, LossKind::Huber, &mut dq);
    assert!((l as f64 - v["loss_huber"].as_f64().unwrap()).abs() < 1e-5);
    close(&dq, &tensor(&v["grad_q_online_huber"]).1, "grad huber");
}
