//! Algebraic Riccati equations for the offline design of LQR gains.
//!
//! For the cost `∫ xᵀQx + uᵀRu dt` (continuous) or `Σ xᵀQx + uᵀRu`
//! (discrete) under `u = −K x`:
//!
//! * [`solve_care`]: `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`, `K = R⁻¹ Bᵀ P`;
//! * [`solve_dare`]: `P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q`,
//!   `K = (R + Bᵀ P B)⁻¹ Bᵀ P A`.
//!
//! Both return the stabilizing solution in a [`RiccatiSolution`], or a typed
//! [`RiccatiError`]; they never return an answer they have not checked.
//!
//! # Method
//!
//! 1. **Data checks** (`validate`): shapes (the error names the matrix and
//!    both shapes); finite entries; `Q` and `R` symmetric to
//!    [`SYMMETRY_TOLERANCE`]; `Q ⪰ 0` to [`PSD_TOLERANCE`]; `R ≻ 0` with
//!    `λ_min(R) > PD_TOLERANCE · λ_max(R)`.
//! 2. **Structural checks** (`hautus`): `(A, B)` stabilizable and
//!    `(A, Q^{1/2})` detectable by the Popov–Belevitch–Hautus rank test on the
//!    eigenvalues of `A` with `Re λ ≥ 0` (CARE) or `|λ| ≥ 1` (DARE), with the
//!    relative tolerance [`HAUTUS_TOLERANCE`] on the smallest singular value
//!    of the block-normalised Hautus matrix. Both run before solving when `Q`
//!    is singular. When `Q` is positive definite, detectability holds for any
//!    `A` and the stabilizing gain found proves stabilizability, so the
//!    eigenvalues of `A` are only computed, and `(A, B)` only tested, if the
//!    solve fails or leaves a closed-loop eigenvalue within the tolerance of
//!    the stability boundary (see `solve_checked`).
//! 3. **Balancing** (`balance`, CARE only): a symplectic diagonal scaling of
//!    the Hamiltonian, `diag(D, D⁻¹)` from a Parlett–Reinsch balancing of
//!    `|ℋ|` as in scipy's `solve_continuous_are(balanced=True)` (Benner,
//!    *SIAM J. Sci. Comput.* 22(5), 2001), and a scaling of `G` against `Q`,
//!    all by powers of 2 (exact); steps 4 to 7 run on the balanced problem,
//!    and on the original one if they fail there.
//! 4. **Spectral shift** (`shift`): the CARE is mapped to a discrete-time
//!    problem in standard symplectic form by a Cayley transform of its
//!    Hamiltonian (Chu, Fan & Lin 2005); the DARE, already in that form, gets
//!    a Möbius transform of its symplectic pencil that spreads the
//!    closed-loop poles crowding `1` in sampled plants. Both shifts are set to
//!    the geometric mean of the closed-loop poles, read off a determinant
//!    before solving; if that shift fails, the solve is repeated once with a
//!    safe one. If that fails too, the CARE's doubling is started from the
//!    problem with `Q + α‖Q‖_F I` (`α` = 10⁻⁸, 10⁻⁶, 10⁻⁴ in turn), whose
//!    stabilizing solution lies above the sought one with a closed loop
//!    further from the axis, and step 6 is Kleinman's iteration from there
//!    (near-marginal problems: CAREX Ex. 2.8).
//! 5. **Doubling** (`sda`): the structure-preserving doubling algorithm on
//!    `P = H + Aᵀ P (I + G P)⁻¹ A` (Chu, Fan, Lin & Wang, "Structure-preserving
//!    algorithms for periodic discrete-time algebraic Riccati equations",
//!    *Int. J. Control* 77(8), 2004; Chu, Fan & Lin, "A structure-preserving
//!    doubling algorithm for continuous-time algebraic Riccati equations",
//!    *Linear Algebra Appl.* 396, 2005; Huang, Li & Lin, *Structure-Preserving
//!    Doubling Algorithms for Nonlinear Matrix Equations*, SIAM 2018):
//!    quadratic convergence, no inverse of `A`, `O(n³)` per step, no
//!    allocation in the loop.
//! 6. **Newton refinement** (`newton`, `lyapunov`): Newton–Kleinman steps for
//!    the CARE (Kleinman, *IEEE TAC* 13(1), 1968), Hewer steps for the DARE
//!    (Hewer, *IEEE TAC* 16(4), 1971), in correction form, each solving a
//!    Lyapunov or Stein equation by Bartels–Stewart on the real Schur form of
//!    the closed loop (Bartels & Stewart, *Comm. ACM* 15(9), 1972). At least
//!    one step is always computed. DARE: steps go on while the relative
//!    residual decreases (a step that does not decrease it is discarded, and
//!    the iteration stops after one that gains less than a factor 2 or
//!    reaches `n ε`, the round-off of evaluating the residual). CARE: the
//!    residual is evaluated in doubled precision (`accurate`), so that the
//!    iteration converges to the rounded solution of ill-conditioned problems
//!    instead of stalling at `ε/sep`; a step is also kept, and the iteration
//!    goes on, while the residual is at `n ε` and the correction `‖ΔP‖/‖P‖`
//!    at least halves, and it stops on a correction below `ε` or one that no
//!    longer halves.
//! 7. **Acceptance**: every closed-loop eigenvalue strictly stable
//!    (`Re λ < 0`, or `|λ| < 1`), and relative residual at most
//!    [`MAX_RELATIVE_RESIDUAL`]; otherwise [`RiccatiError::NotStabilizing`]
//!    (which gives the eigenvalue nearest the unstable side and how far past
//!    the boundary it is, `Re λ/‖A‖_F` or `|λ| − 1`) or
//!    [`RiccatiError::ResidualTooLarge`]. A closed loop computed stable but
//!    within the round-off band of [`MARGINAL_BAND_ULPS`]` · ε ‖A − B K‖_F`
//!    of the boundary is refused too, with
//!    [`RiccatiError::MarginallyStable`] and its margin. A near-marginal
//!    problem outside that band is solved and reported like any other: its
//!    closed-loop eigenvalues (the one nearest the axis tells how near) and
//!    its relative residual are in the [`RiccatiSolution`].
//!
//! The closed-loop eigenvalues returned are those of the real Schur form of
//! `A − B K` computed for the last Newton step; when that step moved the
//! closed loop by less than `10⁻¹²` (relative, Frobenius) and every
//! eigenvalue is at least `10⁻⁶` inside the stability boundary, they are
//! reused rather than recomputed (they are then the exact eigenvalues of a
//! matrix within `10⁻¹²` of the final `A − B K`), otherwise the Schur form of
//! the final closed loop is computed.
//!
//! # Relative residual
//!
//! `‖Res(P)‖_F` divided by the sum of the Frobenius norms of the terms of the
//! equation: `‖AᵀP‖ + ‖PA‖ + ‖PBR⁻¹BᵀP‖ + ‖Q‖` for the CARE and
//! `‖AᵀPA‖ + ‖P‖ + ‖AᵀPB(R + BᵀPB)⁻¹BᵀPA‖ + ‖Q‖` for the DARE. It is of the
//! order of the machine precision for a backward-stable solution.

mod accurate;
mod balance;
mod care;
mod dare;
mod dense;
pub mod error;
mod hautus;
mod lyapunov;
mod newton;
mod sda;
mod shift;
mod validate;

pub use care::solve_care;
pub use dare::solve_dare;
pub use error::{RiccatiError, RiccatiMatrix};

use hautus::Domain;
use nalgebra::{Complex, DMatrix};
use newton::Refined;

/// Relative asymmetry `‖X − Xᵀ‖_F / ‖X‖_F` above which `Q` or `R` is refused.
pub const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// `Q` is refused when `λ_min(Q) < −PSD_TOLERANCE · max|λ(Q)|`.
pub const PSD_TOLERANCE: f64 = 1e-12;

/// `R` is refused when `λ_min(R) ≤ PD_TOLERANCE · max|λ(R)|` (indefinite,
/// singular, or with a condition number above 10¹³).
pub const PD_TOLERANCE: f64 = 1e-13;

/// Relative tolerance of the Hautus rank tests: a pair fails when the
/// smallest singular value of `[(A − λI)/‖A‖_F, B/‖B‖_F]` (or of
/// `[(A − λI)/‖A‖_F; C/‖C‖_F]`, `CᵀC = Q`) is at most this.
pub const HAUTUS_TOLERANCE: f64 = 1e-8;

/// Largest relative residual of an accepted solution.
pub const MAX_RELATIVE_RESIDUAL: f64 = 1e-9;

/// Width of the round-off band around the stability boundary, in units of
/// `ε ‖A − B K‖_F`: a closed-loop eigenvalue computed inside it (`Re λ`
/// above `−MARGINAL_BAND_ULPS · ε ‖A − B K‖_F`, or `|λ|` above
/// `1 − MARGINAL_BAND_ULPS · ε ‖A − B K‖_F`) is refused with
/// [`RiccatiError::MarginallyStable`]. A backward-stable eigenvalue solver
/// computes `λ` to `ε ‖A − B K‖_F` times its condition number; inside the
/// band, the sign of its distance to the boundary is not known for
/// condition numbers of 100 or more, and neither is the solution (CAREX
/// Ex. 2.8 with `ε = 10⁻⁷`, closed loop `−4.8·10⁻¹⁵ ± i`: a `P` off by 70%
/// has a relative residual of `2·10⁻¹⁵` and a closed loop computed stable).
pub const MARGINAL_BAND_ULPS: f64 = 100.0;

/// The stabilizing solution of an algebraic Riccati equation.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// The solution `P`, n×n, symmetric positive semidefinite (cost-to-go
    /// matrix: cost units per squared state unit).
    pub p: DMatrix<f64>,
    /// The optimal gain `K` of `u = −K x`, m×n (input units per state unit).
    pub k: DMatrix<f64>,
    /// The eigenvalues of `A − B K`: rad/s with `Re < 0` for the CARE,
    /// dimensionless inside the unit circle for the DARE.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// The relative residual of `P` (see the module documentation).
    pub relative_residual: f64,
    /// Doubling steps taken.
    pub doubling_steps: usize,
    /// Newton refinement steps accepted.
    pub newton_steps: usize,
}

/// Runs `solve` with the structural checks of `(A, B)` and `(A, Q^{1/2})`
/// where they are needed:
///
/// * if `Q` is singular (relative `σ_min(Q^{1/2})` at most the Hautus
///   tolerance), both Hautus tests run on the eigenvalues of `A` before
///   solving;
/// * if `Q` is positive definite, `(A, Q^{1/2})` is detectable whatever `A`
///   is, and no eigenvalue of `A` is needed unless the solve fails: a
///   stabilizing gain proves `(A, B)` stabilizable. The Hautus test of
///   `(A, B)` then runs only if the solve fails (to report
///   [`RiccatiError::NotStabilizable`] with the offending eigenvalue rather than
///   the symptom) or if a closed-loop eigenvalue lies within the Hautus
///   tolerance of the stability boundary (where an uncontrollable marginal
///   mode of `A` would sit).
fn solve_checked(
    problem: &validate::Problem,
    domain: Domain,
    solve: impl FnOnce() -> Result<RiccatiSolution, RiccatiError>,
) -> Result<RiccatiSolution, RiccatiError> {
    let a_eigenvalues = || -> Result<Vec<Complex<f64>>, RiccatiError> {
        Ok(lyapunov::RealSchur::new(problem.a.clone(), RiccatiMatrix::A)?.eigenvalues())
    };
    if problem.q_sqrt_relative_sigma_min <= HAUTUS_TOLERANCE {
        let eigenvalues = a_eigenvalues()?;
        hautus::check_stabilizable(&problem.a, &problem.b, &eigenvalues, domain)?;
        hautus::check_detectable(
            &problem.a,
            &problem.q_sqrt,
            problem.q_sqrt_relative_sigma_min,
            &eigenvalues,
            domain,
        )?;
        return solve();
    }
    let a_scale = problem.a.norm().max(f64::MIN_POSITIVE);
    let clearly_stable = |l: &Complex<f64>| match domain {
        Domain::Continuous => l.re < -HAUTUS_TOLERANCE * a_scale,
        Domain::Discrete => l.norm() < 1.0 - HAUTUS_TOLERANCE,
    };
    match solve() {
        Ok(solution) if solution.closed_loop_eigenvalues.iter().all(clearly_stable) => Ok(solution),
        result => {
            hautus::check_stabilizable(&problem.a, &problem.b, &a_eigenvalues()?, domain)?;
            result
        }
    }
}

/// Accepts or refuses a refined solution; `a_norm` is `‖A‖_F`, the scale
/// of the margin reported for an unstable closed loop.
fn finish(
    refined: Refined,
    doubling_steps: usize,
    domain: Domain,
    a_norm: f64,
) -> Result<RiccatiSolution, RiccatiError> {
    // The eigenvalue nearest the unstable side, and how far past the
    // boundary it is (NaN first).
    let margin = |l: &Complex<f64>| match domain {
        Domain::Continuous => l.re / a_norm.max(f64::MIN_POSITIVE),
        Domain::Discrete => l.norm() - 1.0,
    };
    let worst = refined
        .closed_loop_eigenvalues
        .iter()
        .map(|l| (*l, margin(l)))
        .max_by(|x, y| {
            x.1.is_nan()
                .cmp(&y.1.is_nan())
                .then(x.1.partial_cmp(&y.1).unwrap_or(std::cmp::Ordering::Equal))
        });
    if let Some((eigenvalue, relative_margin)) = worst {
        if relative_margin.is_nan() || relative_margin >= 0.0 {
            return Err(RiccatiError::NotStabilizing {
                matrix: RiccatiMatrix::ClosedLoop,
                eigenvalue,
                relative_margin,
            });
        }
        // The round-off band, in the units of the margin.
        let band_abs = MARGINAL_BAND_ULPS * f64::EPSILON * refined.evaluation.closed_loop.norm();
        let band = match domain {
            Domain::Continuous => band_abs / a_norm.max(f64::MIN_POSITIVE),
            Domain::Discrete => band_abs,
        };
        if relative_margin > -band {
            return Err(RiccatiError::MarginallyStable {
                eigenvalue,
                relative_margin,
                band,
            });
        }
    }
    let relative_residual = refined.evaluation.relative_residual;
    if relative_residual.is_nan() || relative_residual > MAX_RELATIVE_RESIDUAL {
        return Err(RiccatiError::ResidualTooLarge {
            relative_residual,
            tolerance: MAX_RELATIVE_RESIDUAL,
        });
    }
    Ok(RiccatiSolution {
        p: refined.p,
        k: refined.evaluation.gain,
        closed_loop_eigenvalues: refined.closed_loop_eigenvalues,
        relative_residual,
        doubling_steps,
        newton_steps: refined.steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use newton::Evaluation;

    fn refined(eigenvalue: Complex<f64>, relative_residual: f64) -> Refined {
        Refined {
            p: DMatrix::identity(1, 1),
            evaluation: Evaluation {
                residual: DMatrix::zeros(1, 1),
                relative_residual,
                gain: DMatrix::zeros(1, 1),
                closed_loop: DMatrix::from_element(1, 1, eigenvalue.re),
            },
            closed_loop_eigenvalues: vec![eigenvalue],
            steps: 1,
        }
    }

    #[test]
    fn closed_loops_within_round_off_of_the_axis_are_refused() {
        // ‖A − B K‖_F = 1 here (the 1×1 closed loop −1e-15): the band is
        // 100 ε = 2.2e-14 relative to ‖A‖_F = 1.
        let mut r = refined(Complex::new(-1e-15, 0.0), 1e-16);
        r.evaluation.closed_loop = DMatrix::from_element(1, 1, 1.0);
        match finish(r, 3, Domain::Continuous, 1.0) {
            Err(
                e @ RiccatiError::MarginallyStable {
                    relative_margin,
                    band,
                    ..
                },
            ) => {
                assert_eq!(relative_margin, -1e-15);
                assert_eq!(band, MARGINAL_BAND_ULPS * f64::EPSILON);
                assert!(
                    e.to_string().contains(
                        "Re lambda / |A|_F = -1.000e-15, inside the round-off band 2.2e-14"
                    ),
                    "{e}"
                );
            }
            other => panic!("{other:?}"),
        }
        let mut r = refined(Complex::new(-1e-12, 1.0), 1e-16);
        r.evaluation.closed_loop = DMatrix::from_element(1, 1, 1.0);
        assert!(finish(r, 3, Domain::Continuous, 1.0).is_ok());
    }

    #[test]
    fn acceptance_refuses_unstable_loops_and_large_residuals() {
        let stable = Complex::new(-0.5, 0.0);
        assert!(finish(refined(stable, 1e-15), 3, Domain::Continuous, 1.0).is_ok());
        match finish(refined(stable, 2e-9), 3, Domain::Continuous, 1.0) {
            Err(e @ RiccatiError::ResidualTooLarge { .. }) => {
                assert!(e.to_string().contains("exceeds 1.0e-9"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        match finish(refined(stable, f64::NAN), 3, Domain::Continuous, 1.0) {
            Err(RiccatiError::ResidualTooLarge { .. }) => {}
            other => panic!("{other:?}"),
        }
        let marginal = Complex::new(0.0, 2.0);
        match finish(refined(marginal, 1e-15), 3, Domain::Continuous, 1.0) {
            Err(e @ RiccatiError::NotStabilizing { .. }) => {
                assert!(e.to_string().contains("A - B K"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        // The message says how close to marginal: Re λ / ‖A‖_F.
        let just_unstable = Complex::new(3e-13, 1.0);
        match finish(refined(just_unstable, 1e-15), 3, Domain::Continuous, 2.0) {
            Err(
                e @ RiccatiError::NotStabilizing {
                    relative_margin, ..
                },
            ) => {
                assert_eq!(relative_margin, 1.5e-13);
                assert!(
                    e.to_string()
                        .contains("1.500e-13 past the stability boundary"),
                    "{e}"
                );
            }
            other => panic!("{other:?}"),
        }
        // -0.5 is stable in both senses; -1 is not in discrete time.
        assert!(finish(refined(stable, 1e-15), 3, Domain::Discrete, 1.0).is_ok());
        assert!(matches!(
            finish(
                refined(Complex::new(-1.0, 0.0), 1e-15),
                3,
                Domain::Discrete,
                1.0
            ),
            Err(RiccatiError::NotStabilizing { .. })
        ));
    }
}
