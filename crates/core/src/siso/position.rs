//! The outer (position) loop of the SISO design (Sec. 4.4.4): the position
//! plant seen by the position controller, the controller built from a
//! low-pass (Eq. 4.30) and a lead (Eq. 4.31), and the feedforward
//! (Eq. 4.33, 4.35).
//!
//! Frequencies in Hz are converted with `ω = 2π f`; every first-order
//! factor is in the thesis's "time-constant" form `s/(2π f) + 1`, unity at
//! DC.

use crate::lti::poly::Polynomial;
use crate::lti::tf::{TfError, TransferFunction};
use std::f64::consts::PI;

/// Why a position-loop element could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PositionError {
    /// A frequency is not finite and positive.
    #[error("{name} = {value_hz} Hz must be finite and positive")]
    InvalidFrequency {
        /// Which frequency.
        name: &'static str,
        /// The value handed in, Hz.
        value_hz: f64,
    },
    /// A gain or damping ratio is not finite (or not positive where it must be).
    #[error("{name} = {value} is invalid: {rule}")]
    InvalidParameter {
        /// Which parameter.
        name: &'static str,
        /// The value handed in.
        value: f64,
        /// What it must satisfy.
        rule: &'static str,
    },
    /// The loop algebra failed.
    #[error(transparent)]
    Tf(#[from] TfError),
}

fn check_hz(name: &'static str, value_hz: f64) -> Result<f64, PositionError> {
    if value_hz.is_finite() && value_hz > 0.0 {
        Ok(value_hz)
    } else {
        Err(PositionError::InvalidFrequency { name, value_hz })
    }
}

/// `(s/(2π f) + 1)` as a polynomial.
fn time_constant_factor(f_hz: f64) -> Polynomial {
    Polynomial::new(vec![1.0 / (2.0 * PI * f_hz), 1.0])
}

/// The first-order low-pass `1/(s/(2π f_lp) + 1)` of Eq. 4.30.
pub fn first_order_lowpass(corner_hz: f64) -> Result<TransferFunction, PositionError> {
    let f = check_hz("low-pass corner", corner_hz)?;
    Ok(TransferFunction::try_new(
        Polynomial::constant(1.0),
        time_constant_factor(f),
    )?)
}

/// The lead (or lag) `(s/(2π f_z) + 1)/(s/(2π f_p) + 1)` of Eq. 4.31: a
/// lead when `pole_hz > zero_hz`.
pub fn lead_lag(zero_hz: f64, pole_hz: f64) -> Result<TransferFunction, PositionError> {
    let z = check_hz("lead zero", zero_hz)?;
    let p = check_hz("lead pole", pole_hz)?;
    Ok(TransferFunction::try_new(
        time_constant_factor(z),
        time_constant_factor(p),
    )?)
}

/// The second-order low-pass `ω_n²/(s² + 2ζω_n s + ω_n²)` of Eq. 4.33, with
/// `ω_n = 2π natural_hz`.
pub fn second_order_lowpass(
    natural_hz: f64,
    damping: f64,
) -> Result<TransferFunction, PositionError> {
    let f = check_hz("natural frequency", natural_hz)?;
    if !(damping.is_finite() && damping > 0.0) {
        return Err(PositionError::InvalidParameter {
            name: "damping ratio",
            value: damping,
            rule: "must be finite and positive",
        });
    }
    let w = 2.0 * PI * f;
    Ok(TransferFunction::try_new(
        Polynomial::constant(w * w),
        Polynomial::new(vec![1.0, 2.0 * damping * w, w * w]),
    )?)
}

/// The position controller `K = k · K_lp · K_lc` (Eq. 4.30-4.32):
/// `k/(s/(2π f_lp) + 1) · (s/(2π f_z) + 1)/(s/(2π f_p) + 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    /// The static gain `k`, rad/m (body angle reference per metre of error).
    pub gain: f64,
    /// The low-pass corner `f_lp`, Hz (the thesis: at the RHP zero of the
    /// position plant).
    pub lowpass_hz: f64,
    /// The lead's zero `f_z`, Hz.
    pub lead_zero_hz: f64,
    /// The lead's pole `f_p`, Hz.
    pub lead_pole_hz: f64,
}

impl PositionController {
    /// The controller's transfer function.
    pub fn transfer_function(&self) -> Result<TransferFunction, PositionError> {
        if !(self.gain.is_finite() && self.gain != 0.0) {
            return Err(PositionError::InvalidParameter {
                name: "position gain",
                value: self.gain,
                rule: "must be finite and non-zero",
            });
        }
        Ok(first_order_lowpass(self.lowpass_hz)?
            .series(&lead_lag(self.lead_zero_hz, self.lead_pole_hz)?)
            .scale(self.gain))
    }
}

/// The integral action that bbr adds to the thesis's position controller
/// (issue 14): `K_xS (1 + 2π f_i/s)`, so that a constant bias of the tilt
/// estimate (the accelerometer's) does not leave the ball off its
/// reference, and a bound on the tilt reference the integral may hold (its
/// anti-windup: a bias is a fraction of a degree; a larger integral is a
/// wind-up, not a bias).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionIntegral {
    /// The integral's corner `f_i`, Hz (well below the position loop's
    /// 0.24 Hz crossover).
    pub corner_hz: f64,
    /// The most tilt reference the integral may hold \[rad\].
    pub max_tilt_rad: f64,
}

/// The largest [`PositionIntegral::max_tilt_rad`] a design accepts: 5°.
pub const MAX_INTEGRAL_TILT_RAD: f64 = 5.0 * PI / 180.0;

impl PositionIntegral {
    /// bbr's choice: a corner at 0.02 Hz (a twelfth of the crossover: the
    /// phase margin falls from 48.6° to 43.9° and the modulus margin from
    /// 0.558 to 0.548 on the physical plant) holding at most 2°.
    pub fn implementable() -> Self {
        Self {
            corner_hz: 0.02,
            max_tilt_rad: 2.0 * PI / 180.0,
        }
    }

    /// `(s + 2π f_i)/s`, after checking the corner and the bound.
    pub fn transfer_function(&self) -> Result<TransferFunction, PositionError> {
        let f = check_hz("integral corner", self.corner_hz)?;
        if !(self.max_tilt_rad.is_finite()
            && self.max_tilt_rad > 0.0
            && self.max_tilt_rad <= MAX_INTEGRAL_TILT_RAD)
        {
            return Err(PositionError::InvalidParameter {
                name: "integral tilt bound [rad]",
                value: self.max_tilt_rad,
                rule: "must lie in (0, 5 deg]",
            });
        }
        Ok(TransferFunction::try_new(
            Polynomial::new(vec![1.0, 2.0 * PI * f]),
            Polynomial::new(vec![1.0, 0.0]),
        )?)
    }
}

/// The inner closed loop `T = P K/(1 + P K)` (`T_ψy` of Eq. 4.26): from the
/// angle reference to the angle.
pub fn inner_closed_loop(
    plant: &TransferFunction,
    controller: &TransferFunction,
) -> Result<TransferFunction, PositionError> {
    Ok(plant.series(controller).feedback()?)
}

/// The position plant `P_xS = T_ψy · P_ψy→xS` of Eq. 4.26: from the angle
/// reference to the ball position.
pub fn position_plant(
    inner_closed_loop: &TransferFunction,
    angle_to_position: &TransferFunction,
) -> TransferFunction {
    inner_closed_loop.series(angle_to_position)
}

/// The frequency of the smallest right-half-plane zero of `g`, Hz (`None`
/// when `g` has no zero with a positive real part): the limit on the
/// achievable bandwidth, and where the thesis places the low-pass.
pub fn smallest_rhp_zero_hz(g: &TransferFunction) -> Option<f64> {
    g.zeros()
        .into_iter()
        .filter(|z| z.re > 0.0)
        .map(|z| z.norm() / (2.0 * PI))
        .min_by(f64::total_cmp)
}

/// The feedforward of Eq. 4.35: `K_FF = k_ff s² H(s)` from the position
/// reference to the angle reference, `H` the second-order low-pass of
/// Eq. 4.33. In the loop it acts on the reference generator's acceleration
/// (`s² x_ref`): `k_ff H(s) a_ref`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedforward {
    /// `k_ff`, rad per m/s² (the thesis: 0.25 for K2; close to the inverse
    /// of the low-frequency gain of ψ → x, 1/4.029 = 0.248).
    pub gain: f64,
    /// The filter's natural frequency `ω_n/(2π)`, Hz (the thesis: the
    /// closed-loop bandwidth, 0.15 Hz for K2).
    pub natural_hz: f64,
    /// The filter's damping ratio (the thesis: √2/2).
    pub damping: f64,
}

impl Feedforward {
    /// The filter `H(s)` alone (also applied to the position reference,
    /// Fig. 4.26).
    pub fn filter(&self) -> Result<TransferFunction, PositionError> {
        second_order_lowpass(self.natural_hz, self.damping)
    }

    /// `k_ff H(s)`: from the reference acceleration to the angle reference.
    pub fn from_acceleration(&self) -> Result<TransferFunction, PositionError> {
        if !self.gain.is_finite() {
            return Err(PositionError::InvalidParameter {
                name: "feedforward gain",
                value: self.gain,
                rule: "must be finite",
            });
        }
        Ok(self.filter()?.scale(self.gain))
    }

    /// `k_ff s² H(s)` (Eq. 4.35): from the reference position to the angle
    /// reference.
    pub fn from_position(&self) -> Result<TransferFunction, PositionError> {
        Ok(self.from_acceleration()?.series(&TransferFunction::try_new(
            Polynomial::monomial(1.0, 2),
            Polynomial::constant(1.0),
        )?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_are_unity_at_dc() {
        assert_eq!(first_order_lowpass(0.35).unwrap().dc_gain(), Ok(1.0));
        assert!((lead_lag(0.05, 2.0).unwrap().dc_gain().unwrap() - 1.0).abs() < 1e-15);
        assert!((second_order_lowpass(0.15, 0.7).unwrap().dc_gain().unwrap() - 1.0).abs() < 1e-15);
        assert!(first_order_lowpass(0.0).is_err());
        assert!(lead_lag(0.05, f64::NAN).is_err());
        assert!(second_order_lowpass(0.15, 0.0).is_err());
    }

    #[test]
    fn rhp_zero() {
        let g = TransferFunction::from_coeffs(&[-1.0, 0.0, 4.0], &[1.0, 0.0, 0.0]).unwrap();
        let f = smallest_rhp_zero_hz(&g).unwrap();
        assert!((f - 2.0 / (2.0 * PI)).abs() < 1e-12);
        let h = TransferFunction::from_coeffs(&[1.0, 4.0], &[1.0, 0.0, 0.0]).unwrap();
        assert_eq!(smallest_rhp_zero_hz(&h), None);
    }

    #[test]
    fn feedforward_is_gain_times_filter_times_s_squared() {
        let ff = Feedforward {
            gain: 0.25,
            natural_hz: 0.15,
            damping: 0.5f64.sqrt(),
        };
        let k = ff.from_position().unwrap();
        assert_eq!(k.num().degree(), 2);
        let w = 0.7;
        let expect = ff.from_acceleration().unwrap().eval_jw(w) * (-w * w);
        assert!((k.eval_jw(w) - expect).norm() < 1e-14);
        assert!(
            PositionController {
                gain: 0.0,
                lowpass_hz: 0.35,
                lead_zero_hz: 0.05,
                lead_pole_hz: 2.0
            }
            .transfer_function()
            .is_err()
        );
    }
}
