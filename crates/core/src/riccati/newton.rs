//! Newton refinement of an approximate stabilizing Riccati solution:
//! Newton–Kleinman for the CARE, Hewer's iteration for the DARE, both in
//! correction form.
//!
//! With `K(P)` the gain of `P`, `F = A − B K(P)` the closed loop and
//! `Res(P)` the residual of the equation, the Fréchet derivative of `Res` at
//! `P` is `Δ ↦ Fᵀ Δ + Δ F` (continuous) or `Δ ↦ Fᵀ Δ F − Δ` (discrete), so
//! the Newton step solves
//!
//! ```text
//! Fᵀ Δ + Δ F = −Res(P)        (Kleinman, IEEE TAC 13(1), 1968)
//! Fᵀ Δ F − Δ = −Res(P)        (Hewer, IEEE TAC 16(4), 1971)
//! ```
//!
//! and sets `P ← P + Δ`. This is algebraically the classical iteration
//! (solve for the next `P` from `K(P)`), but solving for the correction keeps
//! the right-hand side at the size of the residual, which is what makes the
//! step gain digits near the solution (Benner & Byers, *IEEE TAC* 43(1),
//! 1998, discuss this form). At least one step is always taken; see
//! [`refine`] for when the iteration stops.

use super::error::{RiccatiError, RiccatiMatrix};
use super::hautus::Domain;
use super::lyapunov::RealSchur;
use super::validate::symmetrize;
use nalgebra::{Complex, DMatrix};

/// Maximum number of Newton steps.
pub(crate) const MAX_NEWTON_STEPS: usize = 16;

/// Largest relative change `‖F' − F‖_F / ‖F'‖_F` of the closed loop in the
/// last step for which the eigenvalues are read from the Schur form of the
/// closed loop before that step (they are then the exact eigenvalues of a
/// matrix within that relative distance of the final closed loop).
const EIGENVALUE_REUSE_TOLERANCE: f64 = 1e-12;

/// Stability margin (relative to `‖F‖_F` for the CARE, absolute on `|λ|`
/// for the DARE) required of reused eigenvalues; closer to the boundary the
/// Schur form of the final closed loop is computed.
const EIGENVALUE_REUSE_MARGIN: f64 = 1e-6;

/// The residual of the equation at some `P`, with what the Newton step needs.
pub(crate) struct Evaluation {
    /// `Res(P)`, symmetric.
    pub residual: DMatrix<f64>,
    /// `‖Res(P)‖_F` divided by the sum of the Frobenius norms of the terms.
    pub relative_residual: f64,
    /// The gain `K(P)`, m×n.
    pub gain: DMatrix<f64>,
    /// The closed loop `A − B K(P)`, n×n.
    pub closed_loop: DMatrix<f64>,
}

/// A refined solution.
pub(crate) struct Refined {
    /// The refined `P`.
    pub p: DMatrix<f64>,
    /// Its evaluation.
    pub evaluation: Evaluation,
    /// The eigenvalues of its closed loop.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// Newton steps accepted.
    pub steps: usize,
}

fn clearly_stable(eigenvalues: &[Complex<f64>], domain: Domain, scale: f64) -> bool {
    eigenvalues.iter().all(|l| match domain {
        Domain::Continuous => l.re < -EIGENVALUE_REUSE_MARGIN * scale,
        Domain::Discrete => l.norm() < 1.0 - EIGENVALUE_REUSE_MARGIN,
    })
}

/// How precisely `evaluate` computes the residual.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ResidualPrecision {
    /// In float64: the residual of any `P` carries a round-off of order
    /// `n ε` relative, and the iteration stops when it is reached.
    Working,
    /// In doubled precision (`accurate`): the residual is that of the
    /// float64 `P` itself, and the iteration goes on while the correction
    /// shrinks, after the relative residual has reached `n ε`.
    Doubled,
}

/// Refines `p` (n×n) by Newton steps; `evaluate` computes the residual and
/// the closed loop of a candidate.
///
/// With [`ResidualPrecision::Working`], a step is kept when it decreases the
/// relative residual; the iteration stops after a step that decreased it by
/// less than half (round-off reached), or below `n ε` (the round-off of
/// evaluating the residual itself), or when a step does not decrease it
/// (that step is discarded).
///
/// With [`ResidualPrecision::Doubled`], the residual of an ill-conditioned
/// problem can be at `n ε` while `P` is still far from the solution (the
/// error is `sep⁻¹` times the residual), so the size of the correction
/// `δ = ‖Δ‖_F/‖P‖_F` decides: a step is kept when it decreases the
/// relative residual, or when the residual is at most `n ε` and `δ` is at
/// most half the previous one (Newton still converging); the iteration stops
/// after a step with `δ ≤ ε` (below the rounding of `P`), or with `δ` more
/// than half the previous one once the residual is at most `n ε` (round-off
/// reached), or when a step is not kept (it is discarded). Above `n ε` it
/// goes on while the residual decreases, so that Kleinman's iteration from a
/// distant stabilizing start (see `care`) has the steps it needs.
pub(crate) fn refine(
    mut p: DMatrix<f64>,
    domain: Domain,
    precision: ResidualPrecision,
    evaluate: impl Fn(&DMatrix<f64>) -> Result<Evaluation, RiccatiError>,
) -> Result<Refined, RiccatiError> {
    let floor = p.nrows() as f64 * f64::EPSILON;
    let mut previous_correction = f64::INFINITY;
    let mut evaluation = evaluate(&p)?;
    let mut schur = RealSchur::new(evaluation.closed_loop.clone(), RiccatiMatrix::ClosedLoop)?;
    let mut steps = 0;
    for _ in 0..MAX_NEWTON_STEPS {
        let rhs = -&evaluation.residual;
        let delta = match domain {
            Domain::Continuous => schur.solve_continuous(&rhs),
            Domain::Discrete => schur.solve_discrete(&rhs),
        };
        // A singular step equation leaves `P` as it is; the caller's checks
        // of stability and residual decide on it.
        let Ok(delta) = delta else { break };
        let correction = delta.norm() / p.norm().max(f64::MIN_POSITIVE);
        let mut candidate = &p + delta;
        symmetrize(&mut candidate);
        let Ok(next) = evaluate(&candidate) else {
            break;
        };
        // NaN compares as not smaller: such a step is discarded too.
        let decreased = next
            .relative_residual
            .partial_cmp(&evaluation.relative_residual)
            == Some(std::cmp::Ordering::Less);
        let contracting = correction <= 0.5 * previous_correction;
        let (keep, done) = match precision {
            ResidualPrecision::Working => (
                decreased,
                next.relative_residual <= floor
                    || next.relative_residual > 0.5 * evaluation.relative_residual,
            ),
            ResidualPrecision::Doubled => (
                decreased || (contracting && next.relative_residual <= floor),
                correction <= f64::EPSILON || (!contracting && next.relative_residual <= floor),
            ),
        };
        if !keep {
            break;
        }
        previous_correction = correction;
        let scale = next.closed_loop.norm();
        let moved = (&next.closed_loop - &evaluation.closed_loop).norm() / scale;
        p = candidate;
        evaluation = next;
        steps += 1;
        if done && moved <= EIGENVALUE_REUSE_TOLERANCE {
            let closed_loop_eigenvalues = schur.eigenvalues();
            if clearly_stable(&closed_loop_eigenvalues, domain, scale) {
                return Ok(Refined {
                    p,
                    evaluation,
                    closed_loop_eigenvalues,
                    steps,
                });
            }
        }
        schur = RealSchur::new(evaluation.closed_loop.clone(), RiccatiMatrix::ClosedLoop)?;
        if done {
            break;
        }
    }
    Ok(Refined {
        p,
        closed_loop_eigenvalues: schur.eigenvalues(),
        evaluation,
        steps,
    })
}
