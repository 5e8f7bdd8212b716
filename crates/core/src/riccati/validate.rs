//! Checks of the data handed to the solvers: shapes, finiteness, symmetry and
//! definiteness of the weights, and the factors the solvers need (`Q^{1/2}`,
//! the Cholesky factor of `R`).

use super::error::{RiccatiError, RiccatiMatrix};
use super::{PD_TOLERANCE, PSD_TOLERANCE, SYMMETRY_TOLERANCE};
use nalgebra::{Cholesky, DMatrix, Dyn, SymmetricEigen};

/// A validated problem `(A, B, Q, R)` with its derived factors.
pub(crate) struct Problem {
    /// Number of states.
    pub n: usize,
    /// The state matrix, n×n.
    pub a: DMatrix<f64>,
    /// The input matrix, n×m.
    pub b: DMatrix<f64>,
    /// `Aᵀ`.
    pub at: DMatrix<f64>,
    /// `Bᵀ`.
    pub bt: DMatrix<f64>,
    /// The state weight, symmetrized, n×n.
    pub q: DMatrix<f64>,
    /// The input weight, symmetrized, m×m.
    pub r: DMatrix<f64>,
    /// Cholesky factor of `R`.
    pub r_chol: Cholesky<f64, Dyn>,
    /// `G = B R⁻¹ Bᵀ`, n×n, symmetric positive semidefinite.
    pub g: DMatrix<f64>,
    /// A square root `C` of `Q` (`CᵀC = Q`, negative round-off eigenvalues
    /// clipped to zero), n×n.
    pub q_sqrt: DMatrix<f64>,
    /// `σ_min(C) / ‖C‖_F`: when above the Hautus tolerance, `(A, C)` is
    /// observable whatever `A` is, and the detectability test is skipped.
    pub q_sqrt_relative_sigma_min: f64,
}

/// Maximum sweeps of the symmetric eigenvalue solver.
const MAX_SYMMETRIC_EIGEN_SWEEPS: usize = 1000;

fn check_finite(m: &DMatrix<f64>, matrix: RiccatiMatrix) -> Result<(), RiccatiError> {
    for col in 0..m.ncols() {
        for row in 0..m.nrows() {
            if !m[(row, col)].is_finite() {
                return Err(RiccatiError::NonFinite { matrix, row, col });
            }
        }
    }
    Ok(())
}

fn check_shape(
    m: &DMatrix<f64>,
    matrix: RiccatiMatrix,
    rows: usize,
    cols: usize,
) -> Result<(), RiccatiError> {
    if m.nrows() == rows && m.ncols() == cols {
        Ok(())
    } else {
        Err(RiccatiError::DimensionMismatch {
            matrix,
            expected_rows: rows,
            expected_cols: cols,
            found_rows: m.nrows(),
            found_cols: m.ncols(),
        })
    }
}

/// The symmetric part of `m`, after checking that `m` is symmetric to
/// [`SYMMETRY_TOLERANCE`] relative to its Frobenius norm.
fn symmetric_part(m: &DMatrix<f64>, matrix: RiccatiMatrix) -> Result<DMatrix<f64>, RiccatiError> {
    let n = m.nrows();
    let mut asym2 = 0.0;
    for j in 0..n {
        for i in 0..j {
            let d = m[(i, j)] - m[(j, i)];
            asym2 += 2.0 * d * d;
        }
    }
    let norm = m.norm();
    let asymmetry = if norm > 0.0 { asym2.sqrt() / norm } else { 0.0 };
    if asymmetry > SYMMETRY_TOLERANCE {
        return Err(RiccatiError::NotSymmetric {
            matrix,
            asymmetry,
            tolerance: SYMMETRY_TOLERANCE,
        });
    }
    let mut s = m.clone();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            s[(i, j)] = v;
            s[(j, i)] = v;
        }
    }
    Ok(s)
}

/// Eigenvalues and eigenvectors of a symmetric matrix; a diagonal matrix is
/// answered without iterating.
fn symmetric_eigen(
    m: &DMatrix<f64>,
    matrix: RiccatiMatrix,
) -> Result<(Vec<f64>, Option<DMatrix<f64>>), RiccatiError> {
    let n = m.nrows();
    let diagonal = (0..n).all(|j| (0..n).all(|i| i == j || m[(i, j)] == 0.0));
    if diagonal {
        return Ok(((0..n).map(|i| m[(i, i)]).collect(), None));
    }
    let eig = SymmetricEigen::try_new(m.clone(), f64::EPSILON, MAX_SYMMETRIC_EIGEN_SWEEPS).ok_or(
        RiccatiError::NoConvergence {
            matrix,
            stage: "symmetric eigenvalue decomposition",
            iterations: MAX_SYMMETRIC_EIGEN_SWEEPS,
        },
    )?;
    Ok((
        eig.eigenvalues.iter().copied().collect(),
        Some(eig.eigenvectors),
    ))
}

/// Validates `(A, B, Q, R)` and builds the derived factors.
pub(crate) fn validate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Problem, RiccatiError> {
    let n = a.nrows();
    if n == 0 || a.ncols() == 0 {
        return Err(RiccatiError::Empty {
            matrix: RiccatiMatrix::A,
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    check_shape(a, RiccatiMatrix::A, n, n)?;
    let m = b.ncols();
    if b.nrows() != n {
        return Err(RiccatiError::DimensionMismatch {
            matrix: RiccatiMatrix::B,
            expected_rows: n,
            expected_cols: m,
            found_rows: b.nrows(),
            found_cols: m,
        });
    }
    if m == 0 {
        return Err(RiccatiError::Empty {
            matrix: RiccatiMatrix::B,
            rows: b.nrows(),
            cols: m,
        });
    }
    check_shape(q, RiccatiMatrix::Q, n, n)?;
    check_shape(r, RiccatiMatrix::R, m, m)?;
    check_finite(a, RiccatiMatrix::A)?;
    check_finite(b, RiccatiMatrix::B)?;
    check_finite(q, RiccatiMatrix::Q)?;
    check_finite(r, RiccatiMatrix::R)?;

    let q = symmetric_part(q, RiccatiMatrix::Q)?;
    let r = symmetric_part(r, RiccatiMatrix::R)?;

    // R ≻ 0, with a bound on its condition number.
    let (r_eig, _) = symmetric_eigen(&r, RiccatiMatrix::R)?;
    let r_min = r_eig.iter().copied().fold(f64::INFINITY, f64::min);
    let r_scale = r_eig.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    if r_min <= PD_TOLERANCE * r_scale {
        return Err(RiccatiError::NotPositiveDefinite {
            matrix: RiccatiMatrix::R,
            min_eigenvalue: r_min,
            scale: r_scale,
            tolerance: PD_TOLERANCE,
        });
    }
    let r_chol = Cholesky::new(r.clone()).ok_or(RiccatiError::NotPositiveDefinite {
        matrix: RiccatiMatrix::R,
        min_eigenvalue: r_min,
        scale: r_scale,
        tolerance: PD_TOLERANCE,
    })?;

    // Q ⪰ 0 and its square root C = diag(√λ) Vᵀ.
    let (q_eig, q_vec) = symmetric_eigen(&q, RiccatiMatrix::Q)?;
    let q_min = q_eig.iter().copied().fold(f64::INFINITY, f64::min);
    let q_scale = q_eig.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    if q_min < -PSD_TOLERANCE * q_scale {
        return Err(RiccatiError::NotPositiveSemidefinite {
            matrix: RiccatiMatrix::Q,
            min_eigenvalue: q_min,
            scale: q_scale,
            tolerance: PSD_TOLERANCE,
        });
    }
    let sqrt_eig: Vec<f64> = q_eig.iter().map(|v| v.max(0.0).sqrt()).collect();
    let q_sqrt = match q_vec {
        None => DMatrix::from_diagonal(&nalgebra::DVector::from_vec(sqrt_eig.clone())),
        Some(v) => {
            let mut c = v.transpose();
            for (i, s) in sqrt_eig.iter().enumerate() {
                c.row_mut(i).scale_mut(*s);
            }
            c
        }
    };
    let c_norm = sqrt_eig.iter().map(|s| s * s).sum::<f64>().sqrt();
    let c_min = sqrt_eig.iter().copied().fold(f64::INFINITY, f64::min);
    let q_sqrt_relative_sigma_min = if c_norm > 0.0 { c_min / c_norm } else { 0.0 };

    // G = B R⁻¹ Bᵀ = (L⁻¹Bᵀ)ᵀ (L⁻¹Bᵀ).
    let mut lb = b.transpose();
    if !r_chol.l_dirty().solve_lower_triangular_mut(&mut lb) {
        return Err(RiccatiError::Singular {
            matrix: RiccatiMatrix::R,
            stage: "Cholesky solve for B R^-1 B^T",
        });
    }
    let mut g = lb.tr_mul(&lb);
    symmetrize(&mut g);

    Ok(Problem {
        n,
        a: a.clone(),
        b: b.clone(),
        at: a.transpose(),
        bt: b.transpose(),
        q,
        r,
        r_chol,
        g,
        q_sqrt,
        q_sqrt_relative_sigma_min,
    })
}

/// Replaces `m` by `(m + mᵀ)/2`.
pub(crate) fn symmetrize(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}
