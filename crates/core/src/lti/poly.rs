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
    }
}
