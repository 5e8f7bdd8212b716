//! What the 200 Hz loop sees of the hardware: three traits whose methods
//! never block, lock or allocate, and the values they hand over.
//!
//! The serial threads behind them ([`crate::ImuLink`], [`crate::MotorLink`])
//! implement them; so can a simulator.

use crate::link::LinkHealth;
use crate::protocol::ImuSample;
use std::time::Instant;
use thiserror::Error;

/// One IMU sample as the loop receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// The board's sequence number of the frame (wrapping).
    pub seq: u16,
    /// The board's clock when it sent the sample, µs (wrapping u32).
    pub device_time_us: u32,
    /// When the host decoded the frame.
    pub received_at: Instant,
    /// The sample.
    pub sample: ImuSample,
}

impl Default for ImuReading {
    /// A zero sample stamped now: a filler for the caller's fixed buffer.
    fn default() -> Self {
        Self {
            seq: 0,
            device_time_us: 0,
            received_at: Instant::now(),
            sample: ImuSample::default(),
        }
    }
}

/// The state of the three wheel motors, the same for every backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorReading {
    /// The sender's sequence number (motor board), or the host's count of
    /// complete polls (ODrive); wrapping.
    pub seq: u16,
    /// The board's clock, µs (wrapping u32); `None` for the ODrive, whose
    /// ASCII feedback carries no time.
    pub device_time_us: Option<u32>,
    /// When the host had the complete reading.
    pub received_at: Instant,
    /// Wheel angles of wheels 1, 2, 3, rad, from the drive's encoder zero
    /// (encoder counts over `counts_per_rev`, or ODrive turns).
    pub wheel_angle_rad: [f64; 3],
    /// Wheel angular velocities, rad/s.
    pub wheel_velocity_rad_s: [f32; 3],
    /// Measured motor currents, A, where the backend reports them (the
    /// motor board does; the ODrive's `f` feedback does not).
    pub current_a: Option<[f32; 3]>,
    /// Per-wheel fault bits, 0 = none: the motor board's fault byte of that
    /// motor, or the ODrive axis's error value (`axisN.error`).
    pub wheel_faults: [u32; 3],
    /// Fault bits of the drive as a whole (the motor board's bits 24..31,
    /// still in place); 0 for the ODrive.
    pub board_faults: u32,
}

impl Default for MotorReading {
    /// A zero reading stamped now.
    fn default() -> Self {
        Self {
            seq: 0,
            device_time_us: None,
            received_at: Instant::now(),
            wheel_angle_rad: [0.0; 3],
            wheel_velocity_rad_s: [0.0; 3],
            current_a: None,
            wheel_faults: [0; 3],
            board_faults: 0,
        }
    }
}

/// The torque command of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TorqueCommand {
    /// Motor torques of wheels 1, 2, 3, N·m.
    pub torque_nm: [f32; 3],
    /// Whether each motor is powered; a disabled motor is let go (its
    /// torque is ignored).
    pub enable: [bool; 3],
}

impl TorqueCommand {
    /// All motors off, zero torque.
    pub const OFF: Self = Self {
        torque_nm: [0.0; 3],
        enable: [false; 3],
    };

    /// The enable flags as bits (bit i = wheel i + 1).
    pub fn enable_bits(&self) -> u8 {
        self.enable
            .iter()
            .enumerate()
            .fold(0, |bits, (i, &on)| bits | (u8::from(on) << i))
    }
}

/// Why a command was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum SendError {
    /// A torque is NaN or infinite: the command was not sent (the previous
    /// one stands until the drive's own watchdog, if any, trips).
    #[error("torque of wheel {wheel} is not finite: command not sent")]
    NotFinite {
        /// The wheel, 1 to 3.
        wheel: usize,
    },
    /// The serial thread is gone.
    #[error("motor link thread has stopped")]
    Disconnected,
}

/// The health of a link: counters and the fault, if any, at `now`.
pub trait LinkMonitor {
    /// The link's health as of `now` (the loop passes its tick time): a
    /// link silent for longer than its timeout reports
    /// [`crate::LinkFault::Silent`] from the first tick past the timeout.
    fn health(&self, now: Instant) -> LinkHealth;
}

/// The IMU, as the loop sees it.
pub trait ImuSource: LinkMonitor {
    /// Moves the samples that arrived since the last call into `out`,
    /// oldest first, and returns how many. If more arrived than `out`
    /// holds, the oldest are discarded and counted as overruns, so that the
    /// loop always gets the newest.
    fn drain(&mut self, out: &mut [ImuReading]) -> usize;
}

/// The motors' feedback, as the loop sees it.
pub trait MotorFeedbackSource: LinkMonitor {
    /// The newest complete reading received so far (`None` before the
    /// first), however long ago the last call was; its `received_at` tells
    /// how fresh it is.
    fn latest(&mut self) -> Option<MotorReading>;
}

/// The motors' command input, as the loop sees it.
pub trait MotorSink {
    /// Hands `cmd` to the serial thread and wakes it; returns at once. A
    /// command the thread had not taken yet is replaced: it always sends
    /// the newest.
    fn send(&mut self, cmd: &TorqueCommand) -> Result<(), SendError>;
}
