//! Effects the thesis's model leaves out (Sec. 7.2: "deformation of the
//! ball, slip and rolling friction"), each switched off by default, as the
//! `[plant]` section of a configuration file.
//!
//! ```toml
//! [plant.contact]            # wheel-ball friction and slip (contact.rs)
//! enabled = true
//! mu_static = 0.7
//! mu_kinetic = 0.5
//!
//! [plant.losses]             # rolling resistance and viscous losses (losses.rs)
//! enabled = true
//! rolling_resistance = 0.01
//! rolling_viscous_n_s_m = 0.05
//! yaw_viscous_nm_s_rad = 0.01
//!
//! [plant.motor]              # current loop, transport delay, ripple (motor_lag.rs)
//! enabled = true
//! bandwidth_hz = 300.0
//! delay_ms = 1.0
//! ripple_fraction = 0.02
//! ripple_periods_per_wheel_rev = 165.42
//! cogging_nm = 0.02
//! cogging_periods_per_wheel_rev = 330.84
//!
//! [plant.sensors]            # IMU misalignment, gyro scale, encoder counts (sensor_errors.rs)
//! enabled = true
//! imu_roll_offset_rad = 0.0087
//! imu_pitch_offset_rad = -0.0087
//! gyro_scale_error = [0.01, -0.01, 0.005]
//! encoder_counts_per_rev = 56463.36
//!
//! [plant.deformation]        # the ball's effective rolling radius (deformation.rs)
//! enabled = true
//! ball_stiffness_n_m = 20000.0
//! ```
//!
//! Every sub-section may be left out (it is then off); unknown fields are an
//! error; [`PlantEffects::validate`] names the field of the first value out
//! of its range, and every value has a ceiling.
//!
//! With every effect off, [`plant::EffectPlant`] integrates the same
//! equations as [`crate::pose_model::PoseBallBot`]; the daemon keeps using
//! `PoseBallBot` then, so today's results stay bit-identical.
//!
//! # How the simulator uses it
//!
//! For `bbr sim` / `bbr run --virtual` (not wired yet; `crates/daemon` is
//! being restructured), per robot:
//!
//! ```text
//! let effects = PlantEffects::from_toml(plant_section)?;       // or ::named("realistic")
//! if effects.is_off() { /* keep PoseBallBot + rk4_step: bit-identical */ }
//! let mut plant = EffectPlant::new(params, &effects, &PoseBallBot::from_euler(&euler, &x0), PLANT_DT_S)?;
//! let errors = SensorErrors::new(&effects.sensors)?;
//! // each 1 kHz substep, with the motors' torque for the tick:
//! plant.step(&applied_nm, &push);
//! // the IMU's truth, through the board's imperfections:
//! let xdot = plant.pose_derivative(&plant.applied_torque_nm(), &push);
//! let truth = errors.apply(&truth_model.from_pose(&plant.pose(), &xdot));
//! // the encoders read the wheels' own angles (not the ball's rolling):
//! let angles = errors.encoder_angles_rad(&plant.wheel_angles_rad());
//! ```
//!
//! `WheelOdometry` is then not needed: the plant integrates the wheel
//! angles itself. With `[plant.motor]` on, the sensor profile's motor lag and
//! delay should be zero (see [`motor_lag`]); with `[plant.sensors]` on and an
//! encoder count set, the profile's encoder quantization should be off.
//! The plant is the physical model only (the thesis's kinematics exists in
//! the Euler form, without effects).
//!
//! # The `realistic` profile
//!
//! [`PlantEffects::realistic`] holds values of a typical hobby ballbot (a
//! 0.1-0.15 m rubber-coated ball driven by three omni-wheels with rubber
//! rollers, geared DC or brushless motors on hobby drivers, an MPU-6050-class
//! IMU). The thesis measures none of them; the sources are given per value
//! in the sub-modules, and where there is none the value is an assumption and
//! says so.

pub mod contact;
pub mod deformation;
pub mod losses;
pub mod motor_lag;
pub mod plant;
pub mod sensor_errors;

pub use contact::ContactSettings;
pub use deformation::DeformationSettings;
pub use losses::LossSettings;
pub use motor_lag::{Drive, DriveSettings};
pub use plant::{ContactForces, EffectPlant, EffectState};
pub use sensor_errors::{SensorErrorSettings, SensorErrors, body_from_board};

use crate::error::ConfigError;
use serde::{Deserialize, Serialize};

/// The `[plant]` section: which unmodelled effects the simulated plant has.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantEffects {
    /// Wheel-ball friction with slip.
    #[serde(default)]
    pub contact: ContactSettings,
    /// Rolling resistance and viscous losses.
    #[serde(default)]
    pub losses: LossSettings,
    /// The motors' current loop, transport delay and torque ripple.
    #[serde(default)]
    pub motor: DriveSettings,
    /// Sensor imperfections beyond noise.
    #[serde(default)]
    pub sensors: SensorErrorSettings,
    /// The ball's deformation under load.
    #[serde(default)]
    pub deformation: DeformationSettings,
}

impl PlantEffects {
    /// Every effect off: the ideal plant of chapter 3.
    pub fn off() -> Self {
        Self::default()
    }

    /// A typical hobby ballbot, every effect on (see the sub-modules for
    /// the values and their sources).
    pub fn realistic() -> Self {
        Self {
            contact: ContactSettings::realistic(),
            losses: LossSettings::realistic(),
            motor: DriveSettings::realistic(),
            sensors: SensorErrorSettings::realistic(),
            deformation: DeformationSettings::realistic(),
        }
    }

    /// A named profile: `off` or `realistic`.
    pub fn named(name: &str) -> Result<Self, ConfigError> {
        match name {
            "off" => Ok(Self::off()),
            "realistic" => Ok(Self::realistic()),
            other => Err(ConfigError::Invalid {
                field: "plant.profile".into(),
                value: other.into(),
                rule: "the plant profile must be `off` or `realistic`".into(),
            }),
        }
    }

    /// Parses a `[plant]` section (the table's contents, without the
    /// header) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let effects: Self = toml::from_str(text).map_err(|e| ConfigError::Invalid {
            field: "plant".into(),
            value: String::new(),
            rule: e.to_string(),
        })?;
        effects.validate()?;
        Ok(effects)
    }

    /// True when no effect is on.
    pub fn is_off(&self) -> bool {
        !(self.contact.enabled
            || self.losses.enabled
            || self.motor.enabled
            || self.sensors.enabled
            || self.deformation.enabled)
    }

    /// Checks every value; the first one out of its range is returned with
    /// its dotted field name (`plant.contact.mu_static`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.contact.validate()?;
        self.losses.validate()?;
        self.motor.validate()?;
        self.sensors.validate()?;
        self.deformation.validate()
    }
}

/// `value` must be finite and within \[`lo`, `hi`\]; otherwise an error
/// naming `plant.<field>`.
pub(crate) fn check_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            field: format!("plant.{field}"),
            value: format!("{value}"),
            rule: format!("must be finite and between {lo} and {hi}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_off_and_realistic_is_valid_and_on() {
        assert!(PlantEffects::default().is_off());
        assert!(PlantEffects::off().validate().is_ok());
        let r = PlantEffects::realistic();
        assert!(r.validate().is_ok());
        assert!(r.contact.enabled && r.losses.enabled && r.motor.enabled);
        assert!(r.sensors.enabled && r.deformation.enabled);
        assert_eq!(PlantEffects::named("realistic"), Ok(r));
        assert!(PlantEffects::named("wet").is_err());
    }

    #[test]
    fn a_section_parses_and_unknown_fields_are_rejected() {
        let e = PlantEffects::from_toml(
            "[contact]\nenabled = true\nmu_static = 0.9\nmu_kinetic = 0.6\n",
        )
        .expect("valid");
        assert!(e.contact.enabled);
        assert_eq!(e.contact.mu_static, 0.9);
        assert!(!e.losses.enabled);
        let err = PlantEffects::from_toml("[contact]\nenabled = true\nmu = 0.9\n");
        assert!(err.is_err());
        let err = PlantEffects::from_toml("[friction]\nenabled = true\n");
        assert!(err.is_err());
    }

    #[test]
    fn errors_name_the_field_and_every_value_has_a_ceiling() {
        let cases: [(&str, &str); 7] = [
            ("[contact]\nmu_static = 1000.0\n", "plant.contact.mu_static"),
            (
                "[contact]\nmu_static = 0.5\nmu_kinetic = 0.7\n",
                "plant.contact.mu_kinetic",
            ),
            (
                "[losses]\nrolling_resistance = 2.0\n",
                "plant.losses.rolling_resistance",
            ),
            ("[motor]\nbandwidth_hz = 1e9\n", "plant.motor.bandwidth_hz"),
            ("[motor]\ndelay_ms = 500.0\n", "plant.motor.delay_ms"),
            (
                "[sensors]\nimu_roll_offset_rad = 1.0\n",
                "plant.sensors.imu_roll_offset_rad",
            ),
            (
                "[deformation]\nball_stiffness_n_m = 1.0\n",
                "plant.deformation.ball_stiffness_n_m",
            ),
        ];
        for (text, field) in cases {
            match PlantEffects::from_toml(text) {
                Err(ConfigError::Invalid { field: f, .. }) => assert_eq!(f, field, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
