//! The continuous-time algebraic Riccati equation
//!
//! `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`,  `K = R⁻¹ Bᵀ P`,
//!
//! solved by a Cayley transform to a discrete-time problem in standard
//! symplectic form, the doubling algorithm, and Newton–Kleinman refinement.
//!
//! The shift of the Cayley transform is the geometric mean of the
//! closed-loop poles, known beforehand from `det ℋ` (see `shift`); if it makes
//! the transform ill-conditioned, or the solve from it fails, the solve is
//! repeated once with a safe shift above the spectral radius of `A`.

use super::accurate::care_residual;
use super::dense::{gemm, gemm_symmetric, transpose_to};
use super::error::RiccatiError;
use super::hautus::Domain;
use super::newton::{Evaluation, ResidualPrecision, refine};
use super::sda::doubling;
use super::shift::{care_safe_shift, care_shift, cayley};
use super::validate::{Problem, validate};
use super::{RiccatiSolution, finish, solve_checked};
use nalgebra::DMatrix;

/// Solves the continuous-time algebraic Riccati equation
/// `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0` for its stabilizing solution.
///
/// * `a`: state matrix, n×n (1/s).
/// * `b`: input matrix, n×m (state units per input unit per second).
/// * `q`: state weight of the cost `∫ xᵀQx + uᵀRu dt`, n×n, symmetric
///   positive semidefinite, with `(A, Q^{1/2})` detectable.
/// * `r`: input weight, m×m, symmetric positive definite.
///
/// Returns `P`, the gain `K = R⁻¹ Bᵀ P` of `u = −K x`, the eigenvalues of
/// `A − B K` (rad/s) and the relative residual; see the
/// [module documentation](super) for the method and the checks.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, RiccatiError> {
    let problem = validate(a, b, q, r)?;
    let attempt = |gamma: f64| -> Result<RiccatiSolution, RiccatiError> {
        let (a0, g0, h0) = cayley(&problem, gamma)?;
        let start = doubling(a0, g0, h0)?;
        let refined = refine(
            start.x,
            Domain::Continuous,
            ResidualPrecision::Doubled,
            |p| evaluate(&problem, p),
        )?;
        finish(refined, start.steps, Domain::Continuous)
    };
    solve_checked(&problem, Domain::Continuous, || {
        let safe = care_safe_shift(&problem);
        match care_shift(&problem) {
            Some(gamma) => attempt(gamma).or_else(|first| {
                if (gamma - safe).abs() <= 1e-3 * safe {
                    Err(first)
                } else {
                    attempt(safe)
                }
            }),
            None => attempt(safe),
        }
    })
}

/// Residual, gain and closed loop of a candidate `P`.
pub(super) fn evaluate(problem: &Problem, p: &DMatrix<f64>) -> Result<Evaluation, RiccatiError> {
    let (n, m) = problem.b.shape();
    // K = R⁻¹ Bᵀ P.
    let mut bt_p = DMatrix::<f64>::zeros(m, n);
    gemm(&mut bt_p, 1.0, &problem.bt, p, 0.0);
    let gain = problem.r_chol.solve(&bt_p);
    let mut closed_loop = problem.a.clone();
    gemm(&mut closed_loop, -1.0, &problem.b, &gain, 1.0);
    // Aᵀ P, and P G P = (P B) K.
    let mut at_p = DMatrix::<f64>::zeros(n, n);
    gemm(&mut at_p, 1.0, &problem.at, p, 0.0);
    let mut pb = DMatrix::<f64>::zeros(n, m);
    transpose_to(&bt_p, &mut pb);
    let mut pgp = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut pgp, 1.0, &pb, &gain, 0.0);
    // Res = AᵀP + PA − PGP + Q, in doubled precision (see `accurate`).
    let residual = care_residual(problem, p);
    let scale = 2.0 * at_p.norm() + pgp.norm() + problem.q.norm();
    let relative_residual = if scale > 0.0 {
        residual.norm() / scale
    } else {
        0.0
    };
    Ok(Evaluation {
        residual,
        relative_residual,
        gain,
        closed_loop,
    })
}
