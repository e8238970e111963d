//! Row-major GEMM on faer: `C (m x n) = alpha · op(A) · op(B) (+ C)`, single-threaded or on a
//! given number of threads. Every matrix product of this crate goes through here, so the
//! layout choice (faer sees row-major buffers as transposed column-major views) is made once.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// Parallelism of the matrix products. Keep `Seq` on the latency path and whenever the
/// simulator runs on the other core (two threads collapsed to a quarter of the speed there,
/// `shared/PITFALLS.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Threads {
    /// One thread.
    Seq,
    /// `n` threads of the current rayon pool.
    Rayon(usize),
}

impl Threads {
    /// The number of threads (at least 1).
    pub fn count(self) -> usize {
        match self {
            Threads::Seq => 1,
            Threads::Rayon(n) => n.max(1),
        }
    }

    fn par(self) -> Par {
        match self {
            Threads::Seq => Par::Seq,
            Threads::Rayon(n) if n <= 1 => Par::Seq,
            Threads::Rayon(n) => Par::rayon(n),
        }
    }
}

/// `c = alpha · op(a) · op(b) + (accumulate ? c : 0)`, all row-major. `a` is `m x k` (or `k x m`
/// stored, when `ta`), `b` is `k x n` (or `n x k` stored, when `tb`).
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    c: &mut [f32],
    a: &[f32],
    b: &[f32],
    (m, k, n): (usize, usize, usize),
    ta: bool,
    tb: bool,
    accumulate: bool,
    threads: Threads,
) {
    assert_eq!(
        c.len(),
        m * n,
        "gemm: C has {} values, expected {m} x {n}",
        c.len()
    );
    assert_eq!(
        a.len(),
        m * k,
        "gemm: A has {} values, expected {m} x {k}",
        a.len()
    );
    assert_eq!(
        b.len(),
        k * n,
        "gemm: B has {} values, expected {k} x {n}",
        b.len()
    );
    let av = if ta {
        MatRef::from_row_major_slice(a, k, m).transpose()
    } else {
        MatRef::from_row_major_slice(a, m, k)
    };
    let bv = if tb {
        MatRef::from_row_major_slice(b, n, k).transpose()
    } else {
        MatRef::from_row_major_slice(b, k, n)
    };
    let cv = MatMut::from_row_major_slice_mut(c, m, n);
    let acc = if accumulate {
        Accum::Add
    } else {
        Accum::Replace
    };
    matmul(cv, acc, av, bv, 1.0f32, threads.par());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_transpose_combinations_match_naive() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut want = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                want[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut c = vec![1.0f32; m * n];
            gemm(
                &mut c,
                if ta { &at } else { &a },
                if tb { &bt } else { &b },
                (m, k, n),
                ta,
                tb,
                true,
                Threads::Seq,
            );
            for (x, y) in c.iter().zip(&want) {
                assert!((x - 1.0 - y).abs() < 1e-5, "{ta} {tb}");
            }
        }
    }
}
