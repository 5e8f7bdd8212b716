//! What the simulator records at every loop tick: the input of the log and
//! the pictures, and of the summary's figures.

use bbr_robot::loop_record::LoopRecord;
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

impl TickRecord {
    /// The tick of a loop record: the truth from the simulated robot when
    /// `use_truth` and the frame carries it (else the estimate stands for
    /// it), the commanded torques after the safety state machine.
    pub fn from_loop(r: &LoopRecord, use_truth: bool) -> Self {
        let estimate: [f64; 10] = r.output.estimate.into();
        let (truth, applied) = match (use_truth, r.frame.truth) {
            (true, Some(t)) => (t.state.into(), t.applied_torque_nm.into()),
            _ => (estimate, r.command_nm.into()),
        };
        let tilt_rad = (truth[2].cos() * truth[3].cos()).clamp(-1.0, 1.0).acos();
        Self {
            t_ns: r.t_ns,
            tick: r.tick,
            truth,
            estimate,
            reference: r.reference.state.into(),
            reference_accel_m_s2: r.reference.accel_m_s2,
            tau_virtual_nm: r.output.tau_virtual_nm.into(),
            tau_command_nm: r.command_nm.into(),
            tau_applied_nm: applied,
            saturated: r.output.saturated,
            gyro_rad_s: r.frame.gyro_latest().into(),
            accel_m_s2: r.frame.accel_m_s2.into(),
            encoder_counts: r.frame.encoder_counts,
            tilt_rad,
        }
    }
}
