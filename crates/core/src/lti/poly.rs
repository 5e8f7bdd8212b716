//! Real polynomials with coefficients stored highest power first, as MATLAB
//! and scipy print them.

use nalgebra::{Complex, DMatrix};

/// A real polynomial `c[0] s^n + c[1] s^(n-1) + ... + c[n]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Polynomial {
    coeffs: Vec<f64>,
}

impl Polynomial {
    /// A polynomial from its coefficients, highest power first. Leading zeros
    /// are dropped; the zero polynomial is stored as `[0.0]`.
    pub fn new(coeffs: impl Into<Vec<f64>>) -> Self {
        let coeffs: Vec<f64> = coeffs.into();
        let first = coeffs.iter().position(|c| *c != 0.0);
        let coeffs = match first {
            Some(i) => coeffs[i..].to_vec(),
            None => vec![0.0],
        };
        Self { coeffs }
    }

    /// The monic polynomial with the given roots; complex roots must come in
    /// conjugate pairs for the result to be real (the imaginary rest is dropped).
    pub fn from_roots(roots: &[Complex<f64>]) -> Self {
        let mut c: Vec<Complex<f64>> = vec![Complex::new(1.0, 0.0)];
        for r in roots {
            let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
            for (i, ci) in c.iter().enumerate() {
                next[i] += *ci;
                next[i + 1] -= *ci * r;
            }
            c = next;
        }
        Self::new(c.into_iter().map(|z| z.re).collect::<Vec<_>>())
    }

    /// Coefficients, highest power first.
    pub fn coeffs(&self) -> &[f64] {
        &self.coeffs
    }

    /// The degree (0 for constants and for the zero polynomial).
    pub fn degree(&self) -> usize {
        self.coeffs.len() - 1
    }

    /// Whether every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.coeffs.iter().all(|c| *c == 0.0)
    }

    /// The leading coefficient.
    pub fn leading(&self) -> f64 {
        self.coeffs[0]
    }

    /// Value at a complex point (Horner's scheme).
    pub fn eval_complex(&self, s: Complex<f64>) -> Complex<f64> {
        self.coeffs
            .iter()
            .fold(Complex::new(0.0, 0.0), |acc, c| acc * s + *c)
    }

    /// Value at a real point.
    pub fn eval(&self, s: f64) -> f64 {
        self.coeffs.iter().fold(0.0, |acc, c| acc * s + c)
    }

    /// The roots, as the eigenvalues of the companion matrix. Exact zero
    /// roots (trailing zero coefficients) are returned exactly.
    pub fn roots(&self) -> Vec<Complex<f64>> {
        let mut c = self.coeffs.as_slice();
        let mut roots = Vec::new();
        while c.len() > 1 && c[c.len() - 1] == 0.0 {
            roots.push(Complex::new(0.0, 0.0));
            c = &c[..c.len() - 1];
        }
        let n = c.len() - 1;
        if n == 0 {
            return roots;
        }
        let mut companion = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            companion[(0, j)] = -c[j + 1] / c[0];
        }
        for i in 1..n {
            companion[(i, i - 1)] = 1.0;
        }
        roots.extend(companion.complex_eigenvalues().iter().copied());
        roots
    }

    /// Product of two polynomials.
    pub fn mul(&self, other: &Polynomial) -> Polynomial {
        let mut out = vec![0.0; self.coeffs.len() + other.coeffs.len() - 1];
        for (i, a) in self.coeffs.iter().enumerate() {
            for (j, b) in other.coeffs.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Polynomial::new(out)
    }

    /// Sum of two polynomials.
    pub fn add(&self, other: &Polynomial) -> Polynomial {
        let n = self.coeffs.len().max(other.coeffs.len());
        let mut out = vec![0.0; n];
        for (k, a) in self.coeffs.iter().rev().enumerate() {
            out[n - 1 - k] += a;
        }
        for (k, b) in other.coeffs.iter().rev().enumerate() {
            out[n - 1 - k] += b;
        }
        Polynomial::new(out)
    }

    /// The polynomial times a constant.
    pub fn scale(&self, k: f64) -> Polynomial {
        Polynomial::new(self.coeffs.iter().map(|c| c * k).collect::<Vec<_>>())
    }

    /// The constant polynomial `k`.
    pub fn constant(k: f64) -> Polynomial {
        Polynomial::new(vec![k])
    }

    /// The monomial `k s^power`.
    pub fn monomial(k: f64, power: usize) -> Polynomial {
        let mut c = vec![0.0; power + 1];
        c[0] = k;
        Polynomial::new(c)
    }

    /// Difference `self - other`.
    pub fn sub(&self, other: &Polynomial) -> Polynomial {
        self.add(&other.scale(-1.0))
    }

    /// The sum `self + other` with cancellation-aware leading coefficients:
    /// a leading coefficient of the sum whose magnitude is below
    /// `rounding_ulps · ε · (|a| + |b|)`, ε the machine epsilon and `a`, `b`
    /// the two summands of that coefficient, is the round-off of an exact
    /// cancellation and is set to zero (and dropped). Only leading
    /// coefficients are treated so: an interior coefficient keeps its
    /// (possibly tiny) value.
    pub fn add_cancelling(&self, other: &Polynomial, rounding_ulps: f64) -> Polynomial {
        let n = self.coeffs.len().max(other.coeffs.len());
        let pad = |c: &[f64]| -> Vec<f64> {
            let mut v = vec![0.0; n - c.len()];
            v.extend_from_slice(c);
            v
        };
        let a = pad(&self.coeffs);
        let b = pad(&other.coeffs);
        let mut out: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + y).collect();
        for i in 0..n {
            let bound = rounding_ulps * f64::EPSILON * (a[i].abs() + b[i].abs());
            if out[i].abs() <= bound {
                out[i] = 0.0;
            } else {
                break;
            }
        }
        Polynomial::new(out)
    }

    /// Drops leading coefficients whose magnitude is at most
    /// `relative_tolerance` times the largest coefficient magnitude. Use only
    /// where such coefficients are known to be round-off (a polynomial with a
    /// genuinely tiny leading coefficient has genuinely large roots).
    pub fn trim_leading(&self, relative_tolerance: f64) -> Polynomial {
        let bound = relative_tolerance * self.max_abs_coeff();
        let first = self.coeffs.iter().position(|c| c.abs() > bound);
        match first {
            Some(i) => Polynomial::new(self.coeffs[i..].to_vec()),
            None => Polynomial::new(vec![0.0]),
        }
    }

    /// The largest coefficient magnitude.
    pub fn max_abs_coeff(&self) -> f64 {
        self.coeffs.iter().fold(0.0, |m, c| m.max(c.abs()))
    }

    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coeffs.iter().all(|c| c.is_finite())
    }

    /// The derivative `d/ds`.
    pub fn derivative(&self) -> Polynomial {
        let n = self.degree();
        if n == 0 {
            return Polynomial::new(vec![0.0]);
        }
        Polynomial::new(
            self.coeffs[..n]
                .iter()
                .enumerate()
                .map(|(i, c)| c * (n - i) as f64)
                .collect::<Vec<_>>(),
        )
    }

    /// The coefficient of `s^power` (0 beyond the degree).
    pub fn coeff_of_power(&self, power: usize) -> f64 {
        let n = self.degree();
        if power > n {
            0.0
        } else {
            self.coeffs[n - power]
        }
    }

    /// The number of roots at the origin (trailing zero coefficients); 0 for
    /// the zero polynomial.
    pub fn origin_multiplicity(&self) -> usize {
        if self.is_zero() {
            return 0;
        }
        self.coeffs.iter().rev().take_while(|c| **c == 0.0).count()
    }

    /// The polynomial divided by `s^k`, dropping the `k` lowest
    /// coefficients (exact when they are zero, see
    /// [`origin_multiplicity`](Self::origin_multiplicity)).
    pub fn deflate_origin(&self, k: usize) -> Polynomial {
        let keep = self.coeffs.len().saturating_sub(k).max(1);
        Polynomial::new(self.coeffs[..keep].to_vec())
    }

    /// The roots, each refined by Newton steps on the polynomial
    /// (accepted only while they reduce `|p(r)|`). Improves simple roots of
    /// polynomials whose coefficients span many orders of magnitude; a
    /// multiple root is left as the eigenvalue solver returned it.
    pub fn roots_refined(&self) -> Vec<Complex<f64>> {
        let dp = self.derivative();
        self.roots()
            .into_iter()
            .map(|mut r| {
                let mut best = self.eval_complex(r).norm();
                for _ in 0..8 {
                    let d = dp.eval_complex(r);
                    if d.norm() == 0.0 {
                        break;
                    }
                    let next = r - self.eval_complex(r) / d;
                    let val = self.eval_complex(next).norm();
                    if val.is_finite() && val < best {
                        r = next;
                        best = val;
                    } else {
                        break;
                    }
                }
                r
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_a_known_polynomial() {
        // (s - 1)(s + 2)(s^2 + 1) = s^4 + s^3 - s^2 + s - 2
        let p = Polynomial::new(vec![1.0, 1.0, -1.0, 1.0, -2.0]);
        let mut re: Vec<f64> = p.roots().iter().map(|r| r.re).collect();
        re.sort_by(f64::total_cmp);
        assert!((re[0] + 2.0).abs() < 1e-12);
        assert!(re[1].abs() < 1e-12 && re[2].abs() < 1e-12);
        assert!((re[3] - 1.0).abs() < 1e-12);
        let back = Polynomial::from_roots(&p.roots());
        for (a, b) in back.coeffs().iter().zip(p.coeffs()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn trailing_zeros_give_exact_zero_roots() {
        let p = Polynomial::new(vec![1.0, 0.0, 0.0]);
        assert_eq!(p.roots(), vec![Complex::new(0.0, 0.0); 2]);
    }

    #[test]
    fn arithmetic() {
        let a = Polynomial::new(vec![1.0, 2.0]);
        let b = Polynomial::new(vec![1.0, -2.0]);
        assert_eq!(a.mul(&b).coeffs(), &[1.0, 0.0, -4.0]);
        assert_eq!(a.add(&b).coeffs(), &[2.0, 0.0]);
        assert_eq!(Polynomial::new(vec![0.0, 0.0, 3.0]).coeffs(), &[3.0]);
        assert_eq!(a.scale(2.0).eval(1.0), 6.0);
        assert_eq!(a.sub(&b).coeffs(), &[4.0]);
        assert_eq!(Polynomial::monomial(2.0, 2).coeffs(), &[2.0, 0.0, 0.0]);
        assert_eq!(Polynomial::constant(3.0).degree(), 0);
    }

    #[test]
    fn derivative_and_powers() {
        let p = Polynomial::new(vec![1.0, 2.0, 3.0, 0.0]);
        assert_eq!(p.derivative().coeffs(), &[3.0, 4.0, 3.0]);
        assert_eq!(Polynomial::constant(5.0).derivative().coeffs(), &[0.0]);
        assert_eq!(p.coeff_of_power(2), 2.0);
        assert_eq!(p.coeff_of_power(7), 0.0);
        assert_eq!(p.origin_multiplicity(), 1);
        assert_eq!(p.deflate_origin(1).coeffs(), &[1.0, 2.0, 3.0]);
    }

    #[test]
    fn cancelling_sum_drops_round_off_leading_terms() {
        let a = Polynomial::new(vec![0.1 + 0.2, 1.0]);
        let b = Polynomial::new(vec![-0.3, 2.0]);
        // 0.1 + 0.2 - 0.3 = 5.55e-17: round-off of an exact cancellation.
        assert_eq!(a.add(&b).degree(), 1);
        assert_eq!(a.add_cancelling(&b, 4.0).coeffs(), &[3.0]);
        // A genuine small leading coefficient is kept.
        let c = Polynomial::new(vec![-0.3 + 1e-9, 2.0]);
        assert_eq!(a.add_cancelling(&c, 4.0).degree(), 1);
        let t = Polynomial::new(vec![1e-20, 1.0, 2.0]).trim_leading(1e-15);
        assert_eq!(t.coeffs(), &[1.0, 2.0]);
    }

    #[test]
    fn refined_roots_are_at_least_as_good() {
        let p = Polynomial::from_roots(&[
            Complex::new(-141.9, 0.0),
            Complex::new(-72.6, 0.0),
            Complex::new(-0.61, 0.32),
            Complex::new(-0.61, -0.32),
            Complex::new(-2.179, 0.0),
        ]);
        for r in p.roots_refined() {
            assert!(p.eval_complex(r).norm() <= 1e-6 * p.max_abs_coeff());
        }
    }
}
