//! Lyapunov and Stein equations by the Bartels–Stewart method, the linear
//! solves of the Newton refinement steps.
//!
//! With the real Schur form `F = U T Uᵀ` (`T` upper quasi-triangular with 1×1
//! and 2×2 diagonal blocks), the continuous equation `Fᵀ X + X F = C` becomes
//! `Tᵀ Y + Y T = Uᵀ C U` and the discrete (Stein) equation `Fᵀ X F − X = C`
//! becomes `Tᵀ Y T − Y = Uᵀ C U`, with `X = U Y Uᵀ`. Both are solved block by
//! block, column blocks left to right and row blocks top to bottom, each block
//! being a Sylvester equation of size at most 2×2 (a linear system of size at
//! most 4) solved by Gaussian elimination with partial pivoting
//! (Bartels & Stewart, *Comm. ACM* 15(9), 1972; Barraud, *IEEE TAC* 22(5),
//! 1977, for the discrete case). Cost: O(n³).

use super::dense::{gemm, transpose_to};
use super::error::{RiccatiError, RiccatiMatrix};
use super::validate::symmetrize;
use nalgebra::{Complex, DMatrix, Schur};

/// Maximum QR sweeps per eigenvalue in the Schur decomposition.
const SCHUR_SWEEPS_PER_EIGENVALUE: usize = 60;

/// A real Schur decomposition `F = U T Uᵀ` with its diagonal block layout.
pub(crate) struct RealSchur {
    /// The orthogonal factor `U`.
    pub u: DMatrix<f64>,
    /// The quasi-triangular factor `T`.
    pub t: DMatrix<f64>,
    /// `(start, size)` of each diagonal block of `T`.
    blocks: Vec<(usize, usize)>,
}

impl RealSchur {
    /// The real Schur decomposition of `f`, named `matrix` in errors.
    ///
    /// nalgebra's Francis iteration has no exceptional shifts, and stalls on
    /// some structured matrices (e.g. the cyclic permutation of order 8). When
    /// it does, the decomposition is retried on `H f H` for a fixed
    /// Householder reflection `H`, which breaks the structure, and `U` is
    /// taken as `H U'`.
    pub fn new(f: DMatrix<f64>, matrix: RiccatiMatrix) -> Result<Self, RiccatiError> {
        let n = f.nrows();
        let max_sweeps = SCHUR_SWEEPS_PER_EIGENVALUE * n.max(1);
        let (u, t) = match Schur::try_new(f.clone(), f64::EPSILON, max_sweeps) {
            Some(schur) => schur.unpack(),
            None => {
                let h = scrambling_reflection(n);
                let g = &h * f * &h;
                let schur = Schur::try_new(g, f64::EPSILON, max_sweeps).ok_or(
                    RiccatiError::NoConvergence {
                        matrix,
                        stage: "real Schur decomposition",
                        iterations: max_sweeps,
                    },
                )?;
                let (u, t) = schur.unpack();
                (h * u, t)
            }
        };
        let mut blocks = Vec::with_capacity(n);
        let mut i = 0;
        while i < n {
            if i + 1 < n && t[(i + 1, i)] != 0.0 {
                blocks.push((i, 2));
                i += 2;
            } else {
                blocks.push((i, 1));
                i += 1;
            }
        }
        Ok(Self { u, t, blocks })
    }

    /// The eigenvalues of `F`, read from the diagonal blocks of `T`.
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        let t = &self.t;
        let mut out = Vec::with_capacity(t.nrows());
        for &(s, size) in &self.blocks {
            if size == 1 {
                out.push(Complex::new(t[(s, s)], 0.0));
            } else {
                let (a, b, c, d) = (t[(s, s)], t[(s, s + 1)], t[(s + 1, s)], t[(s + 1, s + 1)]);
                let half_trace = 0.5 * (a + d);
                let half_diff = 0.5 * (a - d);
                let disc = half_diff * half_diff + b * c;
                if disc >= 0.0 {
                    let r = disc.sqrt();
                    out.push(Complex::new(half_trace + r, 0.0));
                    out.push(Complex::new(half_trace - r, 0.0));
                } else {
                    let r = (-disc).sqrt();
                    out.push(Complex::new(half_trace, r));
                    out.push(Complex::new(half_trace, -r));
                }
            }
        }
        out
    }

    /// Solves `Fᵀ X + X F = C` (continuous Lyapunov equation) for symmetric `C`.
    pub fn solve_continuous(&self, c: &DMatrix<f64>) -> Result<DMatrix<f64>, RiccatiError> {
        self.solve(c, false)
    }

    /// Solves `Fᵀ X F − X = C` (Stein equation) for symmetric `C`.
    pub fn solve_discrete(&self, c: &DMatrix<f64>) -> Result<DMatrix<f64>, RiccatiError> {
        self.solve(c, true)
    }

    fn solve(&self, c: &DMatrix<f64>, discrete: bool) -> Result<DMatrix<f64>, RiccatiError> {
        let n = self.u.nrows();
        let mut ut = DMatrix::<f64>::zeros(n, n);
        transpose_to(&self.u, &mut ut);
        let mut tmp = DMatrix::<f64>::zeros(n, n);
        let mut y = DMatrix::<f64>::zeros(n, n);
        // Y ← Uᵀ C U.
        gemm(&mut tmp, 1.0, &ut, c, 0.0);
        gemm(&mut y, 1.0, &tmp, &self.u, 0.0);
        symmetrize(&mut y);
        self.solve_reduced(&mut y, discrete)?;
        // X = U Y Uᵀ.
        gemm(&mut tmp, 1.0, &self.u, &y, 0.0);
        let mut x = DMatrix::<f64>::zeros(n, n);
        gemm(&mut x, 1.0, &tmp, &ut, 0.0);
        symmetrize(&mut x);
        Ok(x)
    }

    /// Overwrites `y` (holding the symmetric `Uᵀ C U` on entry) by the
    /// symmetric solution of `Tᵀ Y + Y T = C̃` or, if `discrete`,
    /// `Tᵀ Y T − Y = C̃`.
    ///
    /// Only the blocks `(i, j)` with `i ≤ j` are solved, column block by
    /// column block; each solved block is mirrored at once into `(j, i)`, so
    /// that every sum below runs down contiguous columns. For block `(i, j)`,
    /// with `r`, `c` its rows and columns:
    ///
    /// * continuous: `rhs = C̃[r,c] − Σ_{p<i} T[p,r] Y[p,c] − Σ_{q<j} Y[q,r] T[q,c]`;
    /// * discrete: with `z[p,c] = (Y T)[p,c]` for the rows `p` above block `i`
    ///   (built as their blocks are solved) and `w[p,c] = Σ_{q<j} Y[q,p] T[q,c]`
    ///   for the rows `p` of block `i`,
    ///   `rhs = C̃[r,c] − Σ_{p<i} T[p,r] z[p,c] − Σ_{p∈i} T[p,r] w[p,c]`.
    fn solve_reduced(&self, y: &mut DMatrix<f64>, discrete: bool) -> Result<(), RiccatiError> {
        let n = self.t.nrows();
        let t_max = self.t.amax();
        let scale = if discrete {
            t_max * t_max + 1.0
        } else {
            2.0 * t_max
        };
        let ts = self.t.as_slice();
        // z and w, column-major n×2 (the columns of the current block j).
        let mut z = vec![0.0_f64; 2 * n];
        let mut w = [[0.0_f64; 2]; 2];
        for (jb, &(sj, bj)) in self.blocks.iter().enumerate() {
            for &(si, bi) in &self.blocks[..=jb] {
                let ys = y.as_slice();
                if discrete {
                    for (r, wr) in w.iter_mut().enumerate().take(bi) {
                        for (cc, wv) in wr.iter_mut().enumerate().take(bj) {
                            *wv = dot(column(ys, n, si + r, sj), column(ts, n, sj + cc, sj));
                        }
                    }
                }
                let mut rhs = [[0.0_f64; 2]; 2];
                for (r, row) in rhs.iter_mut().enumerate().take(bi) {
                    let gr = si + r;
                    for (cc, v) in row.iter_mut().enumerate().take(bj) {
                        let gc = sj + cc;
                        let mut acc = ys[gr + gc * n];
                        if discrete {
                            acc -= dot(column(ts, n, gr, si), &z[cc * n..cc * n + si]);
                            for (p, wp) in w.iter().enumerate().take(bi) {
                                acc -= ts[si + p + gr * n] * wp[cc];
                            }
                        } else {
                            acc -= dot(column(ts, n, gr, si), column(ys, n, gc, si));
                            acc -= dot(column(ys, n, gr, sj), column(ts, n, gc, sj));
                        }
                        *v = acc;
                    }
                }
                let x = solve_block(&self.t, si, bi, sj, bj, &rhs, discrete, scale)?;
                let ys = y.as_mut_slice();
                for (r, row) in x.iter().enumerate().take(bi) {
                    for (cc, v) in row.iter().enumerate().take(bj) {
                        ys[(si + r) + (sj + cc) * n] = *v;
                        ys[(sj + cc) + (si + r) * n] = *v;
                    }
                }
                if discrete {
                    // z[p, c] = w[p, c] + Σ_{q ∈ j} Y[p, q] T[q, c] for p ∈ i.
                    for (r, wr) in w.iter().enumerate().take(bi) {
                        for (cc, wv) in wr.iter().enumerate().take(bj) {
                            let mut acc = *wv;
                            for q in sj..sj + bj {
                                acc += ys[(si + r) + q * n] * ts[q + (sj + cc) * n];
                            }
                            z[cc * n + si + r] = acc;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The first `rows` entries of column `j` of a column-major matrix with `n` rows.
fn column(m: &[f64], n: usize, j: usize, rows: usize) -> &[f64] {
    &m[j * n..j * n + rows]
}

fn dot(x: &[f64], z: &[f64]) -> f64 {
    x.iter().zip(z).map(|(a, b)| a * b).sum()
}

/// `I − 2 v vᵀ / vᵀv` for a fixed irregular `v`.
fn scrambling_reflection(n: usize) -> DMatrix<f64> {
    let v: Vec<f64> = (0..n)
        .map(|i| 1.0 + ((i as f64 + 1.0) * 0.618_033_988_749_895).fract())
        .collect();
    let vv: f64 = v.iter().map(|x| x * x).sum();
    DMatrix::from_fn(n, n, |i, j| {
        let d = if i == j { 1.0 } else { 0.0 };
        d - 2.0 * v[i] * v[j] / vv
    })
}

/// Solves the small Sylvester equation of one block pair:
/// `T_iiᵀ X + X T_jj = rhs`, or `T_iiᵀ X T_jj − X = rhs` if `discrete`.
#[allow(clippy::too_many_arguments)]
fn solve_block(
    t: &DMatrix<f64>,
    si: usize,
    bi: usize,
    sj: usize,
    bj: usize,
    rhs: &[[f64; 2]; 2],
    discrete: bool,
    scale: f64,
) -> Result<[[f64; 2]; 2], RiccatiError> {
    let size = bi * bj;
    let idx = |r: usize, c: usize| r + c * bi;
    let mut k = [[0.0_f64; 4]; 4];
    let mut v = [0.0_f64; 4];
    for r in 0..bi {
        for c in 0..bj {
            let row = idx(r, c);
            v[row] = rhs[r][c];
            for s in 0..bi {
                for u in 0..bj {
                    let col = idx(s, u);
                    if discrete {
                        k[row][col] += t[(si + s, si + r)] * t[(sj + u, sj + c)];
                    } else {
                        if u == c {
                            k[row][col] += t[(si + s, si + r)];
                        }
                        if s == r {
                            k[row][col] += t[(sj + u, sj + c)];
                        }
                    }
                }
            }
            if discrete {
                k[row][row] -= 1.0;
            }
        }
    }
    // Gaussian elimination with partial pivoting.
    for col in 0..size {
        let mut piv = col;
        for row in col + 1..size {
            if k[row][col].abs() > k[piv][col].abs() {
                piv = row;
            }
        }
        if k[piv][col].abs() <= f64::EPSILON * scale || !k[piv][col].is_finite() {
            return Err(RiccatiError::Singular {
                matrix: RiccatiMatrix::ClosedLoop,
                stage: if discrete {
                    "Stein equation of the Hewer step (closed-loop eigenvalues with product 1)"
                } else {
                    "Lyapunov equation of the Newton-Kleinman step (closed-loop eigenvalues with sum 0)"
                },
            });
        }
        k.swap(col, piv);
        v.swap(col, piv);
        let pivot_row = k[col];
        for row in col + 1..size {
            let f = k[row][col] / pivot_row[col];
            for (x, p) in k[row][col..size].iter_mut().zip(&pivot_row[col..size]) {
                *x -= f * p;
            }
            v[row] -= f * v[col];
        }
    }
    let mut sol = [0.0_f64; 4];
    for row in (0..size).rev() {
        let mut acc = v[row];
        for cc in row + 1..size {
            acc -= k[row][cc] * sol[cc];
        }
        sol[row] = acc / k[row][row];
    }
    let mut x = [[0.0_f64; 2]; 2];
    for (r, xr) in x.iter_mut().enumerate().take(bi) {
        for (c, xv) in xr.iter_mut().enumerate().take(bj) {
            *xv = sol[idx(r, c)];
        }
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_matrix(n: usize, shift: f64) -> DMatrix<f64> {
        // Deterministic, non-normal, with complex eigenvalues.
        DMatrix::from_fn(n, n, |i, j| {
            let x = ((i * 7 + j * 13 + 3) % 11) as f64 / 11.0 - 0.5;
            if i == j { x + shift } else { x }
        })
    }

    fn spd(n: usize) -> DMatrix<f64> {
        let m = DMatrix::from_fn(n, n, |i, j| ((i * 5 + j * 3 + 1) % 7) as f64 / 7.0 - 0.3);
        m.transpose() * &m + DMatrix::identity(n, n)
    }

    #[test]
    fn continuous_lyapunov_residual_is_tiny() {
        for n in [1, 2, 3, 5, 8, 12] {
            let f = test_matrix(n, -2.0);
            let c = spd(n);
            let s = RealSchur::new(f.clone(), RiccatiMatrix::ClosedLoop).unwrap();
            if n >= 5 {
                assert!(
                    s.blocks.iter().any(|b| b.1 == 2),
                    "n = {n}: no complex pair"
                );
            }
            let x = s.solve_continuous(&c).unwrap();
            let res = f.transpose() * &x + &x * &f - &c;
            assert!(res.norm() < 1e-12 * c.norm(), "n = {n}: {}", res.norm());
        }
    }

    #[test]
    fn stein_residual_is_tiny() {
        for n in [1, 2, 3, 5, 8, 12] {
            let f = test_matrix(n, 0.1) * 0.4;
            let c = spd(n);
            let s = RealSchur::new(f.clone(), RiccatiMatrix::ClosedLoop).unwrap();
            if n >= 5 {
                assert!(
                    s.blocks.iter().any(|b| b.1 == 2),
                    "n = {n}: no complex pair"
                );
            }
            let x = s.solve_discrete(&c).unwrap();
            let res = f.transpose() * &x * &f - &x - &c;
            assert!(res.norm() < 1e-12 * c.norm(), "n = {n}: {}", res.norm());
        }
    }

    #[test]
    fn schur_eigenvalues_match_nalgebra() {
        let f = test_matrix(7, 0.0);
        let s = RealSchur::new(f.clone(), RiccatiMatrix::ClosedLoop).unwrap();
        let mut ours = s.eigenvalues();
        let mut theirs: Vec<Complex<f64>> = f.complex_eigenvalues().iter().copied().collect();
        let key = |z: &Complex<f64>| {
            (z.re * 1e6).round() as i64 * 1_000_000 + (z.im * 1e6).round() as i64
        };
        ours.sort_by_key(key);
        theirs.sort_by_key(key);
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).norm() < 1e-10, "{a} vs {b}");
        }
    }

    #[test]
    fn cyclic_permutations_converge() {
        for n in [3, 4, 5, 8, 12] {
            let f = DMatrix::from_fn(n, n, |i, j| if i == (j + 1) % n { 1.0 } else { 0.0 });
            let s = RealSchur::new(f.clone(), RiccatiMatrix::A).unwrap();
            let back = &s.u * &s.t * s.u.transpose();
            assert!((back - &f).norm() < 1e-13, "n = {n}");
            for l in s.eigenvalues() {
                assert!((l.norm() - 1.0).abs() < 1e-12, "n = {n}: {l}");
            }
        }
    }

    #[test]
    fn singular_equation_is_refused() {
        // Eigenvalues +1 and -1 sum to zero.
        let f = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let s = RealSchur::new(f, RiccatiMatrix::ClosedLoop).unwrap();
        assert!(matches!(
            s.solve_continuous(&DMatrix::identity(2, 2)),
            Err(RiccatiError::Singular { .. })
        ));
    }
}
