//! The LQR law τ̃ = −M⁻¹K (x − x_ref) (Sec. 4.3.1, 4.3.3).

use super::{ControlLaw, Reference, StateVector};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// A static state feedback in virtual torques, with an optional
/// feedforward of the reference acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrLaw {
    /// Gain of the virtual torques (rows τx, τy, τz): M⁻¹ K.
    pub k_virtual: SMatrix<f64, 3, 10>,
    /// The feedforward, if any.
    pub feedforward: Option<LqrFeedforward>,
}

/// Reference feedforward for the LQR (beyond the thesis): to accelerate the
/// ball at a constant a the body must lean by ψ* = a/k, k the low-frequency
/// gain of ψ → x_S, and hold the torque τ* = −(a_ψ/b) ψ* that keeps that
/// lean (ψ̈ = a_ψ ψ + b τ = 0). The law then regulates about (ψ*, τ*)
/// instead of about upright, so it does not first have to build up a
/// tracking error to lean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrFeedforward {
    /// ψy* per unit ẍ_S reference and ψx* per unit ÿ_S reference \[rad per m/s²\].
    pub tilt_per_accel_rad_s2_m: [f64; 2],
    /// τy* per unit ψy* and τx* per unit ψx* \[N m/rad\].
    pub torque_per_tilt_nm_rad: [f64; 2],
}

impl LqrLaw {
    /// From a wheel-torque gain K (τ_wheels = −K x) and the decoupling
    /// matrix M (τ_wheels = M τ̃). `None` if M is singular.
    pub fn from_wheel_gain(k: &SMatrix<f64, 3, 10>, m: &Matrix3<f64>) -> Option<Self> {
        Some(Self {
            k_virtual: m.try_inverse()? * k,
            feedforward: None,
        })
    }

    /// The same law with a reference feedforward.
    pub fn with_feedforward(mut self, ff: LqrFeedforward) -> Self {
        self.feedforward = Some(ff);
        self
    }
}

impl ControlLaw for LqrLaw {
    fn update(&mut self, estimate: &StateVector, reference: &Reference) -> Vector3<f64> {
        match self.feedforward {
            None => -(self.k_virtual * (estimate - reference.state)),
            Some(ff) => {
                let psi_y = ff.tilt_per_accel_rad_s2_m[0] * reference.accel_m_s2[0];
                let psi_x = ff.tilt_per_accel_rad_s2_m[1] * reference.accel_m_s2[1];
                let mut target = reference.state;
                target[2] += psi_x;
                target[3] += psi_y;
                let hold = Vector3::new(
                    ff.torque_per_tilt_nm_rad[1] * psi_x,
                    ff.torque_per_tilt_nm_rad[0] * psi_y,
                    0.0,
                );
                hold - self.k_virtual * (estimate - target)
            }
        }
    }

    fn reset(&mut self) {}
}
