//! One tick of the robot's control loop: estimate, control, filter,
//! allocate, saturate. The same type runs in `bbr sim` (simulated clock) and
//! on the robot; it allocates nothing per tick.

use super::estimator::Estimator;
use super::frame::SensorFrame;
use bbr_core::control::allocate::Allocated;
use bbr_core::control::{Allocation, ControlLaw, LqrLaw, Reference, SisoLaw, StateVector};
use bbr_core::filter::Fir;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The LQR (Sec. 4.3), discrete gains at the loop rate.
    #[default]
    Lqr,
    /// The SISO cascade (Sec. 4.4).
    Siso,
    /// No control: zero torque (the robot falls).
    None,
}

impl ControllerKind {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Lqr => "lqr",
            ControllerKind::Siso => "siso",
            ControllerKind::None => "none",
        }
    }
}

/// The control law in use (built once; the variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
pub enum Law {
    /// State feedback.
    Lqr(LqrLaw),
    /// The SISO cascade.
    Siso(Box<SisoLaw>),
    /// Zero torque.
    None,
}

impl Law {
    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Law::Lqr(_) => ControllerKind::Lqr,
            Law::Siso(_) => ControllerKind::Siso,
            Law::None => ControllerKind::None,
        }
    }

    fn update(&mut self, x: &StateVector, r: &Reference) -> Vector3<f64> {
        match self {
            Law::Lqr(l) => l.update(x, r),
            Law::Siso(l) => l.update(x, r),
            Law::None => Vector3::zeros(),
        }
    }
}

/// The outcome of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// The estimate the controller used (measurement offsets included).
    pub estimate: StateVector,
    /// The controller's virtual torques \[N m\].
    pub tau_virtual_nm: Vector3<f64>,
    /// The wheel torques to command \[N m\].
    pub wheel_nm: Vector3<f64>,
    /// Whether the allocation limited a wheel.
    pub saturated: bool,
    /// Whether a non-finite value was met (the torque is then zero).
    pub non_finite: bool,
}

/// The planar positions and velocities of `v` in the frame turned by `yaw_rad`.
pub fn to_heading_frame(v: &StateVector, yaw_rad: f64) -> StateVector {
    let (s, c) = yaw_rad.sin_cos();
    let mut out = *v;
    for (i, j) in [(0, 1), (5, 6)] {
        out[i] = c * v[i] + s * v[j];
        out[j] = -s * v[i] + c * v[j];
    }
    out
}

/// The control loop.
pub struct ControlLoop {
    estimator: Estimator,
    law: Law,
    torque_filter: Option<Fir<Vector3<f64>, 5>>,
    allocation: Allocation,
    last_tau_virtual_nm: Vector3<f64>,
    /// The wheel torques allocated at the last tick (after the limit) \[N m\].
    last_wheel_nm: Vector3<f64>,
    ticks: u64,
}

impl ControlLoop {
    /// A loop from its parts. `torque_filter` is the FIR of Sec. 5.1.2 on the
    /// virtual torques, or none.
    pub fn new(
        estimator: Estimator,
        law: Law,
        torque_filter: Option<[f64; 5]>,
        allocation: Allocation,
    ) -> Self {
        Self {
            estimator,
            law,
            torque_filter: torque_filter.map(Fir::new),
            allocation,
            last_tau_virtual_nm: Vector3::zeros(),
            last_wheel_nm: Vector3::zeros(),
            ticks: 0,
        }
    }

    /// Ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The controller in use.
    pub fn controller(&self) -> ControllerKind {
        self.law.kind()
    }

    /// Scales the virtual torques of the last tick, which the estimator
    /// takes as its model input at the next, by `factor`: the daemon's
    /// safety state machine passes only this share of them (0 unless
    /// balancing, ramped in), so the estimator learns what reached the
    /// wheels.
    pub fn scale_applied_torque(&mut self, factor: f64) {
        self.last_tau_virtual_nm *= factor;
        self.last_wheel_nm *= factor;
    }

    /// Puts `law` in place of the control law in use and returns the old
    /// one; the estimator and the filters keep their state (the daemon's
    /// switch of controller, and its replay).
    pub fn replace_law(&mut self, law: Law) -> Law {
        std::mem::replace(&mut self.law, law)
    }

    /// One tick. `measurement_offset` is added to the estimate before the
    /// controller sees it (the roll disturbance of Sec. 4.3.4).
    pub fn tick(
        &mut self,
        frame: &SensorFrame,
        reference: &Reference,
        measurement_offset: &StateVector,
    ) -> TickOutput {
        self.ticks += 1;
        let estimate = self.estimator.update_with_wheel_torques(
            frame,
            &self.last_tau_virtual_nm,
            &self.last_wheel_nm,
        ) + measurement_offset;
        // The laws were designed at ψz = 0: the wheels push along the body's
        // heading, so positions, velocities and accelerations are seen in
        // the heading frame (the tilt angles already are).
        let yaw = estimate[4];
        let mut reference_h = *reference;
        reference_h.state = to_heading_frame(&reference.state, yaw);
        let (s, c) = yaw.sin_cos();
        let [ax, ay] = reference.accel_m_s2;
        reference_h.accel_m_s2 = [c * ax + s * ay, -s * ax + c * ay];
        let raw = self
            .law
            .update(&to_heading_frame(&estimate, yaw), &reference_h);
        let tau = match &mut self.torque_filter {
            Some(f) => f.step(raw),
            None => raw,
        };
        let non_finite =
            !(estimate.iter().all(|v| v.is_finite()) && tau.iter().all(|v| v.is_finite()));
        let Allocated {
            wheel_nm,
            saturated,
        } = if non_finite {
            Allocated {
                wheel_nm: Vector3::zeros(),
                saturated: false,
            }
        } else {
            self.allocation.allocate(&tau)
        };
        self.last_tau_virtual_nm = if non_finite { Vector3::zeros() } else { tau };
        self.last_wheel_nm = wheel_nm;
        TickOutput {
            estimate,
            tau_virtual_nm: raw,
            wheel_nm,
            saturated,
            non_finite,
        }
    }
}
