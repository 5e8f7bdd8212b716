//! The LQR law τ̃ = −M⁻¹K (x − x_ref) (Sec. 4.3.1, 4.3.3).

use super::{ControlLaw, Reference, StateVector};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// A static state feedback in virtual torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrLaw {
    /// Gain of the virtual torques (rows τx, τy, τz): M⁻¹ K.
    pub k_virtual: SMatrix<f64, 3, 10>,
}

impl LqrLaw {
    /// From a wheel-torque gain K (τ_wheels = −K x) and the decoupling
    /// matrix M (τ_wheels = M τ̃). `None` if M is singular.
    pub fn from_wheel_gain(k: &SMatrix<f64, 3, 10>, m: &Matrix3<f64>) -> Option<Self> {
        Some(Self {
            k_virtual: m.try_inverse()? * k,
        })
    }
}

impl ControlLaw for LqrLaw {
    fn update(&mut self, estimate: &StateVector, reference: &Reference) -> Vector3<f64> {
        -(self.k_virtual * (estimate - reference.state))
    }

    fn reset(&mut self) {}
}
