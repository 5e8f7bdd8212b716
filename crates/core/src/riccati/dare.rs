//! The discrete-time algebraic Riccati equation
//!
//! `P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q`,  `K = (R + Bᵀ P B)⁻¹ Bᵀ P A`,
//!
//! solved by the doubling algorithm on `P = Q + Aᵀ P (I + G P)⁻¹ A` (the same
//! equation when `R ≻ 0`, with `G = B R⁻¹ Bᵀ`), after a Möbius transform
//! that spreads closed-loop poles crowding `1` (see `shift`; skipped when its
//! shift is below 0.1, and dropped for a plain start if the solve from it
//! fails), then refined by Hewer's Newton iteration.

use super::dense::{gemm, gemm_symmetric, transpose_to};
use super::error::{RiccatiError, RiccatiMatrix};
use super::hautus::Domain;
use super::newton::{Evaluation, ResidualPrecision, refine};
use super::sda::doubling;
use super::shift::{dare_shift, mobius};
use super::validate::{Problem, symmetrize, validate};
use super::{RiccatiSolution, finish, solve_checked};
use nalgebra::{Cholesky, DMatrix};

/// Solves the discrete-time algebraic Riccati equation
/// `P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q` for its stabilizing solution.
///
/// * `a`: state transition matrix over one sample, n×n (dimensionless).
/// * `b`: input matrix over one sample, n×m (state units per input unit).
/// * `q`: state weight of the cost `Σ xᵀQx + uᵀRu`, n×n, symmetric positive
///   semidefinite, with `(A, Q^{1/2})` detectable.
/// * `r`: input weight, m×m, symmetric positive definite.
///
/// Returns `P`, the gain `K = (R + Bᵀ P B)⁻¹ Bᵀ P A` of `u = −K x`, the
/// eigenvalues of `A − B K` (dimensionless, inside the unit circle) and the
/// relative residual; see the [module documentation](super).
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, RiccatiError> {
    let problem = validate(a, b, q, r)?;
    let attempt = |zeta: f64| -> Result<RiccatiSolution, RiccatiError> {
        let (a0, g0, h0) = if zeta == 0.0 {
            (problem.a.clone(), problem.g.clone(), problem.q.clone())
        } else {
            mobius(&problem, zeta)?
        };
        let start = doubling(a0, g0, h0)?;
        let refined = refine(start.x, Domain::Discrete, ResidualPrecision::Working, |p| {
            evaluate(&problem, p)
        })?;
        finish(refined, start.steps, Domain::Discrete, problem.a.norm())
    };
    solve_checked(&problem, Domain::Discrete, || match dare_shift(&problem) {
        Some(zeta) if zeta.abs() >= MIN_MOBIUS_SHIFT && zeta.abs() < 1.0 => {
            attempt(zeta).or_else(|_| attempt(0.0))
        }
        _ => attempt(0.0),
    })
}

/// Below this `|ζ|` the Möbius transform saves less than it costs.
const MIN_MOBIUS_SHIFT: f64 = 0.1;

/// Residual, gain and closed loop of a candidate `P`.
fn evaluate(problem: &Problem, p: &DMatrix<f64>) -> Result<Evaluation, RiccatiError> {
    let (n, m) = problem.b.shape();
    let mut pa = DMatrix::<f64>::zeros(n, n);
    gemm(&mut pa, 1.0, p, &problem.a, 0.0);
    let mut pb = DMatrix::<f64>::zeros(n, m);
    gemm(&mut pb, 1.0, p, &problem.b, 0.0);
    // S = R + Bᵀ P B.
    let mut s = problem.r.clone();
    gemm(&mut s, 1.0, &problem.bt, &pb, 1.0);
    symmetrize(&mut s);
    let s_chol = Cholesky::new(s).ok_or(RiccatiError::Singular {
        matrix: RiccatiMatrix::R,
        stage: "R + B^T P B of the discrete gain (not positive definite)",
    })?;
    // K = S⁻¹ Bᵀ P A.
    let mut bt_pa = DMatrix::<f64>::zeros(m, n);
    gemm(&mut bt_pa, 1.0, &problem.bt, &pa, 0.0);
    let gain = s_chol.solve(&bt_pa);
    let mut closed_loop = problem.a.clone();
    gemm(&mut closed_loop, -1.0, &problem.b, &gain, 1.0);
    // Aᵀ P A and Aᵀ P B S⁻¹ Bᵀ P A = (Bᵀ P A)ᵀ K.
    let mut at_pa = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut at_pa, 1.0, &problem.at, &pa, 0.0);
    let mut at_pb = DMatrix::<f64>::zeros(n, m);
    transpose_to(&bt_pa, &mut at_pb);
    let mut coupling = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut coupling, 1.0, &at_pb, &gain, 0.0);
    let mut residual = &at_pa - p - &coupling + &problem.q;
    symmetrize(&mut residual);
    let scale = at_pa.norm() + p.norm() + coupling.norm() + problem.q.norm();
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
