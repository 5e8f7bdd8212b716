//! Balancing of the CARE: a symplectic diagonal scaling of the Hamiltonian
//! and a scaling of `G` against `Q`, both by powers of 2 (exact).
//!
//! With `D = diag(d)` and `x = D x̃`, the CARE in `(A, G, Q)` becomes the
//! CARE in `(D⁻¹ A D, D⁻¹ G D⁻¹, D Q D)` with solution `D X D`: a similarity
//! of the Hamiltonian `ℋ = [[A, −G], [−Q, −Aᵀ]]` by `diag(D, D⁻¹)`, which
//! keeps it Hamiltonian. `d` is taken, as in scipy's
//! `solve_continuous_are(balanced=True)` (after Benner, "Symplectic balancing
//! of Hamiltonian matrices", *SIAM J. Sci. Comput.* 22(5), 2001), from the
//! Parlett–Reinsch balancing `t` of `|ℋ|` with its diagonal removed
//! (Parlett & Reinsch, *Numer. Math.* 13, 1969: row and column 1-norms made
//! comparable by powers of 2), as the nearest symplectic scaling:
//! `d_i = 2^round((log₂ t_i − log₂ t_{n+i})/2)`.
//!
//! Then `G` and `Q` are scaled against each other: the CARE in
//! `(A, σG, Q/σ)` has the solution `X/σ`; `σ = 2^round(log₂ √(‖Q‖_F/‖G‖_F))`
//! makes the two of the same size (CAREX Ex. 2.6 has `‖G‖ = 10⁻⁷`,
//! `‖Q‖ ≈ 10⁷`, and the doubling from the unscaled data stalls at a
//! relative residual of 10⁻²).
//!
//! In terms of the data: `B̃ = D⁻¹ B`, `R̃ = R/σ`, `Q̃ = D Q D/σ`, and
//! `X = σ D⁻¹ X̃ D⁻¹`.

use super::error::RiccatiError;
use super::validate::{Problem, validate};
use nalgebra::DMatrix;

/// Sweeps of the Parlett–Reinsch iteration at most (each moves every
/// scaling by a factor 2 at least, or ends it).
const MAX_BALANCING_SWEEPS: usize = 64;

/// The scaling of a CARE: `d` (state coordinates) and `σ` (G against Q),
/// all powers of 2.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scaling {
    /// `d_i` of `x = D x̃`.
    pub d: Vec<f64>,
    /// `σ` of `G̃ = σ D⁻¹ G D⁻¹`.
    pub sigma: f64,
}

/// `2^round(log₂ v)` for a positive finite `v`, else 1.
fn power_of_two(v: f64) -> f64 {
    if v.is_finite() && v > 0.0 {
        2f64.powi(v.log2().round().clamp(-1000.0, 1000.0) as i32)
    } else {
        1.0
    }
}

/// The Parlett–Reinsch scaling `t` (powers of 2) of the square nonnegative
/// `m` with its diagonal ignored: `diag(t)⁻¹ m diag(t)` has comparable row
/// and column 1-norms.
fn parlett_reinsch(m: &DMatrix<f64>) -> Vec<f64> {
    let size = m.nrows();
    let mut t = vec![1.0; size];
    for _ in 0..MAX_BALANCING_SWEEPS {
        let mut converged = true;
        for i in 0..size {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in (0..size).filter(|&j| j != i) {
                c += m[(j, i)] * t[i] / t[j];
                r += m[(i, j)] * t[j] / t[i];
            }
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut cf = c;
            while cf < r / 2.0 {
                f *= 2.0;
                cf *= 4.0;
            }
            while cf >= 2.0 * r {
                f /= 2.0;
                cf /= 4.0;
            }
            // c f + r/f is the new sum; apply only if it shrinks.
            if (cf + r) / f < 0.95 * s {
                t[i] *= f;
                converged = false;
            }
        }
        if converged {
            break;
        }
    }
    t
}

impl Scaling {
    /// The balancing of `problem`, or `None` when it is the identity.
    pub(crate) fn of(problem: &Problem) -> Option<Self> {
        let n = problem.n;
        let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
        for j in 0..n {
            for i in 0..n {
                if i != j {
                    m[(i, j)] = problem.a[(i, j)].abs();
                    m[(n + j, n + i)] = problem.a[(i, j)].abs();
                }
                m[(i, n + j)] = problem.g[(i, j)].abs();
                m[(n + i, j)] = problem.q[(i, j)].abs();
            }
        }
        let t = parlett_reinsch(&m);
        let d: Vec<f64> = (0..n)
            .map(|i| power_of_two((t[i] / t[n + i]).sqrt()))
            .collect();
        // ‖D⁻¹ G D⁻¹‖_F and ‖D Q D‖_F.
        let mut g2 = 0.0;
        let mut q2 = 0.0;
        for j in 0..n {
            for i in 0..n {
                g2 += (problem.g[(i, j)] / (d[i] * d[j])).powi(2);
                q2 += (problem.q[(i, j)] * d[i] * d[j]).powi(2);
            }
        }
        let sigma = if g2 > 0.0 && q2 > 0.0 {
            power_of_two((q2.sqrt() / g2.sqrt()).sqrt())
        } else {
            1.0
        };
        if sigma == 1.0 && d.iter().all(|&v| v == 1.0) {
            None
        } else {
            Some(Self { d, sigma })
        }
    }

    /// The scaled problem `(D⁻¹ A D, D⁻¹ B, D Q D/σ, R/σ)`, validated (its
    /// checks cannot fail where those of `problem` passed, up to round-off
    /// of the tolerances; the caller falls back to `problem` if they do).
    pub(crate) fn apply(&self, problem: &Problem) -> Result<Problem, RiccatiError> {
        let d = &self.d;
        let n = problem.n;
        let a = DMatrix::from_fn(n, n, |i, j| problem.a[(i, j)] * d[j] / d[i]);
        let b = DMatrix::from_fn(n, problem.b.ncols(), |i, j| problem.b[(i, j)] / d[i]);
        let q = DMatrix::from_fn(n, n, |i, j| problem.q[(i, j)] * d[i] * d[j] / self.sigma);
        let r = &problem.r / self.sigma;
        validate(&a, &b, &q, &r)
    }

    /// `X = σ D⁻¹ X̃ D⁻¹` from the solution `X̃` of the scaled problem.
    pub(crate) fn unscale(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let d = &self.d;
        DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| {
            x[(i, j)] * self.sigma / (d[i] * d[j])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balancing_evens_out_a_badly_scaled_state() {
        // Position in km and velocity in mm/s: A = [[0, 1e-6], [0, 0]],
        // B = [0; 1e3]. The balanced data have entries of comparable size
        // and the scaling is exact (powers of 2).
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1e-6, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1e3]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e6, 1e-6]));
        let r = DMatrix::identity(1, 1);
        let problem = validate(&a, &b, &q, &r).unwrap();
        let s = Scaling::of(&problem).unwrap();
        assert!(s.d.iter().all(|v| v.log2().fract() == 0.0));
        assert_eq!(s.sigma.log2().fract(), 0.0);
        let scaled = s.apply(&problem).unwrap();
        let spread = |m: &DMatrix<f64>| {
            let nz: Vec<f64> = m.iter().filter(|v| **v != 0.0).map(|v| v.abs()).collect();
            nz.iter().copied().fold(0.0, f64::max)
                / nz.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let before = spread(&problem.q).max(spread(&problem.g)) * problem.a.norm();
        let after = spread(&scaled.q).max(spread(&scaled.g)) * scaled.a.norm();
        assert!(after < 1e-3 * before, "{before:e} -> {after:e}");
        // Round trip of a solution.
        let x = DMatrix::from_row_slice(2, 2, &[3.0, 1.0, 1.0, 2.0]);
        let xt = DMatrix::from_fn(2, 2, |i, j| x[(i, j)] * s.d[i] * s.d[j] / s.sigma);
        assert_eq!(s.unscale(&xt), x);
    }

    #[test]
    fn a_balanced_problem_is_left_alone() {
        let one = DMatrix::from_element(1, 1, 1.0);
        let problem = validate(&one, &one, &one, &one).unwrap();
        assert_eq!(Scaling::of(&problem), None);
    }
}
