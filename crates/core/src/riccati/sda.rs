//! The structure-preserving doubling algorithm (SDA) for the discrete-time
//! algebraic Riccati equation in the form
//!
//! `X = H + Aᵀ X (I + G X)⁻¹ A`,  with `G = Gᵀ ⪰ 0`, `H = Hᵀ ⪰ 0`,
//!
//! whose stabilizing solution is the limit of `H_k` in
//!
//! ```text
//! W_k     = I + G_k H_k
//! A_{k+1} = A_k W_k⁻¹ A_k
//! G_{k+1} = G_k + A_k W_k⁻¹ G_k A_kᵀ
//! H_{k+1} = H_k + A_kᵀ H_k W_k⁻¹ A_k
//! ```
//!
//! (Chu, Fan, Lin & Wang, *Int. J. Control* 77(8), 2004; Chu, Fan & Lin,
//! *Linear Algebra Appl.* 396, 2005). `W_k` is nonsingular because `G_k H_k` has
//! nonnegative eigenvalues. The iteration converges quadratically, with
//! `‖H_k − X‖ = O(ρ^{2^k})`, `ρ` the spectral radius of the closed loop,
//! under stabilizability and detectability; it needs no inverse of `A`.

use super::dense::{Lu, gemm, gemm_symmetric, transpose_to};
use super::error::{RiccatiError, RiccatiMatrix};
use nalgebra::DMatrix;

/// Maximum number of doubling steps (each squares the closed-loop spectrum;
/// even a closed-loop pole at `1 − 10⁻¹²` in modulus is resolved in 45).
pub(crate) const MAX_DOUBLING_STEPS: usize = 100;

/// The relative change of `H_k` below which the iteration has converged.
const DOUBLING_TOLERANCE: f64 = 1e-13;

/// The relative change below which the convergence is taken as quadratic,
/// and the iteration stops once the predicted next change is below
/// [`DOUBLING_TOLERANCE`] (the last step would only confirm it).
const QUADRATIC_REGIME: f64 = 1e-6;

/// The relative change below which a change that stops decreasing is taken
/// as round-off stagnation (the Newton refinement finishes the job).
const STAGNATION_TOLERANCE: f64 = 1e-9;

/// The result of the doubling iteration.
pub(crate) struct Doubling {
    /// The approximate stabilizing solution.
    pub x: DMatrix<f64>,
    /// Doubling steps taken.
    pub steps: usize,
}

/// Runs SDA from `(A₀, G₀, H₀)`; the three matrices are n×n and consumed as
/// workspace.
pub(crate) fn doubling(
    mut a: DMatrix<f64>,
    mut g: DMatrix<f64>,
    mut h: DMatrix<f64>,
) -> Result<Doubling, RiccatiError> {
    let n = a.nrows();
    let mut w = DMatrix::<f64>::zeros(n, n);
    let mut lu = Lu::new(n);
    let mut rhs = DMatrix::<f64>::zeros(n, 2 * n);
    let mut x1 = DMatrix::<f64>::zeros(n, n);
    let mut x2 = DMatrix::<f64>::zeros(n, n);
    let mut at = DMatrix::<f64>::zeros(n, n);
    let mut tmp = DMatrix::<f64>::zeros(n, n);
    let mut a_next = DMatrix::<f64>::zeros(n, n);
    let mut previous_change = f64::INFINITY;
    for step in 1..=MAX_DOUBLING_STEPS {
        // W = I + G H.
        w.fill_with_identity();
        gemm(&mut w, 1.0, &g, &h, 1.0);
        // X₁ = W⁻¹ A, X₂ = W⁻¹ G.
        if !lu.factor(&w) {
            return Err(RiccatiError::Singular {
                matrix: RiccatiMatrix::Doubling,
                stage: "I + G_k H_k of the doubling step",
            });
        }
        rhs.columns_mut(0, n).copy_from(&a);
        rhs.columns_mut(n, n).copy_from(&g);
        lu.solve_in_place(&mut rhs);
        x1.copy_from(&rhs.columns(0, n));
        x2.copy_from(&rhs.columns(n, n));
        transpose_to(&a, &mut at);
        // G ← G + A X₂ Aᵀ (symmetric: X₂ = (I + G H)⁻¹ G = G (I + H G)⁻¹).
        gemm(&mut tmp, 1.0, &x2, &at, 0.0);
        gemm_symmetric(&mut g, 1.0, &a, &tmp, 1.0);
        // H ← H + Aᵀ H X₁ (symmetric likewise); the increment measures
        // convergence.
        gemm(&mut a_next, 1.0, &h, &x1, 0.0);
        gemm_symmetric(&mut tmp, 1.0, &at, &a_next, 0.0);
        let change = tmp.norm();
        h += &tmp;
        // A ← A X₁.
        gemm(&mut a_next, 1.0, &a, &x1, 0.0);
        std::mem::swap(&mut a, &mut a_next);

        let h_norm = h.norm();
        if !h_norm.is_finite() || !change.is_finite() {
            return Err(RiccatiError::NoConvergence {
                matrix: RiccatiMatrix::Doubling,
                stage: "doubling iteration (overflow)",
                iterations: step,
            });
        }
        let relative = if h_norm > 0.0 {
            change / h_norm
        } else {
            change
        };
        // In the quadratic regime δₖ₊₁ ≈ C δₖ², with C ≈ δₖ/δₖ₋₁²: the next
        // change is predicted as δₖ³/δₖ₋₁².
        let predicted = relative * (relative / previous_change).powi(2);
        if relative <= DOUBLING_TOLERANCE
            || (relative <= QUADRATIC_REGIME && predicted <= DOUBLING_TOLERANCE)
            || (relative <= STAGNATION_TOLERANCE && relative >= previous_change)
        {
            return Ok(Doubling { x: h, steps: step });
        }
        previous_change = relative;
    }
    Err(RiccatiError::NoConvergence {
        matrix: RiccatiMatrix::Doubling,
        stage: "doubling iteration",
        iterations: MAX_DOUBLING_STEPS,
    })
}
