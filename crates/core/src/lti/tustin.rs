//! Tustin (bilinear) discretization of a continuous transfer function, with
//! optional frequency prewarping.
//!
//! The substitution is
//!
//! ```text
//! s = c (z − 1)/(z + 1),   c = 2/T            (plain Tustin)
//!                          c = ω₀ / tan(ω₀T/2) (prewarped at ω₀)
//! ```
//!
//! It maps the left half plane onto the unit disc (stability is kept), the
//! DC gain exactly (`s = 0 ↔ z = 1`), and the continuous response at
//! `ω' = c·tan(ωT/2)` onto the discrete response at `ω`: with prewarping at
//! `ω₀`, the two responses agree exactly at `ω₀` (the crossover, where the
//! phase matters most) and the frequency axis is compressed elsewhere.
//!
//! The result is a [`DiscreteTransferFunction`] in `z`; its
//! [`DiscreteStateSpace`](super::ss::DiscreteStateSpace) realization is what
//! runs in the loop ([`tustin_state_space`]).

use super::poly::Polynomial;
use super::ss::{DiscreteStateSpace, StateSpaceError};
use super::tf::TransferFunction;
use nalgebra::Complex;
use std::f64::consts::PI;

/// Where, if anywhere, the bilinear map is prewarped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prewarp {
    /// Plain Tustin, `c = 2/T`.
    None,
    /// Exact match at this frequency, Hz (below the Nyquist frequency).
    AtHz(f64),
}

/// Why a transfer function could not be discretized.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TustinError {
    /// The sample time is not finite and positive.
    #[error("sample time {sample_time_s} s must be finite and positive")]
    InvalidSampleTime {
        /// The sample time handed in, s.
        sample_time_s: f64,
    },
    /// The prewarp frequency is not in (0, Nyquist).
    #[error(
        "prewarp frequency {prewarp_hz} Hz must lie in (0, {nyquist_hz}) Hz (the Nyquist frequency)"
    )]
    InvalidPrewarp {
        /// The prewarp frequency handed in, Hz.
        prewarp_hz: f64,
        /// The Nyquist frequency `1/(2T)`, Hz.
        nyquist_hz: f64,
    },
    /// The transfer function is improper: no causal discretization.
    #[error(
        "the transfer function is improper (numerator degree {num_degree} > denominator degree {den_degree})"
    )]
    Improper {
        /// Numerator degree.
        num_degree: usize,
        /// Denominator degree.
        den_degree: usize,
    },
    /// A pole of the continuous transfer function sits at `s = c`, which
    /// the bilinear map sends to `z = ∞`.
    #[error("a pole at s = {c_rad_s} rad/s is mapped to z = infinity")]
    PoleAtMapSingularity {
        /// The map's constant `c`, rad/s.
        c_rad_s: f64,
    },
    /// A coefficient came out non-finite.
    #[error("the discretized transfer function has a non-finite coefficient")]
    NonFinite,
}

/// A discrete transfer function `num(z)/den(z)`, coefficients highest power
/// of `z` first, `den` monic, for the sample time `sample_time_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteTransferFunction {
    num: Polynomial,
    den: Polynomial,
    sample_time_s: f64,
}

impl DiscreteTransferFunction {
    /// The numerator in `z`, highest power first (padded to the order: a
    /// leading zero coefficient is not stored).
    pub fn num(&self) -> &Polynomial {
        &self.num
    }

    /// The monic denominator in `z`, highest power first.
    pub fn den(&self) -> &Polynomial {
        &self.den
    }

    /// The sample time, s.
    pub fn sample_time_s(&self) -> f64 {
        self.sample_time_s
    }

    /// The order (degree of the denominator).
    pub fn order(&self) -> usize {
        self.den.degree()
    }

    /// The coefficients of the numerator padded to `order + 1` entries,
    /// highest power first.
    pub fn num_padded(&self) -> Vec<f64> {
        let n = self.order() + 1;
        let c = self.num.coeffs();
        let mut v = vec![0.0; n.saturating_sub(c.len())];
        v.extend_from_slice(c);
        v
    }

    /// The value at a complex `z`.
    pub fn eval_z(&self, z: Complex<f64>) -> Complex<f64> {
        self.num.eval_complex(z) / self.den.eval_complex(z)
    }

    /// The frequency response at `omega_rad_s` (`z = e^{jωT}`).
    pub fn eval_jw(&self, omega_rad_s: f64) -> Complex<f64> {
        self.eval_z(Complex::from_polar(1.0, omega_rad_s * self.sample_time_s))
    }

    /// The frequency response at `frequency_hz`.
    pub fn eval_hz(&self, frequency_hz: f64) -> Complex<f64> {
        self.eval_jw(2.0 * PI * frequency_hz)
    }

    /// The poles in the `z` plane.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        self.den.roots_refined()
    }

    /// The DC gain `H(1)`.
    pub fn dc_gain(&self) -> f64 {
        self.num.eval(1.0) / self.den.eval(1.0)
    }
}

/// The bilinear map's constant `c`, rad/s.
fn map_constant(sample_time_s: f64, prewarp: Prewarp) -> Result<f64, TustinError> {
    if !(sample_time_s.is_finite() && sample_time_s > 0.0) {
        return Err(TustinError::InvalidSampleTime { sample_time_s });
    }
    match prewarp {
        Prewarp::None => Ok(2.0 / sample_time_s),
        Prewarp::AtHz(f) => {
            let nyquist_hz = 0.5 / sample_time_s;
            if !(f.is_finite() && f > 0.0 && f < nyquist_hz) {
                return Err(TustinError::InvalidPrewarp {
                    prewarp_hz: f,
                    nyquist_hz,
                });
            }
            let w = 2.0 * PI * f;
            Ok(w / (w * sample_time_s / 2.0).tan())
        }
    }
}

/// The Tustin discretization of `tf` for `sample_time_s`, prewarped as
/// `prewarp` says.
pub fn tustin(
    tf: &TransferFunction,
    sample_time_s: f64,
    prewarp: Prewarp,
) -> Result<DiscreteTransferFunction, TustinError> {
    let c = map_constant(sample_time_s, prewarp)?;
    let n = tf.den().degree();
    if tf.num().degree() > n && !tf.num().is_zero() {
        return Err(TustinError::Improper {
            num_degree: tf.num().degree(),
            den_degree: n,
        });
    }
    let zm1 = Polynomial::new(vec![1.0, -1.0]);
    let zp1 = Polynomial::new(vec![1.0, 1.0]);
    // p(s) of degree ≤ n  ↦  (z + 1)^n p(c (z − 1)/(z + 1)).
    let map = |p: &Polynomial| -> Polynomial {
        let mut acc = Polynomial::constant(0.0);
        for k in 0..=n {
            let bk = p.coeff_of_power(k);
            if bk == 0.0 {
                continue;
            }
            let mut term = Polynomial::constant(bk * c.powi(k as i32));
            for _ in 0..k {
                term = term.mul(&zm1);
            }
            for _ in 0..(n - k) {
                term = term.mul(&zp1);
            }
            acc = acc.add(&term);
        }
        acc
    };
    let num = map(tf.num());
    let den = map(tf.den());
    // The z^n coefficient of the denominator is den(c).
    let lead = tf.den().eval(c);
    if den.degree() < n || lead.abs() <= 1e-12 * den.max_abs_coeff() {
        return Err(TustinError::PoleAtMapSingularity { c_rad_s: c });
    }
    let k = 1.0 / den.leading();
    let (num, den) = (num.scale(k), den.scale(k));
    if !num.is_finite() || !den.is_finite() {
        return Err(TustinError::NonFinite);
    }
    Ok(DiscreteTransferFunction {
        num,
        den,
        sample_time_s,
    })
}

/// Why a controller could not be discretized into an order-`N` realization.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscretizationError {
    /// The bilinear map failed.
    #[error(transparent)]
    Tustin(#[from] TustinError),
    /// The realization failed (wrong order).
    #[error(transparent)]
    StateSpace(#[from] StateSpaceError),
}

/// The Tustin discretization of `tf` as an order-`N` state-space
/// realization ready to [`step`](DiscreteStateSpace::step) in the loop.
/// `N` must equal the order of `tf`.
pub fn tustin_state_space<const N: usize>(
    tf: &TransferFunction,
    sample_time_s: f64,
    prewarp: Prewarp,
) -> Result<DiscreteStateSpace<N>, DiscretizationError> {
    let h = tustin(tf, sample_time_s, prewarp)?;
    Ok(DiscreteStateSpace::from_tf(&h)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_lag_by_hand() {
        // 1/(s + 1), T = 0.1: H(z) = (T/(2+T)) (z + 1)/(z − (2−T)/(2+T)).
        let g = TransferFunction::from_coeffs(&[1.0], &[1.0, 1.0]).unwrap();
        let h = tustin(&g, 0.1, Prewarp::None).unwrap();
        let a = (2.0 - 0.1) / (2.0 + 0.1);
        let b = 0.1 / 2.1;
        assert!((h.den().coeffs()[1] + a).abs() < 1e-15);
        assert!((h.num().coeffs()[0] - b).abs() < 1e-15);
        assert!((h.num().coeffs()[1] - b).abs() < 1e-15);
        assert!((h.dc_gain() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn prewarped_response_is_exact_at_the_prewarp_frequency() {
        let g = TransferFunction::from_coeffs(&[3.0, 1.0], &[1.0, 0.4, 25.0]).unwrap();
        let h = tustin(&g, 0.005, Prewarp::AtHz(9.0)).unwrap();
        let e = (h.eval_hz(9.0) - g.eval_hz(9.0)).norm() / g.eval_hz(9.0).norm();
        assert!(e < 1e-12, "{e}");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let g = TransferFunction::from_coeffs(&[1.0], &[1.0, 1.0]).unwrap();
        assert!(matches!(
            tustin(&g, 0.0, Prewarp::None),
            Err(TustinError::InvalidSampleTime { .. })
        ));
        assert!(matches!(
            tustin(&g, 0.005, Prewarp::AtHz(100.0)),
            Err(TustinError::InvalidPrewarp { .. })
        ));
        let improper = TransferFunction::from_coeffs(&[1.0, 0.0], &[1.0]).unwrap();
        assert!(matches!(
            tustin(&improper, 0.005, Prewarp::None),
            Err(TustinError::Improper { .. })
        ));
        // Pole at s = 2/T = 400 rad/s.
        let bad = TransferFunction::from_coeffs(&[1.0], &[1.0, -400.0]).unwrap();
        assert!(matches!(
            tustin(&bad, 0.005, Prewarp::None),
            Err(TustinError::PoleAtMapSingularity { .. })
        ));
        assert!(matches!(
            tustin_state_space::<2>(&g, 0.005, Prewarp::None),
            Err(DiscretizationError::StateSpace(_))
        ));
    }
}
