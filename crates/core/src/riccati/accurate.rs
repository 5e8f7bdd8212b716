//! The CARE residual in doubled precision.
//!
//! Newton's method converges to the solution of the equation whose residual
//! it is given. Evaluated in float64, `Aᵀ P + P A − P G P + Q` carries a
//! round-off of order `ε (2‖A‖‖P‖ + ‖P‖²‖G‖ + ‖Q‖)` whatever `P` is, and the
//! Newton step turns it into an error `ε · (that) / sep` of `P`, `sep` the
//! separation of the closed loop (twice its eigenvalue nearest the imaginary
//! axis, for a normal closed loop). On ill-conditioned problems (CAREX
//! Ex. 2.4: `sep ≈ 3·10⁻⁶`, `‖Q‖ = 10⁻¹²`) that is where the float64
//! iteration stalls, however many steps it takes. With the residual computed
//! as if in twice the working precision, the step sees the true residual of
//! the float64 `P`, and the iteration converges to the rounded solution
//! instead (iterative refinement with an extended-precision residual:
//! Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., 2002,
//! ch. 12; the compensated dot product is Ogita, Rump & Oishi, "Accurate sum
//! and dot product", *SIAM J. Sci. Comput.* 26(6), 2005, algorithm Dot2).
//!
//! `P G P` is evaluated as `Wᵀ Z` with `W = Bᵀ P` (doubled precision) and
//! `Z = R⁻¹ W` by one step of iterative refinement of the Cholesky solve
//! (residual in doubled precision), so that `G = B R⁻¹ Bᵀ` is never rounded.

use super::validate::Problem;
use nalgebra::DMatrix;

/// `(s, e)` with `s = fl(a + b)` and `s + e = a + b` exactly (Knuth).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `(p, e)` with `p = fl(a b)` and `p + e = a b` exactly (by the fused
/// multiply-add).
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// A compensated accumulator: `sum + comp` carries the running sum to about
/// twice the working precision.
#[derive(Clone, Copy, Default)]
struct Acc {
    sum: f64,
    comp: f64,
}

impl Acc {
    #[inline]
    fn add(&mut self, x: f64) {
        let (s, e) = two_sum(self.sum, x);
        self.sum = s;
        self.comp += e;
    }

    #[inline]
    fn add_prod(&mut self, a: f64, b: f64) {
        let (p, e) = two_prod(a, b);
        let (s, t) = two_sum(self.sum, p);
        self.sum = s;
        self.comp += t + e;
    }

    /// The sum as an unevaluated pair `(hi, lo)`, `hi = fl(hi + lo)`.
    #[inline]
    fn pair(self) -> (f64, f64) {
        two_sum(self.sum, self.comp)
    }

    #[inline]
    fn value(self) -> f64 {
        self.sum + self.comp
    }
}

/// A matrix held as the unevaluated sum `hi + lo` of two float64 matrices.
struct Pair {
    hi: DMatrix<f64>,
    lo: DMatrix<f64>,
}

/// `xᵀ y` (`x` k×r, `y` k×c) in doubled precision.
fn tr_mul_pair(x: &DMatrix<f64>, y: &DMatrix<f64>) -> Pair {
    let (r, c) = (x.ncols(), y.ncols());
    let mut hi = DMatrix::zeros(r, c);
    let mut lo = DMatrix::zeros(r, c);
    for j in 0..c {
        let yj = y.column(j);
        for i in 0..r {
            let mut acc = Acc::default();
            for (&a, &b) in x.column(i).iter().zip(yj.iter()) {
                acc.add_prod(a, b);
            }
            let (h, l) = acc.pair();
            hi[(i, j)] = h;
            lo[(i, j)] = l;
        }
    }
    Pair { hi, lo }
}

/// `R⁻¹ W` for the pair `W`, with one refinement step of the Cholesky solve
/// whose residual `W − R Z₀` is computed in doubled precision.
fn r_solve_pair(problem: &Problem, w: &Pair) -> Pair {
    let z0 = problem.r_chol.solve(&w.hi);
    let (m, n) = z0.shape();
    let mut e = DMatrix::<f64>::zeros(m, n);
    for j in 0..n {
        for i in 0..m {
            let mut acc = Acc::default();
            acc.add(w.hi[(i, j)]);
            acc.add(w.lo[(i, j)]);
            for k in 0..m {
                acc.add_prod(-problem.r[(i, k)], z0[(k, j)]);
            }
            e[(i, j)] = acc.value();
        }
    }
    let z1 = problem.r_chol.solve(&e);
    Pair { hi: z0, lo: z1 }
}

/// `Res(P) = Aᵀ P + P A − P G P + Q`, symmetric, each entry computed as if
/// in twice the working precision and then rounded.
pub(crate) fn care_residual(problem: &Problem, p: &DMatrix<f64>) -> DMatrix<f64> {
    let n = problem.n;
    let at_p = tr_mul_pair(&problem.a, p);
    let w = tr_mul_pair(&problem.b, p);
    let z = r_solve_pair(problem, &w);
    let m = w.hi.nrows();
    let mut residual = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..=j {
            let mut acc = Acc::default();
            acc.add(at_p.hi[(i, j)]);
            acc.add(at_p.hi[(j, i)]);
            acc.add(problem.q[(i, j)]);
            acc.add(at_p.lo[(i, j)]);
            acc.add(at_p.lo[(j, i)]);
            // −(P G P)_ij = −Σ_k W_ki Z_kj, the products of the low parts
            // (of relative order ε²) left out.
            for k in 0..m {
                let (wh, wl) = (w.hi[(k, i)], w.lo[(k, i)]);
                let (zh, zl) = (z.hi[(k, j)], z.lo[(k, j)]);
                acc.add_prod(-wh, zh);
                acc.add(-(wh * zl + wl * zh));
            }
            let v = acc.value();
            residual[(i, j)] = v;
            residual[(j, i)] = v;
        }
    }
    residual
}

#[cfg(test)]
mod tests {
    use super::super::validate::validate;
    use super::*;

    #[test]
    fn compensated_sums_recover_what_float64_loses() {
        let mut acc = Acc::default();
        acc.add(1.0);
        acc.add(1e-17);
        acc.add(-1.0);
        assert_eq!(acc.value(), 1e-17);
        let mut acc = Acc::default();
        let third = 1.0 / 3.0;
        acc.add_prod(3.0, third);
        acc.add(-1.0);
        // 3 · fl(1/3) − 1 exactly: fl(1/3) = 1/3 − 1/(3·2⁵⁴).
        assert_eq!(acc.value(), -(2f64.powi(-54)));
    }

    #[test]
    fn residual_keeps_what_float64_rounds_away() {
        // a = 0, b = r = 1, q = 1 + 2⁻²⁹, p = 1 + 2⁻³⁰: q − p² = −2⁻⁶⁰
        // exactly, which float64 rounds to 0 (p² = 1 + 2⁻²⁹ + 2⁻⁶⁰).
        let one = DMatrix::from_element(1, 1, 1.0);
        let q = DMatrix::from_element(1, 1, 1.0 + 2f64.powi(-29));
        let problem = validate(&DMatrix::zeros(1, 1), &one, &q, &one).unwrap();
        let p = DMatrix::from_element(1, 1, 1.0 + 2f64.powi(-30));
        assert_eq!(q[(0, 0)] - p[(0, 0)] * p[(0, 0)], 0.0);
        assert_eq!(care_residual(&problem, &p)[(0, 0)], -(2f64.powi(-60)));
        // With R = 3 the solve for R⁻¹ Bᵀ P is refined: q − p²/3 for
        // q = fl(p²/3) is the rounding error of that quotient.
        let three = DMatrix::from_element(1, 1, 3.0);
        let pp = p[(0, 0)] * p[(0, 0)];
        let q = DMatrix::from_element(1, 1, (1.0 + 2f64.powi(-29)) / 3.0);
        let problem = validate(&DMatrix::zeros(1, 1), &one, &q, &three).unwrap();
        let res = care_residual(&problem, &p)[(0, 0)];
        // −2⁻⁶⁰/3 + (fl((1 + 2⁻²⁹)/3) − (1 + 2⁻²⁹)/3), to about 2⁻¹⁰⁰.
        let (quot, _) = (q[(0, 0)], pp);
        let mut acc = Acc::default();
        acc.add_prod(quot, 3.0);
        acc.add(-(1.0 + 2f64.powi(-29)));
        let expected = acc.value() / 3.0 - 2f64.powi(-60) / 3.0;
        assert!(
            (res - expected).abs() <= 2f64.powi(-100),
            "{res:e} vs {expected:e}"
        );
    }
}
