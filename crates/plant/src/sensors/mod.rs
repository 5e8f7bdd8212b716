//! The robot's sensors and actuators as physical devices (chapter 5 of the
//! thesis): the IMU (gyroscope and accelerometer at 200 Hz, with the gyro's
//! 760 Hz oversampling of Sec. 5.1.2), the wheel encoders and the
//! current-controlled motors.
//!
//! * [`truth`]: what the sensors see, extracted from the state of either form
//!   of the 3D model ([`crate::BallBot`], [`crate::pose_model::PoseBallBot`])
//!   and its time derivative: the body-frame angular rate, the body-frame
//!   specific force at the IMU and the wheel rates.
//! * [`imu`]: truth plus bias, bias random walk, white noise and the coloured
//!   vibration noise of Fig. 5.6 and 5.9, sampled at the IMU's rate with the
//!   raw gyro samples of each tick.
//! * [`encoder`]: quantized wheel angles.
//! * [`motor`]: torque command → current with a current limit (3.75 N m at
//!   the wheel), a first-order current-loop lag and a transport delay.
//! * [`profile`]: the noise levels as configuration, with the named profiles
//!   `thesis` and `off`.
//! * [`noise`]: the seeded generator and the shaping filters.
//!
//! Every random number comes from a ChaCha8 generator seeded by the caller:
//! the same seed gives the same run, bit for bit, on every platform. Nothing
//! allocates after construction: every per-sample method works on fixed-size
//! state.

pub mod encoder;
pub mod imu;
pub mod motor;
pub mod noise;
pub mod profile;
pub mod truth;

pub use encoder::{EncoderReading, Encoders};
pub use imu::{Imu, ImuSample, MAX_RAW_PER_TICK};
pub use motor::{MAX_DELAY_SAMPLES, MotorOutput, Motors};
pub use profile::{
    EncoderConfig, ImuConfig, MotorConfig, ProfileName, SensorProfile, VibrationConfig,
};
pub use truth::{SensorTruth, TruthModel, WheelOdometry};

use crate::error::ConfigError;
use thiserror::Error;

/// A sensor or actuator configuration that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SensorError {
    /// A value breaks a rule (a negative standard deviation, a rate that is
    /// not positive).
    #[error("{field} = {value}: {rule}")]
    Invalid {
        /// Dotted path of the field inside the sensor profile, e.g.
        /// `imu.gyro_white_rad_s_sqrt_hz` or `imu.gyro_vibration[1].width_hz`.
        field: String,
        /// The value as it was given.
        value: String,
        /// The rule it breaks, in words.
        rule: String,
    },
    /// A profile name that is neither `thesis` nor `off`.
    #[error("unknown sensor profile `{name}`: expected `thesis` or `off`")]
    UnknownProfile {
        /// The name as it was given.
        name: String,
    },
    /// A profile file that is not valid TOML or does not have the profile's
    /// shape (an unknown field, a missing one, a wrong type).
    #[error("sensor profile: {message}")]
    Parse {
        /// The parser's message, with line and column.
        message: String,
    },
}

impl SensorError {
    /// An [`SensorError::Invalid`] for `field` with `value` and `rule`.
    pub(crate) fn invalid(field: impl Into<String>, value: impl ToString, rule: &str) -> Self {
        SensorError::Invalid {
            field: field.into(),
            value: value.to_string(),
            rule: rule.to_string(),
        }
    }
}

impl From<SensorError> for ConfigError {
    /// The same error in the crate's configuration error, for callers that
    /// report every config error alike; fields are prefixed with `sensors.`.
    fn from(e: SensorError) -> Self {
        match e {
            SensorError::Invalid { field, value, rule } => ConfigError::Invalid {
                field: format!("sensors.{field}"),
                value,
                rule,
            },
            SensorError::UnknownProfile { name } => ConfigError::Invalid {
                field: "sensors.profile".to_string(),
                value: name,
                rule: "the sensor profile must be `thesis` or `off`".to_string(),
            },
            SensorError::Parse { message } => ConfigError::Invalid {
                field: "sensors".to_string(),
                value: String::new(),
                rule: message,
            },
        }
    }
}
