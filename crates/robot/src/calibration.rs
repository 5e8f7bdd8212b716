//! The robot's calibration: what its parts do differently from what the
//! model believes, as measured or identified (`bbr identify --out`), and
//! how the loop undoes it.
//!
//! * `[motors] torque_scale`: the torque each wheel gives per torque
//!   commanded (its motor's torque constant against the datasheet's). The
//!   loop divides each wheel's command by it, within the motors' limit, so
//!   that the wheel gives what the controller asked.
//! * `[controller] imu_level_offset_deg`: the IMU board's roll φ and pitch
//!   θ against the body (with the accelerometer's bias over g, which looks
//!   the same). The loop turns each reading back into the body's axes,
//!   body_from_board = R_y(θ) R_x(φ) (the convention of
//!   `bbr_plant::effects::SensorErrors`), before the estimator sees it.
//!
//! Both cost a few multiplications a tick and allocate nothing.

use crate::frame::SensorFrame;
use bbr_plant::ConfigError;
use nalgebra::{Matrix3, Vector3};

/// The largest torque scale correction taken: a wheel giving half or 1.5
/// times its torque is a broken drive, not a calibration.
pub const TORQUE_SCALE_RANGE: (f64, f64) = (0.5, 1.5);
/// The largest IMU level offset taken \[deg\]: beyond it the board is not
/// level-mounted (fix the mount, or its `[serial.imu] axes`).
pub const MAX_IMU_LEVEL_OFFSET_DEG: f64 = 10.0;

/// The calibration in use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Torque each wheel gives per torque commanded.
    pub torque_scale: [f64; 3],
    /// The IMU board's roll and pitch against the body \[rad\].
    pub imu_level_offset_rad: [f64; 2],
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            torque_scale: [1.0; 3],
            imu_level_offset_rad: [0.0; 2],
        }
    }
}

impl Calibration {
    /// Checks the ranges, naming the config's field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (lo, hi) = TORQUE_SCALE_RANGE;
        for (k, v) in self.torque_scale.iter().enumerate() {
            if !(v.is_finite() && (lo..=hi).contains(v)) {
                return Err(ConfigError::Invalid {
                    field: format!("motors.torque_scale[{k}]"),
                    value: v.to_string(),
                    rule: format!("must be in [{lo}, {hi}]"),
                });
            }
        }
        let max = MAX_IMU_LEVEL_OFFSET_DEG.to_radians();
        for (k, v) in self.imu_level_offset_rad.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= max) {
                return Err(ConfigError::Invalid {
                    field: format!("controller.imu_level_offset_deg[{k}]"),
                    value: v.to_degrees().to_string(),
                    rule: format!("must be within ±{MAX_IMU_LEVEL_OFFSET_DEG} deg"),
                });
            }
        }
        Ok(())
    }

    /// Whether it changes nothing.
    pub fn is_identity(&self) -> bool {
        *self == Self::default()
    }

    /// body_from_board of the IMU's level offset.
    pub fn body_from_board(&self) -> Matrix3<f64> {
        bbr_plant::effects::body_from_board(
            self.imu_level_offset_rad[0],
            self.imu_level_offset_rad[1],
        )
    }
}

/// The calibration as the loop applies it (the rotation computed once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedCalibration {
    body_from_board: Matrix3<f64>,
    torque_scale: Vector3<f64>,
    max_torque_nm: f64,
    identity: bool,
}

impl AppliedCalibration {
    /// `calibration` for motors of `max_torque_nm`.
    pub fn new(calibration: &Calibration, max_torque_nm: f64) -> Self {
        Self {
            body_from_board: calibration.body_from_board(),
            torque_scale: Vector3::from(calibration.torque_scale),
            max_torque_nm,
            identity: calibration.is_identity(),
        }
    }

    /// The frame with its IMU readings in the body's axes; `None` when
    /// there is nothing to undo (the frame is used as it is, not copied).
    pub fn frame(&self, frame: &SensorFrame) -> Option<SensorFrame> {
        if self.identity {
            return None;
        }
        let mut f = *frame;
        // The tick's samples (slot 0 holds the last one again when none
        // came).
        let n = f.gyro_count.clamp(1, f.gyro_rad_s.len());
        for g in &mut f.gyro_rad_s[..n] {
            *g = self.body_from_board * *g;
        }
        f.accel_m_s2 = self.body_from_board * f.accel_m_s2;
        Some(f)
    }

    /// The command that gives the wheel torques `wheel_nm`, within the
    /// motors' limit; and the torques it gives.
    pub fn command(&self, wheel_nm: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        if self.identity {
            return (*wheel_nm, *wheel_nm);
        }
        let m = self.max_torque_nm;
        let command = wheel_nm
            .component_div(&self.torque_scale)
            .map(|t| t.clamp(-m, m));
        (command, command.component_mul(&self.torque_scale))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_turn_back_undoes_the_simulators_board_offset() {
        use bbr_plant::effects::{SensorErrorSettings, SensorErrors};
        use bbr_plant::sensors::truth::SensorTruth;
        let c = Calibration {
            imu_level_offset_rad: [0.01, -0.02],
            ..Calibration::default()
        };
        let errors = SensorErrors::new(&SensorErrorSettings {
            enabled: true,
            imu_roll_offset_rad: 0.01,
            imu_pitch_offset_rad: -0.02,
            ..SensorErrorSettings::default()
        })
        .unwrap();
        let truth = SensorTruth {
            gyro_rad_s: Vector3::new(0.1, -0.2, 0.3),
            specific_force_m_s2: Vector3::new(0.5, -0.4, 9.81),
            wheel_rates_rad_s: Vector3::zeros(),
        };
        let board = errors.apply(&truth);
        let mut frame = SensorFrame::default();
        frame.gyro_rad_s[0] = board.gyro_rad_s;
        frame.gyro_count = 1;
        frame.accel_m_s2 = board.specific_force_m_s2;
        let back = AppliedCalibration::new(&c, 3.75).frame(&frame).unwrap();
        assert!(
            AppliedCalibration::new(&Calibration::default(), 3.75)
                .frame(&frame)
                .is_none(),
            "nothing to undo: the frame is used as it is"
        );
        assert!((back.gyro_rad_s[0] - truth.gyro_rad_s).norm() < 1e-12);
        assert!((back.accel_m_s2 - truth.specific_force_m_s2).norm() < 1e-12);
    }

    #[test]
    fn a_weak_wheel_is_commanded_more_within_the_limit() {
        let c = Calibration {
            torque_scale: [1.0, 0.8, 1.25],
            ..Calibration::default()
        };
        let a = AppliedCalibration::new(&c, 3.75);
        let (cmd, gives) = a.command(&Vector3::new(1.0, 1.0, 1.0));
        assert_eq!(cmd, Vector3::new(1.0, 1.25, 0.8));
        assert!((gives - Vector3::repeat(1.0)).norm() < 1e-12);
        let (cmd, gives) = a.command(&Vector3::new(3.5, 3.5, -3.5));
        assert_eq!(cmd[1], 3.75);
        assert!((gives[1] - 3.0).abs() < 1e-12, "the limit holds: {gives}");
        assert!((cmd[2] + 2.8).abs() < 1e-12);
    }

    #[test]
    fn values_out_of_range_are_refused_naming_the_field() {
        let e = Calibration {
            torque_scale: [1.0, f64::NAN, 1.0],
            ..Calibration::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("motors.torque_scale[1]"), "{e}");
        let e = Calibration {
            imu_level_offset_rad: [0.0, 0.5],
            ..Calibration::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("controller.imu_level_offset_deg[1]"), "{e}");
    }
}
