//! The motor board's frames: the command (kind 0x02, host → board, 14-byte
//! payload) and the feedback (kind 0x03, board → host, 40-byte payload).
//!
//! Motor command:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 8 | 1 | mode, u8: 0 = currents (A), 1 = torques (N·m) |
//! | 9 | 1 | enable, u8: bit i enables motor i+1; bits 3..7 are 0 |
//! | 10 | 12 | setpoint of motors 1, 2, 3, f32, A or N·m by `mode` |
//!
//! Motor feedback:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 8 | 12 | encoder counts of motors 1, 2, 3, i32, wrapping |
//! | 20 | 12 | wheel velocities, f32, rad/s |
//! | 32 | 12 | measured currents, f32, A |
//! | 44 | 4 | faults, u32: bits 8i..8i+7 motor i+1, bits 24..31 the board |

use crate::error::FrameError;
use crate::kind::{FrameKind, HEADER_LEN};
use crate::wire::{Reader, Writer};

/// What the three setpoints of a [`MotorCommand`] are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum CommandMode {
    /// Motor currents, A.
    Current = 0,
    /// Motor torques, N·m (the board converts with its torque constant).
    #[default]
    Torque = 1,
}

/// Host → motor board: setpoints for the three motors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    /// Whether the setpoints are currents or torques.
    pub mode: CommandMode,
    /// Bit i enables motor i + 1 (a disabled motor's bridge is off).
    pub enable: u8,
    /// Setpoints of motors 1, 2, 3: A or N·m according to `mode`.
    pub setpoint: [f32; 3],
}

impl MotorCommand {
    /// Payload size, bytes.
    pub const LEN: usize = FrameKind::MotorCommand.payload_len();
    /// The bits of `enable` that mean something.
    pub const ENABLE_MASK: u8 = 0b111;

    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        w.u8(self.mode as u8);
        w.u8(self.enable & Self::ENABLE_MASK);
        w.f32x3(self.setpoint);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Result<Self, FrameError> {
        let mode_at = r.pos;
        let mode = match r.u8() {
            0 => CommandMode::Current,
            1 => CommandMode::Torque,
            value => {
                return Err(FrameError::Field {
                    kind: FrameKind::MotorCommand,
                    field: "mode",
                    offset: mode_at,
                    value,
                });
            }
        };
        let enable = r.u8();
        if enable & !Self::ENABLE_MASK != 0 {
            return Err(FrameError::Field {
                kind: FrameKind::MotorCommand,
                field: "enable",
                offset: HEADER_LEN + 1,
                value: enable,
            });
        }
        Ok(Self {
            mode,
            enable,
            setpoint: r.f32x3(),
        })
    }
}

/// Fault bits of a motor in [`MotorFeedback::faults`] (shift by 8·i for
/// motor i + 1).
pub mod motor_fault {
    /// Over-current trip.
    pub const OVERCURRENT: u32 = 1 << 0;
    /// Over-temperature of motor or bridge.
    pub const OVERTEMPERATURE: u32 = 1 << 1;
    /// Encoder signal lost or implausible.
    pub const ENCODER: u32 = 1 << 2;
    /// Gate driver fault.
    pub const DRIVER: u32 = 1 << 3;
}

/// Fault bits of the board in [`MotorFeedback::faults`] (bits 24..31).
pub mod board_fault {
    /// Bus under-voltage.
    pub const UNDERVOLTAGE: u32 = 1 << 24;
    /// Bus over-voltage.
    pub const OVERVOLTAGE: u32 = 1 << 25;
    /// The board's command watchdog tripped (no valid command in time).
    pub const WATCHDOG: u32 = 1 << 26;
}

/// Motor board → host: the state of the three motors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorFeedback {
    /// Encoder counts of motors 1, 2, 3 (wrapping i32).
    pub encoder_counts: [i32; 3],
    /// Wheel angular velocities, rad/s.
    pub velocity_rad_s: [f32; 3],
    /// Measured motor currents, A.
    pub current_a: [f32; 3],
    /// Fault bits: bits 8i..8i+7 for motor i+1 ([`motor_fault`]), bits
    /// 24..31 for the board ([`board_fault`]); 0 = no fault.
    pub faults: u32,
}

impl MotorFeedback {
    /// Payload size, bytes.
    pub const LEN: usize = FrameKind::MotorFeedback.payload_len();

    /// The fault byte of motor `i` (0-based).
    pub const fn motor_faults(&self, i: usize) -> u32 {
        (self.faults >> (8 * i)) & 0xFF
    }

    /// The board's fault bits (still at bits 24..31).
    pub const fn board_faults(&self) -> u32 {
        self.faults & 0xFF00_0000
    }

    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        self.encoder_counts.into_iter().for_each(|c| w.i32(c));
        w.f32x3(self.velocity_rad_s);
        w.f32x3(self.current_a);
        w.u32(self.faults);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Self {
        Self {
            encoder_counts: [r.i32(), r.i32(), r.i32()],
            velocity_rad_s: r.f32x3(),
            current_a: r.f32x3(),
            faults: r.u32(),
        }
    }
}
