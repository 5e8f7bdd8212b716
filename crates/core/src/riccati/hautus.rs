//! Stabilizability of `(A, B)` and detectability of `(A, C)` by the
//! Popov–Belevitch–Hautus (PBH) rank test.
//!
//! `(A, B)` is stabilizable iff `rank [A − λI, B] = n` for every eigenvalue
//! `λ` of `A` that is not asymptotically stable (`Re λ ≥ 0` in continuous
//! time, `|λ| ≥ 1` in discrete time); `(A, C)` is detectable iff
//! `rank [A − λI; C] = n` for the same eigenvalues (Hautus 1969; Zhou, Doyle &
//! Glover, *Robust and Optimal Control*, 1996, thm. 3.2 and 3.5).
//!
//! Numerically, the rank is decided on the smallest singular value of the
//! Hautus matrix with each block scaled to unit Frobenius norm (which does not
//! change its rank but makes the test invariant to the units of the inputs and
//! of the weights): `σ_min([(A − λI)/‖A‖_F, B/‖B‖_F]) ≤ τ` means rank-deficient,
//! with `τ` = [`HAUTUS_TOLERANCE`]. The eigenvalues tested are those with
//! `Re λ ≥ −τ‖A‖_F` (continuous) or `|λ| ≥ 1 − τ` (discrete), so that marginal
//! modes computed slightly on the stable side are tested too. Eigenvalues
//! closer than `τ‖A‖_F` to one already tested are not tested again (the
//! scaled `σ_min` is 1-Lipschitz in `λ/‖A‖_F`, so this moves it by at most `τ`),
//! nor is the conjugate of a tested one (same singular values).
//!
//! Limitation: the eigenvalues of a defective `A` (Jordan blocks of size k)
//! are computed with errors of order `ε^{1/k}‖A‖`; an uncontrollable mode in a
//! large Jordan block may then pass this test. The solver does not rely on
//! the test alone: a gain that does not stabilize is refused afterwards.

use super::HAUTUS_TOLERANCE;
use super::error::{RiccatiError, RiccatiMatrix};
use nalgebra::{Complex, DMatrix, SVD};

/// Where the eigenvalues live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Domain {
    /// Continuous time: unstable means `Re λ ≥ 0`.
    Continuous,
    /// Discrete time: unstable means `|λ| ≥ 1`.
    Discrete,
}

/// Maximum iterations of one singular value decomposition.
const MAX_SVD_ITERATIONS: usize = 10_000;

/// Whether the block `[A − λI, X]` (`Side::Right`) or `[A − λI; X]`
/// (`Side::Below`) is tested.
#[derive(Clone, Copy)]
enum Side {
    Right,
    Below,
}

/// The eigenvalues that need a Hautus test, deduplicated.
fn eigenvalues_to_test(eigs: &[Complex<f64>], domain: Domain, a_scale: f64) -> Vec<Complex<f64>> {
    let tau = HAUTUS_TOLERANCE;
    let mut out: Vec<Complex<f64>> = Vec::new();
    for &l in eigs {
        let needs_test = match domain {
            Domain::Continuous => l.re >= -tau * a_scale,
            Domain::Discrete => l.norm() >= 1.0 - tau,
        };
        if !needs_test || l.im < 0.0 {
            continue;
        }
        if out.iter().any(|t| (t - l).norm() <= tau * a_scale) {
            continue;
        }
        out.push(l);
    }
    out
}

/// `σ_min(M) > CERTIFIED_SIGMA` is certified when the Cholesky factorization of
/// `M Mᵀ − CERTIFIED_SIGMA² I` succeeds: it is backward stable, with an error
/// of order `n ε ‖M‖²` (`‖M‖ ≤ 2` here), far below `CERTIFIED_SIGMA² = 10⁻¹²`,
/// which is itself far above the tolerance² = 10⁻¹⁶. Only when it fails is
/// the (several times dearer) SVD computed.
const CERTIFIED_SIGMA: f64 = 1e-6;

/// Whether the Cholesky factorization of the symmetric `m` (lower triangle
/// read, overwritten) meets only positive pivots.
fn cholesky_succeeds(m: &mut DMatrix<f64>) -> bool {
    let n = m.nrows();
    for j in 0..n {
        for k in 0..j {
            let f = m[(j, k)];
            for i in j..n {
                m[(i, j)] -= f * m[(i, k)];
            }
        }
        let d = m[(j, j)];
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let s = d.sqrt();
        for i in j..n {
            m[(i, j)] /= s;
        }
    }
    true
}

/// The smallest singular value of `m`, or `None` when it is certified above
/// [`CERTIFIED_SIGMA`]; `Err` if the SVD did not converge.
fn small_sigma(m: DMatrix<f64>) -> Result<Option<f64>, ()> {
    let n = m.nrows();
    let mut gram = &m * m.transpose();
    for i in 0..n {
        gram[(i, i)] -= CERTIFIED_SIGMA * CERTIFIED_SIGMA;
    }
    if cholesky_succeeds(&mut gram) {
        return Ok(None);
    }
    let svd = SVD::try_new_unordered(m, false, false, f64::EPSILON, MAX_SVD_ITERATIONS).ok_or(())?;
    Ok(Some(
        svd.singular_values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
    ))
}

/// The scaled smallest singular value of the Hautus matrix of `(A, X)` at
/// `λ` when it may be small (`Ok(None)`: certified above 10⁻⁶).
///
/// The wide matrix `M = [(A − λI)/‖A‖, X/‖X‖]` (or, for `Side::Below`, the
/// transpose of `[A − λI; X]` scaled likewise, which has the same singular
/// values) is real for real `λ`; for complex `λ = μ + iω` its real embedding
/// `[[Re M, −Im M], [Im M, Re M]]` has the singular values of `M`, each twice.
fn hautus_sigma_min(
    a: &DMatrix<f64>,
    x: &DMatrix<f64>,
    lambda: Complex<f64>,
    side: Side,
    a_scale: f64,
    x_scale: f64,
) -> Result<Option<f64>, ()> {
    let n = a.nrows();
    let k = match side {
        Side::Right => x.ncols(),
        Side::Below => x.nrows(),
    };
    let re = |i: usize, j: usize| -> f64 {
        if j < n {
            let aij = match side {
                Side::Right => a[(i, j)],
                Side::Below => a[(j, i)],
            };
            let d = if i == j { lambda.re } else { 0.0 };
            (aij - d) / a_scale
        } else {
            let xij = match side {
                Side::Right => x[(i, j - n)],
                Side::Below => x[(j - n, i)],
            };
            xij / x_scale
        }
    };
    // The imaginary part of M is −ω I/‖A‖ in its first block.
    let im = |i: usize, j: usize| -> f64 {
        if i == j && j < n {
            -lambda.im / a_scale
        } else {
            0.0
        }
    };
    let w = n + k;
    let m = if lambda.im == 0.0 {
        DMatrix::from_fn(n, w, re)
    } else {
        DMatrix::from_fn(2 * n, 2 * w, |i, j| match (i < n, j < w) {
            (true, true) => re(i, j),
            (true, false) => -im(i, j - w),
            (false, true) => im(i - n, j),
            (false, false) => re(i - n, j - w),
        })
    };
    small_sigma(m)
}

fn nonzero_or_one(v: f64) -> f64 {
    if v > 0.0 { v } else { 1.0 }
}

/// Checks that `(A, B)` is stabilizable; `eigs` are the eigenvalues of `A`.
pub(crate) fn check_stabilizable(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    eigs: &[Complex<f64>],
    domain: Domain,
) -> Result<(), RiccatiError> {
    let a_scale = nonzero_or_one(a.norm());
    let b_scale = nonzero_or_one(b.norm());
    for lambda in eigenvalues_to_test(eigs, domain, a_scale) {
        let s = hautus_sigma_min(a, b, lambda, Side::Right, a_scale, b_scale).map_err(|()| {
            RiccatiError::NoConvergence {
                matrix: RiccatiMatrix::B,
                stage: "singular value decomposition of the Hautus matrix [A - lambda I, B]",
                iterations: MAX_SVD_ITERATIONS,
            }
        })?;
        if let Some(s) = s.filter(|s| *s <= HAUTUS_TOLERANCE) {
            return Err(RiccatiError::NotStabilizable {
                eigenvalue: lambda,
                sigma_min: s,
                tolerance: HAUTUS_TOLERANCE,
            });
        }
    }
    Ok(())
}

/// Checks that `(A, C)` is detectable, where `CᵀC = Q`; `eigs` are the
/// eigenvalues of `A`. `c_relative_sigma_min = σ_min(C)/‖C‖_F` short-cuts the
/// test when `C` alone has full column rank.
pub(crate) fn check_detectable(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    c_relative_sigma_min: f64,
    eigs: &[Complex<f64>],
    domain: Domain,
) -> Result<(), RiccatiError> {
    if c_relative_sigma_min > HAUTUS_TOLERANCE {
        // σ_min([M; C/‖C‖]) ≥ σ_min(C)/‖C‖ for any M.
        return Ok(());
    }
    let a_scale = nonzero_or_one(a.norm());
    let c_scale = nonzero_or_one(c.norm());
    for lambda in eigenvalues_to_test(eigs, domain, a_scale) {
        let s = hautus_sigma_min(a, c, lambda, Side::Below, a_scale, c_scale).map_err(|()| {
            RiccatiError::NoConvergence {
                matrix: RiccatiMatrix::Q,
                stage: "singular value decomposition of the Hautus matrix [A - lambda I; Q^1/2]",
                iterations: MAX_SVD_ITERATIONS,
            }
        })?;
        if let Some(s) = s.filter(|s| *s <= HAUTUS_TOLERANCE) {
            return Err(RiccatiError::NotDetectable {
                eigenvalue: lambda,
                sigma_min: s,
                tolerance: HAUTUS_TOLERANCE,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eigs(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
        a.clone().complex_eigenvalues().iter().copied().collect()
    }

    #[test]
    fn double_integrator_is_stabilizable_and_detectable_from_position() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let e = eigs(&a);
        assert!(check_stabilizable(&a, &b, &e, Domain::Continuous).is_ok());
        assert!(check_detectable(&a, &c, 0.0, &e, Domain::Continuous).is_ok());
        // Velocity alone does not see the position.
        let c = DMatrix::from_row_slice(1, 2, &[0.0, 1.0]);
        assert!(matches!(
            check_detectable(&a, &c, 0.0, &e, Domain::Continuous),
            Err(RiccatiError::NotDetectable { .. })
        ));
    }

    #[test]
    fn uncontrollable_oscillator_is_refused_with_its_complex_eigenvalue() {
        // An undamped oscillator that B does not touch, plus a controlled integrator.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let e = eigs(&a);
        match check_stabilizable(&a, &b, &e, Domain::Continuous) {
            Err(RiccatiError::NotStabilizable { eigenvalue, .. }) => {
                assert!((eigenvalue.im.abs() - 2.0).abs() < 1e-12);
            }
            other => panic!("unexpected {other:?}"),
        }
        // Stable uncontrollable modes are fine.
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let e = eigs(&a);
        assert!(check_stabilizable(&a, &b, &e, Domain::Continuous).is_ok());
        // In discrete time -1 is not stable.
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 0.5]);
        let e = eigs(&a);
        assert!(matches!(
            check_stabilizable(&a, &b, &e, Domain::Discrete),
            Err(RiccatiError::NotStabilizable { .. })
        ));
    }

    #[test]
    fn weak_but_real_control_authority_passes_and_none_fails() {
        // Mode 1 is reached with strength eps: between the tolerance (1e-8) and
        // the Cholesky certificate (1e-6) the SVD decides.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]);
        let e = eigs(&a);
        for (eps, ok) in [(1e-3, true), (1e-7, true), (1e-9, false), (0.0, false)] {
            let b = DMatrix::from_row_slice(2, 1, &[eps, 1.0]);
            let r = check_stabilizable(&a, &b, &e, Domain::Continuous);
            assert_eq!(r.is_ok(), ok, "eps = {eps}: {r:?}");
            if let Err(RiccatiError::NotStabilizable {
                sigma_min,
                eigenvalue,
                ..
            }) = r
            {
                assert!(sigma_min <= eps.max(1e-300) * 1.01 && eigenvalue.re == 1.0);
            }
        }
    }
}
