//! The lead compensator of the attitude loops (Sec. 4.4.2-4.4.3) and the
//! design rule that sets its gain.
//!
//! ```text
//! K(s) = k · (τ_z s + 1)/(τ_p s + 1),   τ_z = n/(2π ω_B),   τ_p = 1/(2π n ω_B)
//! ```
//!
//! with `ω_B` the bandwidth in Hz (the thesis's footnote 7: the frequency
//! where the open-loop gain is unity). The zero is at `ω_B/n`, the pole at
//! `n ω_B`, so the maximum phase lead, `asin((n² − 1)/(n² + 1))`, is at their
//! geometric mean `ω_B`. This is Eq. 4.18 as it must be: the printed
//! Eq. 4.18 has `n/(2π n ω_B) = 1/(2π ω_B)` in the numerator, which puts the
//! zero at `ω_B` and the maximum lead at `√n ω_B`; the thesis's own numbers
//! (Eq. 4.19, 4.22-4.24: `τ_z = 4/(2π·9) = 0.07074 s`) use the form above.

use crate::lti::poly::Polynomial;
use crate::lti::tf::TransferFunction;
use std::f64::consts::PI;

/// Why a lead compensator could not be formed or designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LeadError {
    /// The bandwidth is not finite and positive.
    #[error("bandwidth {bandwidth_hz} Hz must be finite and positive")]
    InvalidBandwidth {
        /// The bandwidth handed in, Hz.
        bandwidth_hz: f64,
    },
    /// The zero/pole spread `n` is not finite and above 1.
    #[error("the lead ratio n = {n} must be finite and greater than 1")]
    InvalidRatio {
        /// The ratio handed in.
        n: f64,
    },
    /// The gain is not finite and non-zero.
    #[error("the compensator gain {gain} must be finite and non-zero")]
    InvalidGain {
        /// The gain handed in.
        gain: f64,
    },
    /// The plant's frequency response at the bandwidth is zero or not finite,
    /// so no gain gives a unity crossover there.
    #[error("the plant's response at {bandwidth_hz} Hz is zero or not finite")]
    DegeneratePlant {
        /// The bandwidth, Hz.
        bandwidth_hz: f64,
    },
}

/// The sign of a controller gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainSign {
    /// `k > 0`.
    Positive,
    /// `k < 0` (the pitch loop: its plant gain is negative).
    Negative,
}

impl GainSign {
    /// `+1.0` or `−1.0`.
    pub fn factor(self) -> f64 {
        match self {
            GainSign::Positive => 1.0,
            GainSign::Negative => -1.0,
        }
    }
}

/// `k (τ_z s + 1)/(τ_p s + 1)` with its zero at `ω_B/n` and its pole at
/// `n ω_B` (Eq. 4.18 corrected).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeadCompensator {
    gain: f64,
    bandwidth_hz: f64,
    n: f64,
}

impl LeadCompensator {
    /// The compensator with gain `gain`, maximum phase lead at
    /// `bandwidth_hz` and zero/pole spread `n > 1` (zero at
    /// `bandwidth_hz / n`, pole at `n · bandwidth_hz`).
    pub fn new(gain: f64, bandwidth_hz: f64, n: f64) -> Result<Self, LeadError> {
        if !(gain.is_finite() && gain != 0.0) {
            return Err(LeadError::InvalidGain { gain });
        }
        if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0) {
            return Err(LeadError::InvalidBandwidth { bandwidth_hz });
        }
        if !(n.is_finite() && n > 1.0) {
            return Err(LeadError::InvalidRatio { n });
        }
        Ok(Self {
            gain,
            bandwidth_hz,
            n,
        })
    }

    /// The same compensator with another gain.
    pub fn with_gain(&self, gain: f64) -> Result<Self, LeadError> {
        Self::new(gain, self.bandwidth_hz, self.n)
    }

    /// The same compensator with the gain negated (the roll controller is
    /// the pitch controller times −1, Sec. 4.4).
    pub fn negated(&self) -> Self {
        Self {
            gain: -self.gain,
            ..*self
        }
    }

    /// The static gain `k`.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// `ω_B`, Hz: where the phase lead is maximal.
    pub fn bandwidth_hz(&self) -> f64 {
        self.bandwidth_hz
    }

    /// The zero/pole spread `n`.
    pub fn n(&self) -> f64 {
        self.n
    }

    /// `τ_z = n/(2π ω_B)`, s.
    pub fn tau_zero_s(&self) -> f64 {
        self.n / (2.0 * PI * self.bandwidth_hz)
    }

    /// `τ_p = 1/(2π n ω_B)`, s.
    pub fn tau_pole_s(&self) -> f64 {
        1.0 / (2.0 * PI * self.n * self.bandwidth_hz)
    }

    /// The zero's frequency `ω_B/n`, Hz.
    pub fn zero_hz(&self) -> f64 {
        self.bandwidth_hz / self.n
    }

    /// The pole's frequency `n ω_B`, Hz.
    pub fn pole_hz(&self) -> f64 {
        self.bandwidth_hz * self.n
    }

    /// The maximum phase lead `asin((n² − 1)/(n² + 1))`, degrees.
    pub fn max_phase_lead_deg(&self) -> f64 {
        let a = self.n * self.n;
        ((a - 1.0) / (a + 1.0)).asin().to_degrees()
    }

    /// Where the maximum phase lead occurs, `1/(2π √(τ_z τ_p))`, Hz (equal
    /// to `ω_B` by construction).
    pub fn max_phase_frequency_hz(&self) -> f64 {
        1.0 / (2.0 * PI * (self.tau_zero_s() * self.tau_pole_s()).sqrt())
    }

    /// `k (τ_z s + 1)/(τ_p s + 1)`.
    pub fn transfer_function(&self) -> TransferFunction {
        let num = Polynomial::new(vec![self.gain * self.tau_zero_s(), self.gain]);
        let den = Polynomial::new(vec![self.tau_pole_s(), 1.0]);
        // τ_p > 0, so the denominator is never zero.
        TransferFunction::new(num, den).unwrap_or_else(|| TransferFunction::gain(self.gain))
    }
}

/// Designs the lead compensator for `plant` with its maximum phase lead at
/// `bandwidth_hz` and spread `n`, and the gain of sign `sign` whose
/// magnitude makes the open loop cross over exactly there:
/// `|P(j2π ω_B) K(j2π ω_B)| = 1` (the thesis tuned this gain by hand, to
/// −226 for the pitch plant; the exact value is −226.39).
pub fn design_lead(
    plant: &TransferFunction,
    bandwidth_hz: f64,
    n: f64,
    sign: GainSign,
) -> Result<LeadCompensator, LeadError> {
    let unit = LeadCompensator::new(1.0, bandwidth_hz, n)?;
    let l = plant
        .series(&unit.transfer_function())
        .eval_hz(bandwidth_hz)
        .norm();
    if !(l.is_finite() && l > 0.0) {
        return Err(LeadError::DegeneratePlant { bandwidth_hz });
    }
    unit.with_gain(sign.factor() / l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_constants_and_phase() {
        let k = LeadCompensator::new(1.0, 9.0, 4.0).unwrap();
        assert!((k.tau_zero_s() - 4.0 / (2.0 * PI * 9.0)).abs() < 1e-15);
        assert!((k.tau_pole_s() - 1.0 / (2.0 * PI * 36.0)).abs() < 1e-15);
        assert!((k.zero_hz() - 2.25).abs() < 1e-12 && (k.pole_hz() - 36.0).abs() < 1e-12);
        assert!((k.max_phase_frequency_hz() - 9.0).abs() < 1e-12);
        // n = 4: asin(15/17) = 61.93°.
        assert!((k.max_phase_lead_deg() - (15.0f64 / 17.0).asin().to_degrees()).abs() < 1e-12);
        let tf = k.transfer_function();
        let phase = tf.eval_hz(9.0).arg().to_degrees();
        assert!((phase - k.max_phase_lead_deg()).abs() < 1e-10);
        assert_eq!(k.negated().gain(), -1.0);
    }

    #[test]
    fn invalid_parameters_are_refused() {
        assert!(matches!(
            LeadCompensator::new(0.0, 9.0, 4.0),
            Err(LeadError::InvalidGain { .. })
        ));
        assert!(matches!(
            LeadCompensator::new(1.0, -9.0, 4.0),
            Err(LeadError::InvalidBandwidth { .. })
        ));
        assert!(matches!(
            LeadCompensator::new(1.0, 9.0, 1.0),
            Err(LeadError::InvalidRatio { .. })
        ));
        let zero = TransferFunction::gain(0.0);
        assert!(matches!(
            design_lead(&zero, 9.0, 4.0, GainSign::Positive),
            Err(LeadError::DegeneratePlant { .. })
        ));
    }

    #[test]
    fn designed_gain_gives_unity_crossover() {
        let plant = TransferFunction::from_coeffs(&[26.5], &[1.0, 0.0, 0.0]).unwrap();
        let k = design_lead(&plant, 9.0, 4.0, GainSign::Positive).unwrap();
        let l = plant.series(&k.transfer_function());
        assert!((l.eval_hz(9.0).norm() - 1.0).abs() < 1e-14);
    }
}
