//! What the daemon's loop records at every tick: the input of the MCAP log,
//! of the telemetry sample and of `bbr replay`.
//!
//! A record is `Copy` and of fixed size, so that the 200 Hz loop hands it
//! to the logging thread through a lock-free queue without allocating. It
//! holds everything the estimator and the controller read (the sensor
//! frame, the reference, the controller in use) and what they gave (the
//! estimate, the virtual torques, the wheel torques before and after the
//! safety state machine), so that a replay can run them again and compare.

use super::control_loop::{ControllerKind, TickOutput};
use super::frame::SensorFrame;
use super::safety::{FaultReason, Mode};
use bbr_core::control::{Reference, StateVector};
use nalgebra::Vector3;

/// The timing of one tick, on the loop's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickTiming {
    /// The tick's deadline \[ns since the loop started\].
    pub deadline_ns: u64,
    /// How late the loop woke after the deadline \[ns\].
    pub wake_latency_ns: u64,
    /// The tick's work, from waking to the command sent \[ns\] (the tick
    /// before's, for the record of this one: a tick cannot time itself to
    /// the end).
    pub compute_ns: u64,
    /// Whether the tick before ran past this tick's deadline.
    pub overran: bool,
    /// Deadlines skipped so far because the loop was more than a period
    /// behind.
    pub missed_ticks: u64,
    /// Overruns so far.
    pub overruns: u64,
}

/// The link's health as the loop saw it this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkStatus {
    /// A sensor link silent past its timeout (`imu`, `motors`), if any.
    pub silent_sensor: Option<&'static str>,
    /// A sensor link whose frames come but without fresh data (IMU
    /// samples, motor feedback) past its timeout, if any.
    pub stale_sensor: Option<&'static str>,
    /// The motor drivers' fault bits (0: none).
    pub motor_fault_bits: u32,
    /// Commanded and measured wheel currents \[A\], when the drivers report
    /// both.
    pub currents_a: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// One tick of the daemon's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopRecord {
    /// The loop's tick number, from 0.
    pub tick: u64,
    /// The tick's time on the loop's clock \[ns since start\] (its deadline).
    pub t_ns: u64,
    /// What the loop read.
    pub frame: SensorFrame,
    /// The reference the controller was given (world frame).
    pub reference: Reference,
    /// The offset added to the estimate before the controller saw it (a
    /// simulated scenario's disturbance on the measurement; zero on the
    /// robot).
    pub measurement_offset: StateVector,
    /// The controller in use.
    pub controller: ControllerKind,
    /// What the control loop gave: the estimate, the virtual torques and
    /// the allocated wheel torques, before the safety state machine.
    pub output: TickOutput,
    /// The wheel torques sent to the motors, after the safety state machine
    /// (zero unless balancing; ramped in) \[N m\].
    pub command_nm: Vector3<f64>,
    /// The ramp factor applied (0 to 1).
    pub ramp: f64,
    /// The safety mode after this tick.
    pub mode: Mode,
    /// The fault's reason, in fault.
    pub fault: Option<FaultReason>,
    /// The slip the detector found this tick (a fault with `[safety] slip =
    /// "fault"` while balancing; a warning otherwise).
    pub slip: Option<bbr_core::estimate::WheelSlip>,
    /// The link's health.
    pub link: LinkStatus,
    /// The tick's timing.
    pub timing: TickTiming,
    /// Records the logging queue has dropped so far (it was full).
    pub log_dropped: u64,
    /// The last command the supervisor took since the tick before (the
    /// log's `foxglove.Log` entry of it).
    pub command: Option<CommandNote>,
}

/// A command the supervisor took: which, and whether it was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandNote {
    /// Which command.
    pub kind: CommandKind,
    /// Accepted (else refused).
    pub accepted: bool,
}

/// The kinds of [`crate::supervisor::DaemonCommand`], as the log names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandKind {
    /// `arm`.
    Arm,
    /// `disarm`.
    Disarm,
    /// `reset`.
    Reset,
    /// `release` (a simulated robot let go).
    Release,
    /// `goto`.
    Goto,
    /// `trajectory`.
    Trajectory,
    /// `controller`.
    Controller,
}

impl CommandKind {
    /// Every kind.
    pub const ALL: [CommandKind; 7] = [
        Self::Arm,
        Self::Disarm,
        Self::Reset,
        Self::Release,
        Self::Goto,
        Self::Trajectory,
        Self::Controller,
    ];

    /// The name in the log.
    pub fn name(self) -> &'static str {
        match self {
            Self::Arm => "arm",
            Self::Disarm => "disarm",
            Self::Reset => "reset",
            Self::Release => "release",
            Self::Goto => "goto",
            Self::Trajectory => "trajectory",
            Self::Controller => "controller",
        }
    }

    /// The kind of `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}
