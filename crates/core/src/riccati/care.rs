//! The continuous-time algebraic Riccati equation
//!
//! `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`,  `K = R⁻¹ Bᵀ P`,
//!
//! solved by a Cayley transform to a discrete-time problem in standard
//! symplectic form, the doubling algorithm, and Newton–Kleinman refinement.
//!
//! The problem is first balanced (see `balance`: a symplectic diagonal
//! scaling of the Hamiltonian and a scaling of `G` against `Q`, by powers of
//! 2) and solved in the balanced coordinates; if that fails, the original
//! problem is solved instead.
//!
//! The shift of the Cayley transform is the geometric mean of the
//! closed-loop poles, known beforehand from `det ℋ` (see `shift`); if it makes
//! the transform ill-conditioned, or the solve from it fails, the solve is
//! repeated once with a safe shift above the spectral radius of `A`. If both
//! fail (typically: a closed loop within round-off of the imaginary axis),
//! the doubling is started from the problem with a heavier `Q` (see
//! [`HEAVIER_Q`]) and Kleinman's iteration refines from there.
//!
//! The Newton refinement evaluates the residual in doubled precision (see
//! `accurate`), which is what makes ill-conditioned problems converge to
//! the rounded solution rather than stall at `ε/sep`.

use super::accurate::care_residual;
use super::balance::Scaling;
use super::dense::{gemm, gemm_symmetric, transpose_to};
use super::error::RiccatiError;
use super::hautus::Domain;
use super::newton::{Evaluation, Refined, ResidualPrecision, refine};
use super::sda::doubling;
use super::shift::{care_safe_shift, care_shift, cayley};
use super::validate::{Problem, symmetrize, validate};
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
    solve_checked(&problem, Domain::Continuous, || {
        if let Some(scaling) = Scaling::of(&problem) {
            let balanced = scaling
                .apply(&problem)
                .and_then(|scaled| solve_balanced(&problem, &scaled, &scaling));
            if let Ok(solution) = balanced {
                return Ok(solution);
            }
        }
        solve_with_fallbacks(&problem)
    })
}

/// Solves the balanced problem `scaled` and maps its solution back to
/// `problem`, whose residual, gain and closed loop are then evaluated (the
/// closed-loop eigenvalues are those of the scaled closed loop, a similarity
/// by powers of 2 of the original one).
fn solve_balanced(
    problem: &Problem,
    scaled: &Problem,
    scaling: &Scaling,
) -> Result<RiccatiSolution, RiccatiError> {
    let solution = solve_with_fallbacks(scaled)?;
    let mut p = scaling.unscale(&solution.p);
    symmetrize(&mut p);
    let evaluation = evaluate(problem, &p)?;
    let refined = Refined {
        p,
        evaluation,
        closed_loop_eigenvalues: solution.closed_loop_eigenvalues,
        steps: solution.newton_steps,
    };
    finish(
        refined,
        solution.doubling_steps,
        Domain::Continuous,
        problem.a.norm(),
    )
}

/// Doubling from the Cayley transform of `start` (the problem itself, or
/// one with a heavier `Q`) with shift `gamma`, Newton refinement on
/// `problem`.
fn attempt(
    problem: &Problem,
    start: &Problem,
    gamma: f64,
) -> Result<RiccatiSolution, RiccatiError> {
    let (a0, g0, h0) = cayley(start, gamma)?;
    let doubled = doubling(a0, g0, h0)?;
    let refined = refine(
        doubled.x,
        Domain::Continuous,
        ResidualPrecision::Doubled,
        |p| evaluate(problem, p),
    )?;
    finish(refined, doubled.steps, Domain::Continuous, problem.a.norm())
}

/// [`attempt`] with the shift of `start`, then with its safe shift.
fn from_start(problem: &Problem, start: &Problem) -> Result<RiccatiSolution, RiccatiError> {
    let safe = care_safe_shift(start);
    match care_shift(start) {
        Some(gamma) => attempt(problem, start, gamma).or_else(|first| {
            if (gamma - safe).abs() <= 1e-3 * safe {
                Err(first)
            } else {
                attempt(problem, start, safe)
            }
        }),
        None => attempt(problem, start, safe),
    }
}

/// [`from_start`] from `problem` itself, then from the problems with a
/// heavier `Q` of [`HEAVIER_Q`] in turn; the first error if none succeeds.
fn solve_with_fallbacks(problem: &Problem) -> Result<RiccatiSolution, RiccatiError> {
    from_start(problem, problem).or_else(|first| {
        let q_norm = problem.q.norm();
        for relative in HEAVIER_Q {
            let mut q_heavier = problem.q.clone();
            for i in 0..problem.n {
                q_heavier[(i, i)] += relative * q_norm;
            }
            let Ok(start) = validate(&problem.a, &problem.b, &q_heavier, &problem.r) else {
                continue;
            };
            if let Ok(solution) = from_start(problem, &start) {
                return Ok(solution);
            }
        }
        Err(first)
    })
}

/// Relative weights `α` of the identity added to `Q` (times `‖Q‖_F`) for
/// the fallback start, tried in turn when the doubling from the problem
/// itself gives no accepted solution.
///
/// When the closed loop has an eigenvalue within round-off of the imaginary
/// axis (CAREX Ex. 2.8: `−5·10⁻¹³ ± i`), or a mode that `Q` weighs only at
/// the round-off level of the transformed data (CAREX Ex. 2.6 with
/// `ε = 10⁷`: 10⁻¹⁴ of `‖Q‖`), the doubling can converge to a solution whose
/// closed loop is not stable, and no Newton step leaves it. The stabilizing
/// solution `X_α` of the CARE with `Q + α‖Q‖_F I` has `X_α ⪰ X` and a
/// closed loop pushed away from the axis, and Kleinman's iteration from it
/// stays stabilizing and converges monotonically to `X` (Kleinman, *IEEE
/// TAC* 13(1), 1968), quadratically once close.
const HEAVIER_Q: [f64; 3] = [1e-8, 1e-6, 1e-4];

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
