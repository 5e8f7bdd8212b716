//! Typed errors of the Riccati solvers.
//!
//! Every variant names the matrix (or the matrix pair) that caused it, so that
//! a design script can tell the user what to fix. The solvers never return a
//! solution they could not verify: a bad answer is always one of these errors.

use nalgebra::Complex;
use std::fmt;

/// The matrices handed to [`solve_care`](super::solve_care) and
/// [`solve_dare`](super::solve_dare), and the derived ones an error can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RiccatiMatrix {
    /// The state matrix `A` (n×n).
    A,
    /// The input matrix `B` (n×m).
    B,
    /// The state weight `Q` (n×n).
    Q,
    /// The input weight `R` (m×m).
    R,
    /// The closed-loop matrix `A − B K` of the computed gain.
    ClosedLoop,
    /// The doubling iterates (SDA) started from `A`, `B R⁻¹ Bᵀ` and `Q`.
    Doubling,
}

impl fmt::Display for RiccatiMatrix {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Self::A => "A",
            Self::B => "B",
            Self::Q => "Q",
            Self::R => "R",
            Self::ClosedLoop => "A - B K",
            Self::Doubling => "doubling iterates of (A, B R^-1 B^T, Q)",
        };
        f.write_str(name)
    }
}

/// Why a Riccati equation was not solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// A matrix has no rows or no columns.
    #[error("matrix {matrix} is empty ({rows}x{cols})")]
    Empty {
        /// The empty matrix.
        matrix: RiccatiMatrix,
        /// Its number of rows.
        rows: usize,
        /// Its number of columns.
        cols: usize,
    },

    /// A matrix does not have the shape implied by the others.
    #[error(
        "matrix {matrix} is {found_rows}x{found_cols}, expected {expected_rows}x{expected_cols}"
    )]
    DimensionMismatch {
        /// The matrix of the wrong shape.
        matrix: RiccatiMatrix,
        /// The shape it must have, rows.
        expected_rows: usize,
        /// The shape it must have, columns.
        expected_cols: usize,
        /// The shape it has, rows.
        found_rows: usize,
        /// The shape it has, columns.
        found_cols: usize,
    },

    /// A matrix holds a NaN or an infinity.
    #[error("matrix {matrix} has a non-finite entry at ({row}, {col})")]
    NonFinite {
        /// The matrix.
        matrix: RiccatiMatrix,
        /// Row of the first non-finite entry.
        row: usize,
        /// Column of the first non-finite entry.
        col: usize,
    },

    /// A weight matrix is not symmetric.
    #[error(
        "matrix {matrix} is not symmetric: |{matrix} - {matrix}^T|_F / |{matrix}|_F = {asymmetry:.3e} > {tolerance:.1e}"
    )]
    NotSymmetric {
        /// `Q` or `R`.
        matrix: RiccatiMatrix,
        /// The relative asymmetry `‖X − Xᵀ‖_F / ‖X‖_F`.
        asymmetry: f64,
        /// The tolerance it exceeds.
        tolerance: f64,
    },

    /// The state weight has a negative eigenvalue.
    #[error(
        "matrix {matrix} is not positive semidefinite: eigenvalue {min_eigenvalue:.6e} < -{tolerance:.1e} * {scale:.6e}"
    )]
    NotPositiveSemidefinite {
        /// `Q`.
        matrix: RiccatiMatrix,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
        /// Its largest eigenvalue magnitude, the scale of the test.
        scale: f64,
        /// The relative tolerance.
        tolerance: f64,
    },

    /// The input weight is singular, indefinite or too ill-conditioned.
    #[error(
        "matrix {matrix} is not positive definite: eigenvalue {min_eigenvalue:.6e} <= {tolerance:.1e} * {scale:.6e}"
    )]
    NotPositiveDefinite {
        /// `R`.
        matrix: RiccatiMatrix,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
        /// Its largest eigenvalue magnitude, the scale of the test.
        scale: f64,
        /// The relative tolerance.
        tolerance: f64,
    },

    /// A mode of `A` that must be stabilized is not reachable from `B`.
    #[error(
        "pair (A, B) is not stabilizable: eigenvalue {eigenvalue} of A fails the Hautus test, \
         sigma_min([A - lambda I, B]) (scaled) = {sigma_min:.3e} <= {tolerance:.1e}"
    )]
    NotStabilizable {
        /// The offending eigenvalue of `A` (rad/s for CARE, dimensionless for DARE).
        eigenvalue: Complex<f64>,
        /// The scaled smallest singular value of the Hautus matrix.
        sigma_min: f64,
        /// The relative tolerance.
        tolerance: f64,
    },

    /// A mode of `A` that is not asymptotically stable is not seen by `Q`.
    #[error(
        "pair (A, Q^1/2) is not detectable: eigenvalue {eigenvalue} of A fails the Hautus test, \
         sigma_min([A - lambda I; Q^1/2]) (scaled) = {sigma_min:.3e} <= {tolerance:.1e}"
    )]
    NotDetectable {
        /// The offending eigenvalue of `A`.
        eigenvalue: Complex<f64>,
        /// The scaled smallest singular value of the Hautus matrix.
        sigma_min: f64,
        /// The relative tolerance.
        tolerance: f64,
    },

    /// An iteration (doubling, Schur form, symmetric eigenproblem) did not converge.
    #[error("no convergence of {stage} on {matrix} after {iterations} iterations")]
    NoConvergence {
        /// The matrix (or iterates) the stage worked on.
        matrix: RiccatiMatrix,
        /// What did not converge.
        stage: &'static str,
        /// Iterations spent.
        iterations: usize,
    },

    /// A linear system met during the solve was numerically singular.
    #[error("singular system in {stage} built from {matrix}")]
    Singular {
        /// The matrix the system was built from.
        matrix: RiccatiMatrix,
        /// Where it happened.
        stage: &'static str,
    },

    /// The computed gain does not stabilize the plant.
    #[error(
        "closed loop {matrix} of the computed solution is not stable: eigenvalue {eigenvalue}, \
         {relative_margin:.3e} past the stability boundary (Re lambda / |A|_F for the CARE, \
         |lambda| - 1 for the DARE): the problem is this close to marginal"
    )]
    NotStabilizing {
        /// `A − B K`.
        matrix: RiccatiMatrix,
        /// The eigenvalue of the closed loop nearest the unstable side: the
        /// largest `Re λ` (CARE) or `|λ|` (DARE); `Re λ ≥ 0` or `|λ| ≥ 1`.
        eigenvalue: Complex<f64>,
        /// How far past the boundary it is, relative: `Re λ / ‖A‖_F`
        /// (CARE) or `|λ| − 1` (DARE), `≥ 0` (NaN if the eigenvalue is).
        relative_margin: f64,
    },

    /// The closed loop is stable as computed, but within round-off of the
    /// stability boundary (see
    /// [`MARGINAL_BAND_ULPS`](super::MARGINAL_BAND_ULPS)): neither its
    /// stability nor the solution can be vouched for.
    #[error(
        "closed loop A - B K of the computed solution is within round-off of marginal: \
         eigenvalue {eigenvalue}, Re lambda / |A|_F = {relative_margin:.3e}, inside the \
         round-off band {band:.1e} (|lambda| - 1 for the DARE); the problem is this close to \
         marginal"
    )]
    MarginallyStable {
        /// The closed-loop eigenvalue nearest the boundary.
        eigenvalue: Complex<f64>,
        /// `Re λ / ‖A‖_F` (CARE) or `|λ| − 1` (DARE), negative.
        relative_margin: f64,
        /// The half-width of the band in the same units:
        /// `MARGINAL_BAND_ULPS · ε ‖A − B K‖_F`, divided by `‖A‖_F` for the
        /// CARE.
        band: f64,
    },

    /// The refined solution still leaves a residual above the accepted bound.
    #[error(
        "relative residual {relative_residual:.3e} of the Riccati equation in (A, B, Q, R) exceeds {tolerance:.1e}"
    )]
    ResidualTooLarge {
        /// The relative residual reached.
        relative_residual: f64,
        /// The bound, [`MAX_RELATIVE_RESIDUAL`](super::MAX_RELATIVE_RESIDUAL).
        tolerance: f64,
    },
}
