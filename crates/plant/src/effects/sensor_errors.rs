//! Sensor imperfections beyond noise: the IMU board's mounting
//! misalignment, the gyro's scale error and the encoders' quantization.
//!
//! * Misalignment: the board is turned against the body by a roll φ_m about
//!   the body's x axis and a pitch θ_m about its y axis,
//!   body_from_board = R_y(θ_m) R_x(φ_m); the IMU measures the body-frame
//!   rate and specific force in board axes, v_board = body_from_boardᵀ v.
//! * Gyro scale error: each axis reads (1 + e_k) times its rate.
//! * Encoder quantization: the wheel angle is read as ⌊φ/(2π)·cpr⌋·2π/cpr
//!   (as [`crate::sensors::encoder::Encoders`] does; here with the counts
//!   per turn of this section, 0 = not quantized).
//!
//! These act on [`crate::sensors::truth::SensorTruth`] before the IMU adds
//! its noise: `imu.sample_between(&errors.apply(&start), &errors.apply(&end))`.
//!
//! # `realistic` values
//! * misalignment 0.5° in roll and −0.5° in pitch: a board screwed to a
//!   frame without alignment (an assumption; 0.5-1° is common);
//! * gyro scale errors (+1%, −1%, +0.5%): within the MPU-6050 datasheet's
//!   ±3% sensitivity tolerance, uncalibrated;
//! * 56463.36 counts per wheel turn: a 512-line quadrature encoder (2048
//!   counts) on the motor through the gear ratio 27.57, as the `thesis`
//!   sensor profile.

use super::check_range;
use crate::error::ConfigError;
use crate::sensors::truth::SensorTruth;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// body_from_board of an IMU board turned by a roll `roll_rad` about the
/// body's x axis and a pitch `pitch_rad` about its y axis:
/// R_y(θ) R_x(φ). The one convention of the simulated board, the loop's
/// calibration and `bbr identify`.
pub fn body_from_board(roll_rad: f64, pitch_rad: f64) -> Matrix3<f64> {
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    ry * rx
}

/// `[plant.sensors]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorErrorSettings {
    /// Whether the imperfections act.
    #[serde(default)]
    pub enabled: bool,
    /// Roll of the IMU board against the body \[rad\] (|·| ≤ 0.2).
    #[serde(default)]
    pub imu_roll_offset_rad: f64,
    /// Pitch of the IMU board against the body \[rad\] (|·| ≤ 0.2).
    #[serde(default)]
    pub imu_pitch_offset_rad: f64,
    /// Gyro scale error per board axis (|·| ≤ 0.2).
    #[serde(default)]
    pub gyro_scale_error: [f64; 3],
    /// Encoder counts per wheel turn (0 = not quantized; ≤ 1e8).
    #[serde(default)]
    pub encoder_counts_per_rev: f64,
}

impl SensorErrorSettings {
    /// An uncalibrated hobby IMU and a motor encoder (see the module's doc).
    pub fn realistic() -> Self {
        Self {
            enabled: true,
            imu_roll_offset_rad: 0.5f64.to_radians(),
            imu_pitch_offset_rad: -0.5f64.to_radians(),
            gyro_scale_error: [0.01, -0.01, 0.005],
            encoder_counts_per_rev: 2048.0 * 27.57,
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "sensors.imu_roll_offset_rad",
            self.imu_roll_offset_rad,
            -0.2,
            0.2,
        )?;
        check_range(
            "sensors.imu_pitch_offset_rad",
            self.imu_pitch_offset_rad,
            -0.2,
            0.2,
        )?;
        for (k, e) in self.gyro_scale_error.iter().enumerate() {
            check_range(&format!("sensors.gyro_scale_error[{k}]"), *e, -0.2, 0.2)?;
        }
        check_range(
            "sensors.encoder_counts_per_rev",
            self.encoder_counts_per_rev,
            0.0,
            1e8,
        )
    }
}

/// The imperfections, ready to apply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorErrors {
    enabled: bool,
    board_from_body: Matrix3<f64>,
    scale: Vector3<f64>,
    counts_per_rev: f64,
}

impl SensorErrors {
    /// The imperfections of `settings`, after validating them.
    pub fn new(settings: &SensorErrorSettings) -> Result<Self, ConfigError> {
        settings.validate()?;
        let e = settings.gyro_scale_error;
        Ok(Self {
            enabled: settings.enabled,
            board_from_body: body_from_board(
                settings.imu_roll_offset_rad,
                settings.imu_pitch_offset_rad,
            )
            .transpose(),
            scale: Vector3::new(1.0 + e[0], 1.0 + e[1], 1.0 + e[2]),
            counts_per_rev: settings.encoder_counts_per_rev,
        })
    }

    /// What a misaligned, mis-scaled IMU sees of `truth` (the wheel rates
    /// unchanged); `truth` itself when off.
    pub fn apply(&self, truth: &SensorTruth) -> SensorTruth {
        if !self.enabled {
            return *truth;
        }
        SensorTruth {
            gyro_rad_s: (self.board_from_body * truth.gyro_rad_s).component_mul(&self.scale),
            specific_force_m_s2: self.board_from_body * truth.specific_force_m_s2,
            wheel_rates_rad_s: truth.wheel_rates_rad_s,
        }
    }

    /// The encoders' reading of the wheel angles `angle_rad` \[rad\].
    pub fn encoder_angles_rad(&self, angle_rad: &Vector3<f64>) -> Vector3<f64> {
        if !self.enabled || self.counts_per_rev <= 0.0 {
            return *angle_rad;
        }
        let cpr = self.counts_per_rev;
        angle_rad.map(|a| (a / TAU * cpr).floor() * TAU / cpr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misaligned_board_reads_gravity_tilted_and_rates_scaled() {
        let settings = SensorErrorSettings {
            enabled: true,
            imu_roll_offset_rad: 0.01,
            imu_pitch_offset_rad: 0.0,
            gyro_scale_error: [0.02, 0.0, 0.0],
            encoder_counts_per_rev: 1000.0,
        };
        let e = SensorErrors::new(&settings).expect("valid");
        let rest = SensorTruth {
            gyro_rad_s: Vector3::new(1.0, 0.0, 0.0),
            specific_force_m_s2: Vector3::new(0.0, 0.0, 9.81),
            wheel_rates_rad_s: Vector3::zeros(),
        };
        let seen = e.apply(&rest);
        // Upright and at rest, the board sees a tilt of 0.01 rad.
        let tilt = (-seen.specific_force_m_s2[1]).atan2(seen.specific_force_m_s2[2]);
        assert!((tilt.abs() - 0.01).abs() < 1e-12, "{tilt}");
        assert!((seen.gyro_rad_s[0] - 1.02).abs() < 1e-12);
        let a = e.encoder_angles_rad(&Vector3::new(0.0063, -0.0001, 1.0));
        let lsb = TAU / 1000.0;
        assert!((a[0] - lsb).abs() < 1e-15, "{a}");
        assert!((a[1] + lsb).abs() < 1e-15);
        // Off: nothing changes.
        let off = SensorErrors::new(&SensorErrorSettings::default()).expect("valid");
        assert_eq!(off.apply(&rest), rest);
    }
}
