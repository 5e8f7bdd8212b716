//! Control laws that run in the 200 Hz loop, and the allocation of the
//! virtual torques (τx, τy, τz) to the three wheels.
//!
//! Every law maps the estimated state and the reference to virtual torques;
//! [`allocate`] turns them into wheel torques within the motors' limit.

pub mod allocate;
pub mod lqr;
pub mod qp_allocate;
pub mod siso;

pub use allocate::{Allocation, AllocationMethod};
pub use lqr::{LqrFeedforward, LqrLaw};
pub use siso::{SisoLaw, SisoLawError};

use nalgebra::{SVector, Vector3};

/// The controller's view of the robot: the ten states of the 3D model
/// (x_S, y_S, ψx, ψy, ψz and their rates; m, rad, m/s, rad/s).
pub type StateVector = SVector<f64, 10>;

/// What the loop asks of the robot at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// The reference state (positions, angles and their rates).
    pub state: StateVector,
    /// The reference acceleration of the ball \[m/s²\] (x, y), for feedforward.
    pub accel_m_s2: [f64; 2],
}

/// A control law: estimated state and reference in, virtual torques
/// (τx, τy, τz) \[N m\] out. `update` must not allocate.
pub trait ControlLaw {
    /// One tick.
    fn update(&mut self, estimate: &StateVector, reference: &Reference) -> Vector3<f64>;
    /// Forgets any internal state (for dynamic laws).
    fn reset(&mut self);
}
