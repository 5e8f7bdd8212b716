//! LQR gains for a whole system or for an invariant subsystem of it.

use crate::riccati::{RiccatiError, RiccatiSolution, solve_care, solve_dare};
use nalgebra::DMatrix;
use thiserror::Error;

/// Continuous (CARE) or discrete (DARE) design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LqrDomain {
    /// ẋ = A x + B u, cost ∫ x'Qx + u'Ru dt.
    Continuous,
    /// x⁺ = A x + B u, cost Σ x'Qx + u'Ru.
    Discrete,
}

/// Why an LQR design failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LqrError {
    /// The Riccati equation has no acceptable solution.
    #[error(transparent)]
    Riccati(#[from] RiccatiError),
    /// A subsystem index is out of range or repeated.
    #[error(
        "subsystem state index {index} is out of range or repeated (the system has {states} states)"
    )]
    BadSubsystem {
        /// The index.
        index: usize,
        /// Number of states.
        states: usize,
    },
    /// The chosen states do not form an invariant subsystem: a kept state's
    /// derivative depends on a dropped one, so designing on it is not valid.
    #[error(
        "states {kept} and {dropped} couple (A[{kept}][{dropped}] = {value:e}): not an invariant subsystem"
    )]
    NotInvariant {
        /// A kept state.
        kept: usize,
        /// A dropped state it depends on.
        dropped: usize,
        /// The coupling.
        value: f64,
    },
}

/// LQR gains for `(A, B)` with weights `(Q, R)`: the Riccati solution, whose
/// `k` is the gain of `u = −K x`.
pub fn lqr(
    domain: LqrDomain,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, LqrError> {
    Ok(match domain {
        LqrDomain::Continuous => solve_care(a, b, q, r)?,
        LqrDomain::Discrete => solve_dare(a, b, q, r)?,
    })
}

/// LQR on the invariant subsystem of the states `keep` (for weights that
/// leave the other states' modes undetectable, as the Sec. 5.1 design does
/// with position and yaw). Returns the gain embedded in the full state (zero
/// columns for the dropped states) and the subsystem's solution.
pub fn lqr_subsystem(
    domain: LqrDomain,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    keep: &[usize],
) -> Result<(DMatrix<f64>, RiccatiSolution), LqrError> {
    let n = a.nrows();
    let mut seen = vec![false; n];
    for &i in keep {
        if i >= n || seen[i] {
            return Err(LqrError::BadSubsystem {
                index: i,
                states: n,
            });
        }
        seen[i] = true;
    }
    let scale = a.abs().max().max(1.0);
    for &i in keep {
        for j in (0..n).filter(|j| !seen[*j]) {
            if a[(i, j)].abs() > 1e-12 * scale {
                return Err(LqrError::NotInvariant {
                    kept: i,
                    dropped: j,
                    value: a[(i, j)],
                });
            }
        }
    }
    let m = keep.len();
    let sub_a = DMatrix::from_fn(m, m, |r_, c| a[(keep[r_], keep[c])]);
    let sub_b = DMatrix::from_fn(m, b.ncols(), |r_, c| b[(keep[r_], c)]);
    let sub_q = DMatrix::from_fn(m, m, |r_, c| q[(keep[r_], keep[c])]);
    let solution = lqr(domain, &sub_a, &sub_b, &sub_q, r)?;
    let mut k = DMatrix::zeros(b.ncols(), n);
    for (c, &i) in keep.iter().enumerate() {
        k.set_column(i, &solution.k.column(c));
    }
    Ok((k, solution))
}
