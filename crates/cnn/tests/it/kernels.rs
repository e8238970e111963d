//! Property tests of the kernels over random shapes, strides and paddings: forward against
//! naive direct loops in f64, and every gradient against central finite differences of that
//! f64 reference (exact for these layers, which are linear or piecewise linear in each input).
//! Tolerances scale with the fan-in.

use nav_cnn::Threads;
use nav_cnn::conv::{ConvShape, conv2d_backward_input, conv2d_backward_weight, conv2d_forward};
use nav_cnn::linear::{linear_backward, linear_forward};
use nav_cnn::pool::{PoolShape, maxpool_backward, maxpool_forward};
use proptest::prelude::*;

use crate::rand_vec;

fn conv_ref(sh: &ConvShape, x: &[f64], w: &[f64], b: &[f32], batch: usize) -> Vec<f64> {
    let (oh, ow, k) = (sh.out_h(), sh.out_w(), sh.kernel);
    let mut out = vec![0.0; batch * sh.out_len()];
    for n in 0..batch {
        for co in 0..sh.cout {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut acc = b[co] as f64;
                    for ci in 0..sh.cin {
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * sh.stride + ky) as isize - sh.padding as isize;
                                let ix = (ox * sh.stride + kx) as isize - sh.padding as isize;
                                if iy < 0
                                    || ix < 0
                                    || iy >= sh.in_h as isize
                                    || ix >= sh.in_w as isize
                                {
                                    continue;
                                }
                                acc += x[n * sh.in_len()
                                    + (ci * sh.in_h + iy as usize) * sh.in_w
                                    + ix as usize]
                                    * w[((co * sh.cin + ci) * k + ky) * k + kx];
                            }
                        }
                    }
                    out[n * sh.out_len() + (co * oh + oy) * ow + ox] = acc;
                }
            }
        }
    }
    out
}

fn dot(a: &[f64], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, &y)| x * y as f64).sum()
}

fn widen(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn conv_matches_naive_and_finite_differences(
        cin in 1usize..4, cout in 1usize..5, kernel in 1usize..6, stride in 1usize..4,
        pad_frac in 0usize..6, h in 1usize..10, w in 1usize..10, batch in 1usize..3, seed in any::<u64>()
    ) {
        let padding = pad_frac % kernel;
        let sh = ConvShape { cin, cout, kernel, stride, padding, in_h: h, in_w: w };
        prop_assume!(sh.out_h() > 0 && sh.out_w() > 0);
        let x = rand_vec(batch * sh.in_len(), seed);
        let wt = rand_vec(sh.weight_len(), seed ^ 1);
        let b = rand_vec(cout, seed ^ 2);
        let up = rand_vec(batch * sh.out_len(), seed ^ 3);
        let mut col = vec![0.0; sh.scratch_len()];
        let mut out = vec![0.0; batch * sh.out_len()];
        conv2d_forward(&sh, &x, &wt, &b, batch, &mut out, sh.out_len(), false, &mut col, Threads::Seq);
        let want = conv_ref(&sh, &widen(&x), &widen(&wt), &b, batch);
        let tol = 1e-6 * (sh.depth() as f64 + 1.0) * 4.0;
        for (g, r) in out.iter().zip(&want) {
            prop_assert!((*g as f64 - r).abs() <= tol + 1e-5 * r.abs(), "forward {} vs {}", g, r);
        }
        // Gradients of L = Σ out · up, against central differences of the f64 reference.
        let (mut dw, mut db, mut dx) = (vec![0.0; wt.len()], vec![0.0; cout], vec![0.0; x.len()]);
        conv2d_backward_weight(&sh, &x, &up, sh.out_len(), batch, &mut dw, &mut db, &mut col, Threads::Seq);
        conv2d_backward_input(&sh, &wt, &up, sh.out_len(), batch, &mut dx, &mut col, Threads::Seq);
        let eps = 1e-3;
        let (xw, ww) = (widen(&x), widen(&wt));
        let gtol = 1e-5 * (sh.out_positions() as f64 * batch as f64 + 1.0) * 4.0;
        for k in (0..wt.len()).step_by((wt.len() / 6).max(1)) {
            let (mut p, mut m) = (ww.clone(), ww.clone());
            p[k] += eps;
            m[k] -= eps;
            let fd = (dot(&conv_ref(&sh, &xw, &p, &b, batch), &up) - dot(&conv_ref(&sh, &xw, &m, &b, batch), &up)) / (2.0 * eps);
            prop_assert!((dw[k] as f64 - fd).abs() <= gtol, "dw[{}] {} vs {}", k, dw[k], fd);
        }
        for k in (0..x.len()).step_by((x.len() / 6).max(1)) {
            let (mut p, mut m) = (xw.clone(), xw.clone());
            p[k] += eps;
            m[k] -= eps;
            let fd = (dot(&conv_ref(&sh, &p, &ww, &b, batch), &up) - dot(&conv_ref(&sh, &m, &ww, &b, batch), &up)) / (2.0 * eps);
            prop_assert!((dx[k] as f64 - fd).abs() <= gtol.max(1e-5 * (cout * kernel * kernel) as f64 * 4.0), "dx[{}] {} vs {}", k, dx[k], fd);
        }
        for co in 0..cout {
            let s: f64 = (0..batch).flat_map(|n| (0..sh.out_positions()).map(move |p| (n, p)))
                .map(|(n, p)| up[n * sh.out_len() + co * sh.out_positions() + p] as f64).sum();
            prop_assert!((db[co] as f64 - s).abs() <= gtol);
        }
    }

    #[test]
    fn linear_matches_finite_differences(batch in 1usize..5, inp in 1usize..40, out in 1usize..20, seed in any::<u64>()) {
        let x = rand_vec(batch * inp, seed);
        let w = rand_vec(out * inp, seed ^ 5);
        let b = rand_vec(out, seed ^ 6);
        let up = rand_vec(batch * out, seed ^ 7);
        let mut y = vec![0.0; batch * out];
        linear_forward(&x, &w, &b, (batch, inp, out), &mut y, false, Threads::Seq);
        let reference = |x: &[f64], w: &[f64]| -> f64 {
            let mut l = 0.0;
            for n in 0..batch {
                for o in 0..out {
                    let v: f64 = b[o] as f64 + (0..inp).map(|i| x[n * inp + i] * w[o * inp + i]).sum::<f64>();
                    l += v * up[n * out + o] as f64;
                }
            }
            l
        };
        let (mut dw, mut db, mut dx) = (vec![0.0; w.len()], vec![0.0; out], vec![0.0; x.len()]);
        linear_backward(&x, &w, &up, (batch, inp, out), &mut dw, &mut db, Some(&mut dx), Threads::Seq);
        let (xw, ww) = (widen(&x), widen(&w));
        let eps = 1e-3;
        let tol = 1e-5 * (inp.max(batch) as f64 + 1.0) * 4.0;
        for k in (0..w.len()).step_by((w.len() / 8).max(1)) {
            let (mut p, mut m) = (ww.clone(), ww.clone());
            p[k] += eps;
            m[k] -= eps;
            let fd = (reference(&xw, &p) - reference(&xw, &m)) / (2.0 * eps);
            prop_assert!((dw[k] as f64 - fd).abs() <= tol, "dw {} vs {}", dw[k], fd);
        }
        for k in (0..x.len()).step_by((x.len() / 8).max(1)) {
            let (mut p, mut m) = (xw.clone(), xw.clone());
            p[k] += eps;
            m[k] -= eps;
            let fd = (reference(&p, &ww) - reference(&m, &ww)) / (2.0 * eps);
            prop_assert!((dx[k] as f64 - fd).abs() <= tol.max(1e-5 * out as f64 * 4.0), "dx {} vs {}", dx[k], fd);
        }
    }

    #[test]
    fn maxpool_routes_gradient_to_the_maximum(c in 1usize..3, h in 2usize..9, w in 2usize..9, kernel in 1usize..4, stride in 1usize..4, seed in any::<u64>()) {
        let sh = PoolShape { c, in_h: h, in_w: w, kernel, stride };
        prop_assume!(sh.out_h() > 0 && sh.out_w() > 0);
        let x = rand_vec(2 * sh.in_len(), seed);
        let up = rand_vec(2 * sh.out_len(), seed ^ 9);
        // Finite differences cannot resolve near-ties: require a gap of 4 eps between values.
        let mut sorted = x.clone();
        sorted.sort_by(f32::total_cmp);
        prop_assume!(sorted.windows(2).all(|p| p[1] - p[0] > 4e-4));
        let mut y = vec![0.0; 2 * sh.out_len()];
        let mut am = vec![0u32; y.len()];
        maxpool_forward(&sh, &x, 2, &mut y, &mut am);
        let loss = |x: &[f32]| -> f64 {
            let mut yy = vec![0.0; 2 * sh.out_len()];
            let mut aa = vec![0u32; yy.len()];
            maxpool_forward(&sh, x, 2, &mut yy, &mut aa);
            yy.iter().zip(&up).map(|(a, b)| (*a as f64) * (*b as f64)).sum()
        };
        let mut dx = vec![0.0; x.len()];
        maxpool_backward(&sh, &up, &am, 2, &mut dx);
        let eps = 1e-4f32;
        for k in 0..x.len() {
            let (mut p, mut m) = (x.clone(), x.clone());
            p[k] += eps;
            m[k] -= eps;
            let fd = (loss(&p) - loss(&m)) / (2.0 * eps as f64);
            prop_assert!((dx[k] as f64 - fd).abs() <= 2e-2 * (1.0 + fd.abs()), "dx[{}] {} vs {}", k, dx[k], fd);
        }
    }
}
