//! Spectral transformations that bring a Riccati equation to the standard
//! symplectic form `X = H₀ + A₀ᵀ X (I + G₀ X)⁻¹ A₀` of the doubling
//! algorithm, and the choice of their shift.
//!
//! # CARE: Cayley transform (SDA-1 of Chu, Fan & Lin, *Linear Algebra Appl.*
//! 396, 2005)
//!
//! With `G = B R⁻¹ Bᵀ` and a shift `γ > 0`, the stable invariant subspace
//! `[I; P]` of the Hamiltonian `ℋ = [[A, −G], [−Q, −Aᵀ]]` is the stable
//! deflating subspace of the pencil `(ℋ + γI, ℋ − γI)`, whose eigenvalues
//! `(λ + γ)/(λ − γ)` lie inside the unit circle for `Re λ < 0`. Its standard
//! symplectic form is
//!
//! ```text
//! A_γ = A − γI,   W = A_γ + G A_γ⁻ᵀ Q,
//! A₀ = I + 2γ W⁻¹,   G₀ = 2γ A_γ⁻¹ G W⁻ᵀ,   H₀ = 2γ W⁻ᵀ Q A_γ⁻¹.
//! ```
//!
//! `W = A_γ (I + A_γ⁻¹ G A_γ⁻ᵀ Q)` is nonsingular whenever `A_γ` is (a product
//! of two semidefinite matrices has nonnegative eigenvalues), and `G₀`, `H₀`
//! are symmetric positive semidefinite for every `γ > 0`.
//!
//! # DARE: Möbius transform
//!
//! The DARE is already in that form with `(A, G, Q)`, but a sampled plant
//! has closed-loop poles crowding `1`, where doubling is slow (each step
//! squares the poles). For `|ζ| < 1`, `z ↦ (z − ζ)/(1 − ζz)` maps the unit
//! disc onto itself and `1/z` to the inverse of the image, so the pencil
//! `(M − ζL, L − ζM)` of `M = [[A, 0], [−Q, I]]`, `L = [[I, G], [0, Aᵀ]]` is
//! symplectic with the same stable deflating subspace and the poles spread
//! out. Its standard form (derived like the Cayley one) is
//!
//! ```text
//! A_ζ = I − ζA,   W = A_ζ + ζ² G A_ζ⁻ᵀ Q,
//! G₀ = (1 − ζ²) A_ζ⁻¹ G W⁻ᵀ,   H₀ = (1 − ζ²) W⁻ᵀ Q A_ζ⁻¹,
//! A₀ = A_ζ⁻¹ (A − ζI) − ζ G₀ Q A_ζ⁻¹,
//! ```
//!
//! which is `(A, G, Q)` for `ζ = 0`; `G₀`, `H₀` are again semidefinite.
//!
//! # Choice of the shifts
//!
//! In the variable `s` of the Cayley transform (`z = (1 + s)/(1 − s)` for the
//! DARE), the doubling converges like `max |(s + γ)/(s − γ)|^{2^k}` over the
//! closed-loop poles, and `γ` is best near their geometric mean. That mean is
//! known before solving: the 2n eigenvalues of `ℋ` are `±λᵢ`, so
//! `∏|λᵢ| = |det ℋ|^{1/2}`, and for the DARE
//! `∏|sᵢ| = |det(M − L)/det(M + L)|^{1/2}`. Hence
//! `γ = |det ℋ|^{1/(2n)}` and `ζ = (1 − γ_s)/(1 + γ_s)` with
//! `γ_s = |det(M − L)/det(M + L)|^{1/(2n)}` (two LU factorizations of order
//! 2n). A shift that makes `A_γ`, `A_ζ` or `W` ill-conditioned (1-norm
//! condition above [`SHIFT_CONDITION_LIMIT`]) is refused, and the solvers
//! then fall back to a safe shift: `γ = max(1.1‖A‖_F, (‖G‖_F‖Q‖_F)^{1/4})`
//! (above the spectral radius of `A`), or `ζ = 0`.

use super::dense::{Lu, gemm, gemm_symmetric, norm1, transpose_to};
use super::error::{RiccatiError, RiccatiMatrix};
use super::validate::Problem;
use nalgebra::DMatrix;

/// Largest 1-norm condition number of `A − γI`, `I − ζA` or `W` accepted.
pub(crate) const SHIFT_CONDITION_LIMIT: f64 = 1e8;

/// The starting point `(A₀, G₀, H₀)` of the doubling iteration.
pub(crate) type Start = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// `|det [[X11, X12], [X21, X22]]|^{1/(2n)}` of an order-2n block matrix,
/// or `None` if it is singular or not finite.
fn block_det_root(
    x11: &DMatrix<f64>,
    x12: &DMatrix<f64>,
    x21: &DMatrix<f64>,
    x22: &DMatrix<f64>,
) -> Option<f64> {
    let n = x11.nrows();
    let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(x11);
    m.view_mut((0, n), (n, n)).copy_from(x12);
    m.view_mut((n, 0), (n, n)).copy_from(x21);
    m.view_mut((n, n), (n, n)).copy_from(x22);
    let mut lu = Lu::new(2 * n);
    if !lu.factor(&m) {
        return None;
    }
    let root = (lu.log_abs_det() / (2 * n) as f64).exp();
    (root.is_finite() && root > 0.0).then_some(root)
}

/// The CARE shift `γ = |det ℋ|^{1/(2n)}` (1/s), if `ℋ` is nonsingular.
pub(crate) fn care_shift(problem: &Problem) -> Option<f64> {
    let at = problem.a.transpose();
    block_det_root(&problem.a, &(-&problem.g), &(-&problem.q), &(-at))
}

/// The safe CARE shift `max(1.1‖A‖_F, (‖G‖_F‖Q‖_F)^{1/4})` (1/s).
pub(crate) fn care_safe_shift(problem: &Problem) -> f64 {
    let gamma = (1.1 * problem.a.norm()).max((problem.g.norm() * problem.q.norm()).sqrt().sqrt());
    if gamma > 0.0 && gamma.is_finite() {
        gamma
    } else {
        1.0
    }
}

/// The DARE shift `ζ = (1 − γ_s)/(1 + γ_s)`, if the pencils are regular.
pub(crate) fn dare_shift(problem: &Problem) -> Option<f64> {
    let n = problem.n;
    let ident = DMatrix::<f64>::identity(n, n);
    let at = problem.a.transpose();
    let minus = block_det_root(
        &(&problem.a - &ident),
        &(-&problem.g),
        &(-&problem.q),
        &(&ident - &at),
    )?;
    let plus = block_det_root(
        &(&problem.a + &ident),
        &problem.g,
        &(-&problem.q),
        &(&ident + &at),
    )?;
    let gamma_s = minus / plus;
    let zeta = (1.0 - gamma_s) / (1.0 + gamma_s);
    zeta.is_finite().then_some(zeta)
}

/// Inverts `m` with a condition check; `stage` names it in errors.
fn checked_inverse(
    lu: &mut Lu,
    m: &DMatrix<f64>,
    stage: &'static str,
) -> Result<DMatrix<f64>, RiccatiError> {
    let n = m.nrows();
    let singular = RiccatiError::Singular {
        matrix: RiccatiMatrix::A,
        stage,
    };
    if !lu.factor(m) {
        return Err(singular);
    }
    let mut inv = DMatrix::<f64>::zeros(n, n);
    lu.inverse_into(&mut inv);
    let cond = norm1(m) * norm1(&inv);
    if cond.is_finite() && cond <= SHIFT_CONDITION_LIMIT {
        Ok(inv)
    } else {
        Err(singular)
    }
}

/// Overflow check of a starting point.
fn finite(start: Start) -> Result<Start, RiccatiError> {
    let (a0, g0, h0) = &start;
    if a0
        .iter()
        .chain(g0.iter())
        .chain(h0.iter())
        .all(|v| v.is_finite())
    {
        Ok(start)
    } else {
        Err(RiccatiError::Singular {
            matrix: RiccatiMatrix::A,
            stage: "shifted starting point of the doubling (overflow)",
        })
    }
}

/// The Cayley transform of the CARE with shift `gamma` (1/s).
pub(crate) fn cayley(problem: &Problem, gamma: f64) -> Result<Start, RiccatiError> {
    let n = problem.n;
    let two_gamma = 2.0 * gamma;
    let mut lu = Lu::new(n);
    let mut a_gamma = problem.a.clone();
    for i in 0..n {
        a_gamma[(i, i)] -= gamma;
    }
    let a_gamma_inv = checked_inverse(&mut lu, &a_gamma, "Cayley transform A - gamma I")?;
    let mut a_gamma_inv_t = DMatrix::<f64>::zeros(n, n);
    transpose_to(&a_gamma_inv, &mut a_gamma_inv_t);
    // W = A_γ + G (A_γ⁻ᵀ Q); Q A_γ⁻¹ = (A_γ⁻ᵀ Q)ᵀ.
    let mut at_q = DMatrix::<f64>::zeros(n, n);
    gemm(&mut at_q, 1.0, &a_gamma_inv_t, &problem.q, 0.0);
    let mut q_a_inv = DMatrix::<f64>::zeros(n, n);
    transpose_to(&at_q, &mut q_a_inv);
    let mut w = a_gamma;
    gemm(&mut w, 1.0, &problem.g, &at_q, 1.0);
    let w_inv = checked_inverse(&mut lu, &w, "Cayley transform W = A_gamma + G A_gamma^-T Q")?;
    let mut w_inv_t = DMatrix::<f64>::zeros(n, n);
    transpose_to(&w_inv, &mut w_inv_t);
    // G₀ = 2γ A_γ⁻¹ (G W⁻ᵀ), H₀ = 2γ W⁻ᵀ (Q A_γ⁻¹), both symmetric.
    let mut tmp = DMatrix::<f64>::zeros(n, n);
    gemm(&mut tmp, 1.0, &problem.g, &w_inv_t, 0.0);
    let mut g0 = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut g0, two_gamma, &a_gamma_inv, &tmp, 0.0);
    let mut h0 = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut h0, two_gamma, &w_inv_t, &q_a_inv, 0.0);
    // A₀ = I + 2γ W⁻¹.
    let mut a0 = w_inv * two_gamma;
    for i in 0..n {
        a0[(i, i)] += 1.0;
    }
    finite((a0, g0, h0))
}

/// The Möbius transform of the DARE with shift `zeta` (`0 < |ζ| < 1`).
///
/// Uses `A₀ = −I/ζ + ((1 − ζ²)/ζ) W⁻¹`, the Woodbury form of the `A₀` of the
/// module documentation (it loses about `log₁₀(1/|ζ|)` digits, which the
/// Newton refinement restores; the solver uses it for `|ζ| ≥ 0.1` only).
pub(crate) fn mobius(problem: &Problem, zeta: f64) -> Result<Start, RiccatiError> {
    let n = problem.n;
    let c = 1.0 - zeta * zeta;
    let mut lu = Lu::new(n);
    // A_ζ = I − ζA.
    let mut a_zeta = &problem.a * -zeta;
    for i in 0..n {
        a_zeta[(i, i)] += 1.0;
    }
    let a_zeta_inv = checked_inverse(&mut lu, &a_zeta, "Moebius transform I - zeta A")?;
    let mut a_zeta_inv_t = DMatrix::<f64>::zeros(n, n);
    transpose_to(&a_zeta_inv, &mut a_zeta_inv_t);
    // W = A_ζ + ζ² G (A_ζ⁻ᵀ Q); Q A_ζ⁻¹ = (A_ζ⁻ᵀ Q)ᵀ.
    let mut at_q = DMatrix::<f64>::zeros(n, n);
    gemm(&mut at_q, 1.0, &a_zeta_inv_t, &problem.q, 0.0);
    let mut q_a_inv = DMatrix::<f64>::zeros(n, n);
    transpose_to(&at_q, &mut q_a_inv);
    let mut w = a_zeta;
    gemm(&mut w, zeta * zeta, &problem.g, &at_q, 1.0);
    let w_inv = checked_inverse(
        &mut lu,
        &w,
        "Moebius transform W = A_zeta + zeta^2 G A_zeta^-T Q",
    )?;
    let mut w_inv_t = DMatrix::<f64>::zeros(n, n);
    transpose_to(&w_inv, &mut w_inv_t);
    // G₀ = (1 − ζ²) A_ζ⁻¹ (G W⁻ᵀ), H₀ = (1 − ζ²) W⁻ᵀ (Q A_ζ⁻¹).
    let mut tmp = DMatrix::<f64>::zeros(n, n);
    gemm(&mut tmp, 1.0, &problem.g, &w_inv_t, 0.0);
    let mut g0 = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut g0, c, &a_zeta_inv, &tmp, 0.0);
    let mut h0 = DMatrix::<f64>::zeros(n, n);
    gemm_symmetric(&mut h0, c, &w_inv_t, &q_a_inv, 0.0);
    // A₀ = −I/ζ + ((1 − ζ²)/ζ) W⁻¹.
    let mut a0 = w_inv * (c / zeta);
    for i in 0..n {
        a0[(i, i)] -= 1.0 / zeta;
    }
    finite((a0, g0, h0))
}

#[cfg(test)]
mod tests {
    use super::super::validate::validate;
    use super::*;

    #[test]
    fn mobius_start_satisfies_the_transformed_equation() {
        // The stabilizing X of the DARE also solves X = H₀ + A₀ᵀ X (I + G₀ X)⁻¹ A₀.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.01, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 0.01]);
        let p = validate(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1)).unwrap();
        let x = super::super::solve_dare(&a, &b, &p.q, &p.r).unwrap().p;
        for zeta in [-0.5, 0.3, 0.9, 0.99] {
            let (a0, g0, h0) = mobius(&p, zeta).unwrap();
            let ident = DMatrix::<f64>::identity(2, 2);
            let rhs = &h0 + a0.transpose() * &x * (ident + &g0 * &x).try_inverse().unwrap() * &a0;
            assert!(
                (&rhs - &x).norm() < 1e-9 * x.norm(),
                "zeta {zeta}: {}",
                (&rhs - &x).norm()
            );
            assert!((&g0 - g0.transpose()).norm() < 1e-12 * g0.norm());
            assert!(g0.symmetric_eigenvalues().min() > -1e-12 * g0.norm());
            assert!(h0.symmetric_eigenvalues().min() > -1e-12 * h0.norm());
        }
    }

    #[test]
    fn shifts_on_an_eigenvalue_are_refused() {
        // Closed-loop poles 4/3 and 3: geometric mean 2, an eigenvalue of A.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 2.0]);
        let q = DMatrix::from_row_slice(2, 2, &[16.0 / 9.0, 0.0, 0.0, 5.0]);
        let p = validate(&a, &DMatrix::identity(2, 2), &q, &DMatrix::identity(2, 2)).unwrap();
        let gamma = care_shift(&p).unwrap();
        assert!((gamma - 2.0).abs() < 1e-14);
        assert!(matches!(
            cayley(&p, gamma),
            Err(RiccatiError::Singular { .. })
        ));
        assert!(cayley(&p, care_safe_shift(&p)).is_ok());
        // DARE: I − ζA is singular for ζ = 1/2 when A has the eigenvalue 2.
        assert!(matches!(
            mobius(&p, 0.5),
            Err(RiccatiError::Singular { .. })
        ));
    }

    #[test]
    fn shifts_are_the_geometric_mean_of_the_closed_loop_poles() {
        // Scalar CARE a = 0, b = q = r = 1: closed-loop pole −1, so γ = 1.
        let one = DMatrix::from_element(1, 1, 1.0);
        let p = validate(&DMatrix::zeros(1, 1), &one, &one, &one).unwrap();
        assert!((care_shift(&p).unwrap() - 1.0).abs() < 1e-14);
        // Scalar DARE a = 1, b = q = r = 1: p² − p − 1 = 0, closed-loop pole
        // μ = 1/(1 + p); the Möbius shift maps it to 0.
        let p_dare = validate(&one, &one, &one, &one).unwrap();
        let x = (1.0 + 5f64.sqrt()) / 2.0;
        let mu = 1.0 / (1.0 + x);
        assert!((dare_shift(&p_dare).unwrap() - mu).abs() < 1e-14);
    }
}
