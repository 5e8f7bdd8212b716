//! One tick of the robot's control loop: estimate, control, filter,
//! allocate, saturate. The same type runs in `bbr sim` (simulated clock) and
//! on the robot; it allocates nothing per tick (but for the MPC's planner
//! when it is stepped inline, as `bbr sim` does; on the robot it has its own
//! thread, see `mpc_thread`).

use super::calibration::AppliedCalibration;
use super::estimator::Estimator;
use super::frame::SensorFrame;
use super::mpc::{MpcCounters, MpcTracker};
use bbr_core::control::allocate::Allocated;
use bbr_core::control::{Allocation, ControlLaw, LqrLaw, Reference, SisoLaw, StateVector};
use bbr_core::excitation::Excitation;
use bbr_core::filter::Fir;
use bbr_core::mpc::ReferencePreview;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The LQR (Sec. 4.3), discrete gains at the loop rate.
    #[default]
    Lqr,
    /// The SISO cascade (Sec. 4.4).
    Siso,
    /// The model-predictive position controller (issue 9), tracked by the LQR.
    Mpc,
    /// No control: zero torque (the robot falls).
    None,
}

impl ControllerKind {
    /// Every controller.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::Lqr,
        ControllerKind::Siso,
        ControllerKind::Mpc,
        ControllerKind::None,
    ];

    /// The controller of a [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Lqr => "lqr",
            ControllerKind::Siso => "siso",
            ControllerKind::Mpc => "mpc",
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
    /// The MPC's plan tracked by the LQR.
    Mpc(Box<MpcTracker>),
    /// Zero torque.
    None,
}

impl Law {
    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Law::Lqr(_) => ControllerKind::Lqr,
            Law::Siso(_) => ControllerKind::Siso,
            Law::Mpc(_) => ControllerKind::Mpc,
            Law::None => ControllerKind::None,
        }
    }

    /// A copy of the law as it is (none for the MPC, whose planner is a
    /// solver or a thread).
    pub fn try_clone(&self) -> Option<Law> {
        match self {
            Law::Lqr(l) => Some(Law::Lqr(*l)),
            Law::Siso(l) => Some(Law::Siso(l.clone())),
            Law::Mpc(_) => None,
            Law::None => Some(Law::None),
        }
    }

    /// Sets the law's state to `source`'s, in place and without an
    /// allocation, when both are the same heap-free controller (the
    /// daemon's reset runs in the tick); otherwise nothing changes.
    pub fn reset_to(&mut self, source: &Law) {
        match (self, source) {
            (Law::Lqr(a), Law::Lqr(b)) => *a = *b,
            (Law::Siso(a), Law::Siso(b)) => a.clone_from(b),
            _ => {}
        }
    }

    fn update(&mut self, x: &StateVector, r: &Reference, tau_ff_nm: [f64; 2]) -> Vector3<f64> {
        match self {
            Law::Lqr(l) => l.update(x, r),
            Law::Siso(l) => l.update(x, r),
            Law::Mpc(m) => m.control(x, r, tau_ff_nm),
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
    /// The excitation added to them (`bbr identify`'s test signal; zero
    /// when none runs) \[N m\].
    pub excitation_nm: Vector3<f64>,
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

/// The estimator's and the torque filter's state, as the loop was built.
#[derive(Clone, Copy)]
pub struct LoopFilters {
    estimator: Estimator,
    torque_filter: Option<Fir<Vector3<f64>, 5>>,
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
    /// The test signal on the virtual torques, if one is set.
    excitation: Option<Excitation>,
    /// The test signal's value for the next tick as a log recorded it (a
    /// replay), in place of the signal.
    replayed_excitation: Option<Vector3<f64>>,
    /// The IMU's level offset and the wheels' torque scales, undone.
    calibration: AppliedCalibration,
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
            excitation: None,
            replayed_excitation: None,
            calibration: AppliedCalibration::new(
                &crate::calibration::Calibration::default(),
                f64::INFINITY,
            ),
        }
    }

    /// The loop with `calibration` undone on its readings and commands
    /// (see [`crate::calibration`]).
    pub fn with_calibration(mut self, calibration: AppliedCalibration) -> Self {
        self.calibration = calibration;
        self
    }

    /// Sets the test signal added to the virtual torques (`None`: none).
    pub fn set_excitation(&mut self, excitation: Option<Excitation>) {
        self.excitation = excitation;
    }

    /// The test signal, if one is set.
    pub fn excitation(&self) -> Option<&Excitation> {
        self.excitation.as_ref()
    }

    /// The test signal's value for the next tick, as the log recorded it
    /// (`bbr replay`): the replayed loop adds what the daemon's added.
    pub fn replay_excitation(&mut self, excitation_nm: Vector3<f64>) {
        self.replayed_excitation = Some(excitation_nm);
    }

    /// Ends the test signal at `t_ns` (a fault, a stop command).
    pub fn stop_excitation(&mut self, t_ns: u64) {
        if let Some(e) = &mut self.excitation {
            e.stop_at(t_ns);
        }
    }

    /// The ball's spin about the vertical the wheels imply, integrated by
    /// the estimator's odometry \[rad\] (for the slip detector).
    pub fn ball_spin_rad(&self) -> f64 {
        self.estimator.ball_spin_rad()
    }

    /// Ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The control law in use.
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// The controller in use.
    pub fn controller(&self) -> ControllerKind {
        self.law.kind()
    }

    /// The estimator's and the torque filter's state (heap-free: for a
    /// reset).
    pub fn filters(&self) -> LoopFilters {
        LoopFilters {
            estimator: self.estimator,
            torque_filter: self.torque_filter,
        }
    }

    /// Restores the estimator and the torque filter to `pristine` and
    /// forgets the last torque: the daemon's reset, after which a NaN that
    /// poisoned a filter is gone. Allocates nothing.
    pub fn reset_filters(&mut self, pristine: &LoopFilters) {
        self.estimator = pristine.estimator;
        self.torque_filter = pristine.torque_filter;
        self.last_tau_virtual_nm = Vector3::zeros();
        self.last_wheel_nm = Vector3::zeros();
    }

    /// Restores the law in use to `pristine` (of the same controller;
    /// otherwise nothing changes). Allocates nothing.
    pub fn reset_law_to(&mut self, pristine: &Law) {
        self.law.reset_to(pristine);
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

    /// Replaces the control law in place (a controller switch at run time),
    /// keeping the estimator, the torque filter and the allocation; returns
    /// the law that ran until now.
    pub fn replace_law(&mut self, law: Law) -> Law {
        std::mem::replace(&mut self.law, law)
    }

    /// The MPC's counters, when the MPC runs.
    pub fn mpc_counters(&self) -> Option<MpcCounters> {
        match &self.law {
            Law::Mpc(m) => Some(m.counters()),
            _ => None,
        }
    }

    /// The MPC's tracker, when the MPC runs.
    pub fn mpc(&self) -> Option<&MpcTracker> {
        match &self.law {
            Law::Mpc(m) => Some(m),
            _ => None,
        }
    }

    /// One tick. `measurement_offset` is added to the estimate before the
    /// controller sees it (the roll disturbance of Sec. 4.3.4). The MPC sees
    /// `reference` held over its horizon (see [`Self::tick_previewed`]).
    pub fn tick(
        &mut self,
        frame: &SensorFrame,
        reference: &Reference,
        measurement_offset: &StateVector,
    ) -> TickOutput {
        self.tick_previewed(frame, reference, None, measurement_offset)
    }

    /// One tick with the reference over the MPC's horizon (sample k at the
    /// frame's time + (k + 1) MPC steps); other laws ignore it.
    pub fn tick_previewed(
        &mut self,
        frame: &SensorFrame,
        reference: &Reference,
        preview: Option<&ReferencePreview>,
        measurement_offset: &StateVector,
    ) -> TickOutput {
        self.ticks += 1;
        let calibrated = self.calibration.frame(frame);
        let frame = calibrated.as_ref().unwrap_or(frame);
        let estimate = self.estimator.update_with_wheel_torques(
            frame,
            &self.last_tau_virtual_nm,
            &self.last_wheel_nm,
        ) + measurement_offset;
        // The MPC plans in the world frame; its plan at this instant is the
        // reference the LQR tracks, its torques are fed forward.
        let (planned, tau_ff_nm) = match &mut self.law {
            Law::Mpc(m) => {
                let t_s = frame.t_ns as f64 * 1e-9;
                m.exchange(t_s, &estimate, reference, preview);
                m.reference_at(t_s, reference)
            }
            _ => (*reference, [0.0; 2]),
        };
        let reference = &planned;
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
            .update(&to_heading_frame(&estimate, yaw), &reference_h, tau_ff_nm);
        let filtered = match &mut self.torque_filter {
            Some(f) => f.step(raw),
            None => raw,
        };
        // The test signal joins after the law and its filter, before the
        // allocation and the safety limits.
        let excitation_nm = match (self.replayed_excitation.take(), &mut self.excitation) {
            (Some(logged), _) => logged,
            (None, Some(e)) => e.at(frame.t_ns),
            (None, None) => Vector3::zeros(),
        };
        let tau = filtered + excitation_nm;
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
        // The command that gives the allocated torques on these wheels.
        let (wheel_nm, gives_nm) = self.calibration.command(&wheel_nm);
        self.last_wheel_nm = gives_nm;
        TickOutput {
            estimate,
            tau_virtual_nm: raw,
            excitation_nm,
            wheel_nm,
            saturated,
            non_finite,
        }
    }
}
