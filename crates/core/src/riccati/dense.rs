//! Small dense kernels on column-major `DMatrix<f64>` storage, for the inner
//! loops of the solvers: products and an LU factorization that allocate
//! nothing (the systems here have at most a few dozen states, where a
//! general-purpose GEMM spends more time packing and allocating than
//! multiplying).

use nalgebra::DMatrix;

/// `cj += α Σ_k a[:, k] b[k]` over the first `cj.len()` rows, four columns
/// of `a` (of `m` rows) at a time.
#[inline]
fn column_update(cj: &mut [f64], alpha: f64, a: &[f64], m: usize, bj: &[f64]) {
    let mut a_cols = a.chunks_exact(m);
    let mut b_quads = bj.chunks_exact(4);
    for bq in &mut b_quads {
        let (Some(a0), Some(a1), Some(a2), Some(a3)) =
            (a_cols.next(), a_cols.next(), a_cols.next(), a_cols.next())
        else {
            break;
        };
        let (s0, s1, s2, s3) = (alpha * bq[0], alpha * bq[1], alpha * bq[2], alpha * bq[3]);
        for ((((ci, &x0), &x1), &x2), &x3) in cj.iter_mut().zip(a0).zip(a1).zip(a2).zip(a3) {
            *ci += x0 * s0 + x1 * s1 + x2 * s2 + x3 * s3;
        }
    }
    for (ak, &bkj) in a_cols.zip(b_quads.remainder()) {
        let s = alpha * bkj;
        for (ci, &ai) in cj.iter_mut().zip(ak) {
            *ci += ai * s;
        }
    }
}

/// `c ← β c + α a b` (`a` m×k, `b` k×n, `c` m×n). Panics on mismatched
/// shapes, which would be a bug of this crate.
pub(crate) fn gemm(
    c: &mut DMatrix<f64>,
    alpha: f64,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    let (m, k) = a.shape();
    let n = b.ncols();
    assert!(b.nrows() == k && c.shape() == (m, n), "gemm shapes");
    if beta == 0.0 {
        c.as_mut_slice().fill(0.0);
    } else if beta != 1.0 {
        c.scale_mut(beta);
    }
    if m == 0 || k == 0 {
        return;
    }
    let as_ = a.as_slice();
    let bs = b.as_slice();
    for (cj, bj) in c.as_mut_slice().chunks_exact_mut(m).zip(bs.chunks_exact(k)) {
        column_update(cj, alpha, as_, m, bj);
    }
}

/// `c ← α a b + β c` on the upper triangle of the square `c` only (for a
/// product known to be symmetric), then mirrored to the lower triangle.
pub(crate) fn gemm_symmetric(
    c: &mut DMatrix<f64>,
    alpha: f64,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    let (m, k) = a.shape();
    assert!(
        b.nrows() == k && c.shape() == (m, m) && b.ncols() == m,
        "gemm_symmetric shapes"
    );
    if m == 0 {
        return;
    }
    let as_ = a.as_slice();
    let bs = b.as_slice();
    let cs = c.as_mut_slice();
    for j in 0..m {
        let cj = &mut cs[j * m..j * m + j + 1];
        if beta == 0.0 {
            cj.fill(0.0);
        } else if beta != 1.0 {
            for v in cj.iter_mut() {
                *v *= beta;
            }
        }
        if k > 0 {
            column_update(cj, alpha, as_, m, &bs[j * k..(j + 1) * k]);
        }
    }
    for j in 0..m {
        for i in j + 1..m {
            cs[j * m + i] = cs[i * m + j];
        }
    }
}

/// The 1-norm (largest column sum of magnitudes).
pub(crate) fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `out ← aᵀ`.
pub(crate) fn transpose_to(a: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let (m, n) = a.shape();
    assert!(out.shape() == (n, m), "transpose shapes");
    let src = a.as_slice();
    let dst = out.as_mut_slice();
    for j in 0..n {
        for i in 0..m {
            dst[i * n + j] = src[j * m + i];
        }
    }
}

/// An LU factorization with partial pivoting, `P W = L U`, kept in place.
pub(crate) struct Lu {
    lu: DMatrix<f64>,
    perm: Vec<usize>,
    work: Vec<f64>,
}

/// Factors the n×n column-major `a` in place (LAPACK layout: unit `L`
/// below the diagonal, `U` on and above, row swaps in `perm`); `false`
/// on a zero or non-finite pivot.
fn lu_factor(a: &mut [f64], perm: &mut [usize], n: usize) -> bool {
    for k in 0..n {
        let col = &a[k * n..(k + 1) * n];
        let mut p = k;
        let mut best = col[k].abs();
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                p = i;
            }
        }
        perm[k] = p;
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(j * n + k, j * n + p);
            }
        }
        let inv = 1.0 / a[k * n + k];
        for v in &mut a[k * n + k + 1..(k + 1) * n] {
            *v *= inv;
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let lk = &left[k * n + k + 1..(k + 1) * n];
        for cj in right.chunks_exact_mut(n) {
            let ukj = cj[k];
            if ukj != 0.0 {
                for (ci, &l) in cj[k + 1..].iter_mut().zip(lk) {
                    *ci -= l * ukj;
                }
            }
        }
    }
    true
}

/// Solves with the factors of [`lu_factor`] for `xt`, the r right-hand
/// sides stored transposed (column i of the r×n `xt` is row i of them).
fn lu_solve(a: &[f64], perm: &[usize], n: usize, xt: &mut [f64], r: usize) {
    for (k, &p) in perm.iter().enumerate() {
        if p != k {
            for j in 0..r {
                xt.swap(k * r + j, p * r + j);
            }
        }
    }
    // L y = P b, unit lower triangular: row i −= L[i, k] row k.
    for k in 0..n {
        let (head, tail) = xt.split_at_mut((k + 1) * r);
        let xk = &head[k * r..];
        for (xi, &l) in tail.chunks_exact_mut(r).zip(&a[k * n + k + 1..(k + 1) * n]) {
            if l != 0.0 {
                for (v, &w) in xi.iter_mut().zip(xk) {
                    *v -= l * w;
                }
            }
        }
    }
    // U x = y: row k /= U[k, k]; row i −= U[i, k] row k for i < k.
    for k in (0..n).rev() {
        let (head, tail) = xt.split_at_mut(k * r);
        let xk = &mut tail[..r];
        let inv = 1.0 / a[k * n + k];
        for v in xk.iter_mut() {
            *v *= inv;
        }
        for (xi, &u) in head.chunks_exact_mut(r).zip(&a[k * n..k * n + k]) {
            if u != 0.0 {
                for (v, &w) in xi.iter_mut().zip(xk.iter()) {
                    *v -= u * w;
                }
            }
        }
    }
}

impl Lu {
    /// Workspace for n×n systems.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            lu: DMatrix::zeros(n, n),
            perm: vec![0; n],
            work: Vec::new(),
        }
    }

    /// Factors `w`; `false` if a zero or non-finite pivot shows it singular.
    pub(crate) fn factor(&mut self, w: &DMatrix<f64>) -> bool {
        let n = w.nrows();
        assert!(
            w.shape() == (n, n) && self.lu.shape() == (n, n),
            "lu shapes"
        );
        self.lu.copy_from(w);
        lu_factor(self.lu.as_mut_slice(), &mut self.perm, n)
    }

    /// `log |det W|` of the last factored `W`.
    pub(crate) fn log_abs_det(&self) -> f64 {
        let n = self.lu.nrows();
        (0..n).map(|k| self.lu[(k, k)].abs().ln()).sum()
    }

    /// Writes `W⁻¹` of the last factored `W` to `inverse` (n×n).
    pub(crate) fn inverse_into(&mut self, inverse: &mut DMatrix<f64>) {
        inverse.fill_with_identity();
        self.solve_in_place(inverse);
    }

    /// Overwrites `rhs` (n×r) by `W⁻¹ rhs`, with the last factored `W`.
    ///
    /// The right-hand sides are transposed first, so that each elimination
    /// step updates a contiguous row of all of them at once.
    pub(crate) fn solve_in_place(&mut self, rhs: &mut DMatrix<f64>) {
        let n = self.lu.nrows();
        let r = rhs.ncols();
        assert!(rhs.nrows() == n, "lu solve shapes");
        if n == 0 || r == 0 {
            return;
        }
        self.work.resize(n * r, 0.0);
        let xt = &mut self.work[..n * r];
        for (j, cj) in rhs.as_slice().chunks_exact(n).enumerate() {
            for (i, &v) in cj.iter().enumerate() {
                xt[i * r + j] = v;
            }
        }
        lu_solve(self.lu.as_slice(), &self.perm, n, xt, r);
        for (j, cj) in rhs.as_mut_slice().chunks_exact_mut(n).enumerate() {
            for (i, v) in cj.iter_mut().enumerate() {
                *v = xt[i * r + j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, seed: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |i, j| {
            (((i + 1) * 31 + (j + 2) * 17 + seed * 7) % 23) as f64 / 7.0 - 1.5
        })
    }

    #[test]
    fn gemm_matches_nalgebra() {
        for (r, k, c) in [(1, 1, 1), (3, 5, 2), (10, 10, 10), (7, 3, 12)] {
            let a = m(r, k, 1);
            let b = m(k, c, 2);
            let mut out = m(r, c, 3);
            let expected = &a * &b * 0.5 + &out * 2.0;
            gemm(&mut out, 0.5, &a, &b, 2.0);
            assert!((out - expected).norm() < 1e-13);
        }
    }

    #[test]
    fn symmetric_gemm_matches_nalgebra() {
        for (n, k) in [(1, 1), (4, 3), (10, 10), (12, 5)] {
            let a = m(n, k, 6);
            let b = a.transpose() * 2.0;
            let c0 = m(n, n, 7);
            let c0 = &c0 + c0.transpose();
            let expected = &a * &b * 0.5 + &c0 * 3.0;
            let mut out = c0.clone();
            gemm_symmetric(&mut out, 0.5, &a, &b, 3.0);
            assert!((out - expected).norm() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn lu_solves_with_pivoting() {
        for n in [1, 2, 5, 12] {
            let w = m(n, n, 4) + DMatrix::identity(n, n) * 0.3;
            let b = m(n, 3, 5);
            let mut lu = Lu::new(n);
            assert!(lu.factor(&w));
            let mut x = b.clone();
            lu.solve_in_place(&mut x);
            assert!(
                (&w * &x - &b).norm() < 1e-12 * b.norm() * w.norm(),
                "n = {n}"
            );
        }
        let mut lu = Lu::new(2);
        assert!(!lu.factor(&DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0])));
    }
}
