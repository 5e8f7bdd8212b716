//! The IMU sample frame (kind 0x01, IMU board → host), 30-byte payload.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 8 | 12 | gyro x, y, z, f32, rad/s, in the IMU's frame |
//! | 20 | 12 | accel x, y, z, f32, m/s², specific force in the IMU's frame |
//! | 32 | 4 | temperature, f32, °C |
//! | 36 | 2 | averaged, u16: raw samples averaged into this one (≥ 1) |

use crate::kind::FrameKind;
use crate::wire::{Reader, Writer};

/// One IMU sample as the board sends it (values are not range-checked:
/// a NaN from the board reaches the caller as NaN).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// Angular rate about x, y, z of the IMU, rad/s.
    pub gyro_rad_s: [f32; 3],
    /// Specific force along x, y, z of the IMU, m/s².
    pub accel_m_s2: [f32; 3],
    /// Sensor temperature, °C.
    pub temperature_c: f32,
    /// How many raw samples the board averaged into this one.
    pub averaged: u16,
}

impl ImuSample {
    /// Payload size, bytes.
    pub const LEN: usize = FrameKind::ImuSample.payload_len();

    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        w.f32x3(self.gyro_rad_s);
        w.f32x3(self.accel_m_s2);
        w.f32(self.temperature_c);
        w.u16(self.averaged);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Self {
        Self {
            gyro_rad_s: r.f32x3(),
            accel_m_s2: r.f32x3(),
            temperature_c: r.f32(),
            averaged: r.u16(),
        }
    }
}
