//! The soft actor-critic's gradients against central differences (the critics' loss, and the
//! actor's loss through the tanh squash, its log-probability correction, the minimum of the
//! twin critics and their action inputs), its temperature update, determinism, and a
//! one-step task it must learn.

use super::*;

const TINY: &str = r#"
input = [1, 4, 4]
aux_inputs = 0
init = "xavier"
[[layers]]
kind = "conv"
out = 2
kernel = 3
stride = 1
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
out = 15
"#;

const AUX: usize = 3;

fn tiny() -> ModelConfig {
    toml::from_str(TINY).unwrap()
}

fn rand_vec(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| (r.random::<f32>() * 2.0 - 1.0) * scale)
        .collect()
}

struct Owned {
    obs: Vec<f32>,
    aux: Vec<f32>,
    next_obs: Vec<f32>,
    next_aux: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    discount: Vec<f32>,
}

impl Owned {
    fn new(n: usize, seed: u64) -> Self {
        Self {
            obs: rand_vec(n * 16, seed, 1.0),
            aux: rand_vec(n * AUX, seed + 1, 1.0),
            next_obs: rand_vec(n * 16, seed + 2, 1.0),
            next_aux: rand_vec(n * AUX, seed + 3, 1.0),
            actions: rand_vec(n * ACTION_DIM, seed + 4, 0.9),
            rewards: rand_vec(n, seed + 5, 2.0),
            discount: (0..n)
                .map(|i| if i % 3 == 0 { 0.0 } else { 0.99 })
                .collect(),
        }
    }
    fn batch(&self) -> SacBatch<'_> {
        SacBatch {
            obs: &self.obs,
            obs_aux: &self.aux,
            next_obs: &self.next_obs,
            next_aux: &self.next_aux,
            actions: &self.actions,
            rewards: &self.rewards,
            discount: &self.discount,
        }
    }
}

fn grads_of(net: &Network) -> Vec<Vec<f32>> {
    let mut out = Vec::new();
    net.visit_grads(|g| out.push(g.to_vec()));
    out
}

fn params_of(net: &mut Network) -> Vec<Vec<f32>> {
    let mut out = Vec::new();
    net.visit_params_mut(|_, w, _| out.push(w.to_vec()));
    out
}

/// Central differences of `loss` over a spread of each tensor's entries of `net(sac)`,
/// against `analytic`; a ReLU kink or a switch of the twin minimum within a step spoils one
/// quotient, so each entry must match at one of two step sizes.
fn check(
    sac: &mut Sac,
    which: fn(&mut Sac) -> &mut Network,
    analytic: &[Vec<f32>],
    loss: &mut dyn FnMut(&mut Sac) -> f64,
) -> usize {
    let base = params_of(which(sac));
    let mut checked = 0;
    for (k, g) in analytic.iter().enumerate() {
        let len = g.len();
        for i in (0..len).step_by((len / 6).max(1)) {
            let ok = [1e-3f32, 1e-4].iter().any(|&h| {
                let mut p = base[k].clone();
                p[i] += h;
                which(sac).set_param(k, &p);
                let lp = loss(sac);
                p[i] -= 2.0 * h;
                which(sac).set_param(k, &p);
                let lm = loss(sac);
                which(sac).set_param(k, &base[k]);
                let fd = (lp - lm) / (2.0 * f64::from(h));
                (f64::from(g[i]) - fd).abs() <= 2e-3 + 2e-2 * fd.abs()
            });
            assert!(ok, "tensor {k} entry {i}: analytic {}", g[i]);
            checked += 1;
        }
    }
    checked
}

fn agent(seed: u64) -> Sac {
    let mut sac = Sac::new(&tiny(), AUX, SacConfig::default(), seed).unwrap();
    // Targets unlike the critics, so the target term is not the critics' own output.
    for t in &mut sac.targets {
        let mut p = params_of(t);
        for (k, v) in p.iter_mut().enumerate() {
            v.iter_mut().for_each(|x| *x *= 0.7);
            t.set_param(k, v);
        }
    }
    sac
}

#[test]
fn critic_gradients_match_finite_differences() {
    let data = Owned::new(5, 7);
    let b = data.batch();
    let mut sac = agent(3);
    sac.draw_noise(5, 0);
    let alpha = 0.3;
    sac.critic_grads(&b, alpha);
    for k in 0..2 {
        let analytic = grads_of(&sac.critics[k]);
        let which: fn(&mut Sac) -> &mut Network = if k == 0 {
            |s| &mut s.critics[0]
        } else {
            |s| &mut s.critics[1]
        };
        let n = check(&mut sac, which, &analytic, &mut |s| {
            s.critic_grads(&b, alpha)
        });
        assert!(n > 20, "{n} entries checked");
    }
}

#[test]
fn actor_gradients_match_finite_differences() {
    let data = Owned::new(6, 11);
    let b = data.batch();
    let mut sac = agent(5);
    sac.draw_noise(6, 0);
    let alpha = 0.4;
    sac.actor_grads(&b, alpha);
    let analytic = grads_of(&sac.actor);
    assert!(
        analytic.iter().flatten().any(|g| g.abs() > 1e-4),
        "the actor's gradient is not all zero"
    );
    let n = check(&mut sac, |s| &mut s.actor, &analytic, &mut |s| {
        s.actor_grads(&b, alpha).0
    });
    assert!(n > 20, "{n} entries checked");
}

#[test]
fn the_temperature_falls_when_the_policy_is_more_random_than_the_target() {
    // A fresh actor's log σ is near 0: entropy ≈ d·(½ log 2πe) − E log(1 − y²) > −d, so
    // log π < −H̄ = d and α must fall.
    let data = Owned::new(8, 2);
    let mut sac = agent(1);
    let a0 = sac.alpha();
    let stats = sac.update(&data.batch(), 0).unwrap();
    assert_eq!(
        stats.alpha, a0,
        "the update uses the temperature before its own step"
    );
    assert!(stats.log_prob < -sac.cfg.target_entropy);
    assert!(sac.alpha() < a0, "{} -> {}", a0, sac.alpha());
    let mut fixed = Sac::new(
        &tiny(),
        AUX,
        SacConfig {
            learn_alpha: false,
            init_alpha: 0.2,
            ..SacConfig::default()
        },
        1,
    )
    .unwrap();
    fixed.update(&data.batch(), 0).unwrap();
    assert!((fixed.alpha() - 0.2).abs() < 1e-7);
}

#[test]
fn updates_are_deterministic_and_move_the_targets_by_tau() {
    let data = Owned::new(4, 9);
    let run = || {
        let mut sac = Sac::new(&tiny(), AUX, SacConfig::default(), 17).unwrap();
        let before = params_of(&mut sac.targets[0]);
        let critic_before = params_of(&mut sac.critics[0]);
        for k in 0..3 {
            sac.update(&data.batch(), k).unwrap();
        }
        (sac, before, critic_before)
    };
    let (mut a, before, c0) = run();
    let (mut b, _, _) = run();
    assert_eq!(params_of(&mut a.actor), params_of(&mut b.actor));
    assert_eq!(params_of(&mut a.critics[1]), params_of(&mut b.critics[1]));
    assert_eq!(a.log_alpha.to_bits(), b.log_alpha.to_bits());
    // The targets started as the critics and moved, slowly.
    assert_eq!(before, c0);
    let after = params_of(&mut a.targets[0]);
    let critic = params_of(&mut a.critics[0]);
    let (mut moved, mut gap_t, mut gap_c) = (false, 0.0f64, 0.0f64);
    for k in 0..after.len() {
        for i in 0..after[k].len() {
            moved |= after[k][i] != before[k][i];
            gap_t += f64::from((after[k][i] - before[k][i]).abs());
            gap_c += f64::from((critic[k][i] - before[k][i]).abs());
        }
    }
    assert!(
        moved && gap_t < 0.05 * gap_c,
        "targets {gap_t}, critic {gap_c}"
    );
}

#[test]
fn updates_on_one_thread_and_on_two_give_the_same_bits() {
    // The twin critics' passes run as two rayon tasks: the thread count must not matter.
    let data = Owned::new(6, 21);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sac = agent(5);
            let stats: Vec<_> = (0..4)
                .map(|k| sac.update(&data.batch(), k).unwrap())
                .collect();
            (sac, stats)
        })
    };
    let (mut a, sa) = run(1);
    let (mut b, sb) = run(2);
    assert_eq!(sa, sb);
    assert_eq!(params_of(&mut a.actor), params_of(&mut b.actor));
    for k in 0..2 {
        assert_eq!(params_of(&mut a.critics[k]), params_of(&mut b.critics[k]));
        assert_eq!(params_of(&mut a.targets[k]), params_of(&mut b.targets[k]));
    }
    assert_eq!(a.log_alpha.to_bits(), b.log_alpha.to_bits());
}

#[test]
fn a_one_step_task_is_learned() {
    // A bandit: every episode one step long (discount 0), reward −|a − a*|² with a* =
    // (0.5, −0.3), random actions in the batch. The critics learn the reward, and the actor's
    // mean action must move to a*. α starts small: at α = 1 the entropy bonus (with the
    // squash's correction, which favours actions near 0) outweighs rewards of this size for
    // the thousands of steps the temperature takes to fall.
    let n = 32;
    let cfg = SacConfig {
        init_alpha: 0.05,
        ..SacConfig::default()
    };
    let mut sac = Sac::new(&tiny(), AUX, cfg, 2).unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(4);
    let obs = vec![0.0f32; n * 16];
    let aux = vec![0.0f32; n * AUX];
    let discount = vec![0.0f32; n];
    let (want0, want1) = (0.5f32, -0.3f32);
    for k in 0..1500 {
        let actions: Vec<f32> = (0..n * 2).map(|_| r.random::<f32>() * 2.0 - 1.0).collect();
        let rewards: Vec<f32> = actions
            .chunks(2)
            .map(|a| -((a[0] - want0).powi(2) + (a[1] - want1).powi(2)))
            .collect();
        sac.update(
            &SacBatch {
                obs: &obs,
                obs_aux: &aux,
                next_obs: &obs,
                next_aux: &aux,
                actions: &actions,
                rewards: &rewards,
                discount: &discount,
            },
            k,
        )
        .unwrap();
    }
    let y = sac.mean_action(&obs[..16], &aux[..AUX]);
    assert!(
        (y[0] - want0).abs() < 0.15 && (y[1] - want1).abs() < 0.15,
        "mean action {y:?}, α {}",
        sac.alpha()
    );
}

#[test]
fn the_action_scale_maps_the_square_to_the_limits() {
    let s = ActionScale {
        v_min: 0.0,
        v_max: 0.8,
        w_max: 1.0,
    };
    assert_eq!(s.command(&[-1.0, -1.0]), (0.0, -1.0));
    assert_eq!(s.command(&[1.0, 0.5]), (0.8, 0.5));
    let (v, w) = s.command(&[0.2, -0.4]);
    let back = s.action(v, w);
    assert!((back[0] - 0.2).abs() < 1e-6 && (back[1] + 0.4).abs() < 1e-6);
    assert_eq!(s.action(5.0, -9.0), [1.0, -1.0]);
    // The affine form the ONNX export uses gives the same command.
    let r = ActionScale {
        v_min: -0.2,
        v_max: 0.8,
        w_max: 1.5,
    };
    let (scale, offset) = r.affine();
    for y in [[-1.0f32, 1.0], [0.3, -0.7], [0.999, 0.0]] {
        let (v, w) = r.command(&y);
        let va = f64::from(scale[0] * y[0] + offset[0]);
        let wa = f64::from(scale[1] * y[1] + offset[1]);
        assert!((v - va).abs() < 1e-6 && (w - wa).abs() < 1e-6, "{y:?}");
    }
}

#[test]
fn a_model_not_ending_in_a_linear_layer_is_refused_by_name() {
    let mut m = tiny();
    m.layers.push(LayerSpec::Relu {});
    let e = Sac::new(&m, AUX, SacConfig::default(), 1).unwrap_err();
    assert!(e.to_string().contains("model.layers"), "{e}");
    let e = Sac::new(
        &tiny(),
        AUX,
        SacConfig {
            tau: f32::NAN,
            ..SacConfig::default()
        },
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("sac.tau"), "{e}");
}
