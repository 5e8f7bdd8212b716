//! What the simulator records at every loop tick: the input of the log and
//! the pictures, and of the summary's figures.

use serde::Serialize;

/// One 200 Hz tick of a run. Angles in radians, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct TickRecord {
    /// Simulated time of the tick \[ns\].
    pub t_ns: u64,
    /// The loop's tick number, from 0.
    pub tick: u64,
    /// The true state `[x_s, y_s, psi_x, psi_y, psi_z, dx_s, dy_s, dpsi_x, dpsi_y, dpsi_z]`.
    pub truth: [f64; 10],
    /// The estimator's state, same order.
    pub estimate: [f64; 10],
    /// The reference state, same order.
    pub reference: [f64; 10],
    /// The reference acceleration of the ball (x, y) \[m/s²\].
    pub reference_accel_m_s2: [f64; 2],
    /// The controller's virtual torques (τx, τy, τz) \[N m\].
    pub tau_virtual_nm: [f64; 3],
    /// The wheel torques commanded after filtering, allocation and saturation \[N m\].
    pub tau_command_nm: [f64; 3],
    /// The wheel torques the motors applied (after delay and current lag) \[N m\].
    pub tau_applied_nm: [f64; 3],
    /// Whether the allocation limited a wheel this tick.
    pub saturated: bool,
    /// The gyro reading used this tick (body frame) \[rad/s\].
    pub gyro_rad_s: [f64; 3],
    /// The accelerometer reading (body frame, specific force) \[m/s²\].
    pub accel_m_s2: [f64; 3],
    /// The wheel encoders' counts.
    pub encoder_counts: [i64; 3],
    /// The tilt of the body from the vertical (truth) \[rad\].
    pub tilt_rad: f64,
}
