//! Continuous-time SISO transfer functions `num(s) / den(s)`.

use super::poly::Polynomial;
use nalgebra::Complex;

/// A rational transfer function in the Laplace variable `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    num: Polynomial,
    den: Polynomial,
}

impl TransferFunction {
    /// `num / den`, normalised so that the denominator is monic. Returns
    /// `None` for a zero denominator.
    pub fn new(num: Polynomial, den: Polynomial) -> Option<Self> {
        if den.is_zero() {
            return None;
        }
        let k = 1.0 / den.leading();
        Some(Self {
            num: num.scale(k),
            den: den.scale(k),
        })
    }

    /// The numerator, highest power first.
    pub fn num(&self) -> &Polynomial {
        &self.num
    }

    /// The (monic) denominator, highest power first.
    pub fn den(&self) -> &Polynomial {
        &self.den
    }

    /// The poles (roots of the denominator), in rad/s.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        self.den.roots()
    }

    /// The zeros (roots of the numerator), in rad/s.
    pub fn zeros(&self) -> Vec<Complex<f64>> {
        if self.num.is_zero() {
            return Vec::new();
        }
        self.num.roots()
    }

    /// The frequency response at `omega_rad_s`.
    pub fn eval_jw(&self, omega_rad_s: f64) -> Complex<f64> {
        let s = Complex::new(0.0, omega_rad_s);
        self.num.eval_complex(s) / self.den.eval_complex(s)
    }

    /// The series connection `self * other`.
    pub fn series(&self, other: &TransferFunction) -> TransferFunction {
        TransferFunction {
            num: self.num.mul(&other.num),
            den: self.den.mul(&other.den),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_and_evaluates() {
        let tf = TransferFunction::new(
            Polynomial::new(vec![-7.088]),
            Polynomial::new(vec![2.0, 0.0, -22.98]),
        )
        .unwrap();
        assert_eq!(tf.den().coeffs(), &[1.0, 0.0, -11.49]);
        assert!((tf.num().coeffs()[0] + 3.544).abs() < 1e-12);
        let mut p: Vec<f64> = tf.poles().iter().map(|p| p.re).collect();
        p.sort_by(f64::total_cmp);
        assert!((p[1] - 11.49f64.sqrt()).abs() < 1e-12);
        let g = tf.eval_jw(0.0);
        assert!((g.re - 3.544 / 11.49).abs() < 1e-12 && g.im == 0.0);
        assert!(
            TransferFunction::new(Polynomial::new(vec![1.0]), Polynomial::new(vec![0.0])).is_none()
        );
    }
}
