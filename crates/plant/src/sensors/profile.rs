//! The sensors' and actuators' noise levels and dynamics as configuration,
//! with the named profiles `thesis` and `off`.
//!
//! A profile in TOML (every unit is part of its field's name; angles in
//! radians):
//!
//! ```toml
//! [imu]
//! rate_hz = 200.0                 # output rate (Sec. 5: the IMU at 200 Hz)
//! raw_rate_hz = 760.0             # the gyro's own sample rate (Sec. 5.1.2)
//! oversampling = true             # hand every raw gyro sample of a tick to the estimator
//! position_body_m = [0.0, 0.0, 0.40]
//! gyro_white_rad_s_sqrt_hz = 8.73e-5
//! gyro_bias_rad_s = [3.49e-3, -2.62e-3, 1.75e-3]
//! gyro_bias_walk_rad_s2_sqrt_hz = 5.0e-5
//! gyro_lsb_rad_s = 2.66e-4        # optional, 0 = not quantized
//! accel_white_std_m_s2 = 0.04
//! accel_bias_m_s2 = [0.03, -0.02, 0.05]   # optional, default zero
//! accel_lsb_m_s2 = 1.2e-3         # optional, 0 = not quantized
//!
//! [[imu.gyro_vibration]]          # optional, any number of components
//! centre_hz = 10.0
//! width_hz = 2.0
//! sections = 1                    # optional, 1..=4, default 1
//! std_rad_s = 0.004
//!
//! [encoder]
//! counts_per_wheel_rev = 56463.36
//! quantized = true                # optional, default true
//!
//! [motor]
//! loop_rate_hz = 200.0
//! wheel_torque_constant_nm_a = 0.923595
//! max_torque_nm = 3.75
//! current_lag_s = 5.0e-4
//! delay_samples = 1
//! current_noise_std_a = 0.02      # optional, default 0
//! ```
//!
//! # The `thesis` profile and where its numbers come from
//!
//! The thesis gives the rates (IMU at 200 Hz, gyro oversampled at 760 Hz),
//! the torque limit (3.75 N m, Eq. 4.6) and the shape of the gyro's noise
//! (Fig. 5.6: a peak near 10 Hz with the robot hanging, which Sec. 5.1.1
//! attributes to the gyro itself; Fig. 5.9: much more noise between 20 and
//! 50 Hz while balancing; Fig. 5.12: the torques peak around 37 Hz). It
//! names no IMU and prints no amplitudes, so the levels are those of an
//! MPU-6000/6050-class MEMS IMU and the vibration amplitudes are chosen to
//! be large (≈ 1.1 °/s RMS in total), as the trembling of Sec. 5.1.1 says:
//!
//! | quantity | value | why |
//! | --- | --- | --- |
//! | gyro white noise | 8.73e-5 rad/s/√Hz (0.005 °/s/√Hz) | MPU-6050 datasheet's typical rate noise density; 1.70e-3 rad/s per 760 Hz sample |
//! | gyro constant bias | (0.2, −0.15, 0.1) °/s | residual after a start-up calibration (the raw zero-rate offset is up to ±20 °/s) |
//! | gyro bias walk | 5e-5 rad/s²/√Hz | consumer MEMS rate random walk: 0.03 °/s of drift in 100 s |
//! | gyro resolution | 2.66e-4 rad/s | 16 bit at ±500 °/s (65.5 LSB per °/s) |
//! | vibration 1 | 10 Hz, 2 Hz wide, 1 section, 4e-3 rad/s RMS | the gyro's own peak of Fig. 5.6 |
//! | vibration 2 | 26 Hz, 10 Hz wide, 3 sections, 1.0e-2 rad/s | lower part of the 20-50 Hz band of Fig. 5.9 |
//! | vibration 3 | 37 Hz, 8 Hz wide, 3 sections, 1.6e-2 rad/s | the dominant peak around 37 Hz of Fig. 5.12 |
//! | vibration 4 | 45 Hz, 8 Hz wide, 3 sections, 6e-3 rad/s | upper part of the band |
//! | accelerometer white noise | 0.04 m/s² per 200 Hz sample | 400 µg/√Hz over a 100 Hz bandwidth |
//! | accelerometer bias | (0.03, −0.02, 0.05) m/s² | a few mg after calibration |
//! | accelerometer resolution | 1.2e-3 m/s² | 16 bit at ±4 g |
//! | IMU position | 0.40 m above the ball's centre on the body's axis | near the centre of mass (0.405 m); the thesis does not give it |
//! | encoder | 2048 × 27.57 = 56463.36 counts per wheel turn | a 512-line quadrature motor encoder through the gear ratio k of `config/robot.toml` |
//! | torque constant | 0.0335 N m/A × 27.57 = 0.9236 N m/A at the wheel | a 24 V brushless motor of the size of Table A.1's (240 g) |
//! | torque limit | 3.75 N m at the wheel (a 4.06 A current limit) | Eq. 4.6; the nominal torque is 1.74 N m (Fig. 4.6) |
//! | current-loop lag | 0.5 ms | a driver's current loop of ≈ 300 Hz bandwidth |
//! | transport delay | 1 loop sample (5 ms) | the torques reach the drivers over a serial link in the next loop |
//! | current measurement noise | 0.02 A | a driver's current sense |
//!
//! The `off` profile has no noise, no bias, no lag and no delay, an IMU that
//! samples the truth at its 200 Hz ticks (raw rate 200 Hz, no oversampling)
//! and the same quantized encoders.

use super::SensorError;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// The raw gyro rate over the output rate may be at most this (so that a
/// tick never holds more than [`super::imu::MAX_RAW_PER_TICK`] raw samples).
pub const MAX_OVERSAMPLING_RATIO: f64 = 16.0;

/// A named profile: `thesis` or `off` (in configs, lowercase).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileName {
    /// Realistic noise shaped like Fig. 5.6 and 5.9.
    Thesis,
    /// No noise, no bias, no lag, no delay; quantized encoders.
    Off,
}

impl ProfileName {
    /// The name used in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ProfileName::Thesis => "thesis",
            ProfileName::Off => "off",
        }
    }

    /// The profile of this name.
    pub fn profile(self) -> SensorProfile {
        match self {
            ProfileName::Thesis => SensorProfile::thesis(),
            ProfileName::Off => SensorProfile::off(),
        }
    }
}

impl FromStr for ProfileName {
    type Err = SensorError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "thesis" => Ok(ProfileName::Thesis),
            "off" => Ok(ProfileName::Off),
            other => Err(SensorError::UnknownProfile {
                name: other.to_string(),
            }),
        }
    }
}

/// Every sensor and actuator of the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorProfile {
    /// The IMU.
    pub imu: ImuConfig,
    /// The three wheel encoders.
    pub encoder: EncoderConfig,
    /// The three motors with their drivers.
    pub motor: MotorConfig,
}

/// The IMU: a 3-axis gyroscope and a 3-axis accelerometer, aligned with the
/// body frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// Output rate: one [`super::ImuSample`] per tick \[Hz\].
    pub rate_hz: f64,
    /// The gyro's own sample rate \[Hz\], at least `rate_hz` and at most
    /// [`MAX_OVERSAMPLING_RATIO`] times it. The coloured noise is shaped at
    /// this rate.
    pub raw_rate_hz: f64,
    /// Whether each sample carries every raw gyro sample of its tick (3 or 4
    /// at 760/200 Hz) for the estimator to average (Sec. 5.1.2); otherwise it
    /// carries only the latest.
    pub oversampling: bool,
    /// Where the IMU sits on the body, in the body frame, from the ball's
    /// centre \[m\].
    pub position_body_m: [f64; 3],
    /// Gyro white noise, one-sided density \[rad/s/√Hz\]; the per-sample
    /// standard deviation at the raw rate is this × √(raw_rate_hz / 2).
    pub gyro_white_rad_s_sqrt_hz: f64,
    /// Constant gyro bias per axis \[rad/s\].
    pub gyro_bias_rad_s: [f64; 3],
    /// Gyro bias random walk (rate random walk) density \[rad/s²/√Hz\], i.e.
    /// the bias's standard deviation grows as this × √t.
    pub gyro_bias_walk_rad_s2_sqrt_hz: f64,
    /// Gyro resolution \[rad/s\]; 0 = not quantized.
    #[serde(default)]
    pub gyro_lsb_rad_s: f64,
    /// Accelerometer white noise, per-sample standard deviation at `rate_hz`
    /// \[m/s²\].
    pub accel_white_std_m_s2: f64,
    /// Constant accelerometer bias per axis \[m/s²\].
    #[serde(default)]
    pub accel_bias_m_s2: [f64; 3],
    /// Accelerometer resolution \[m/s²\]; 0 = not quantized.
    #[serde(default)]
    pub accel_lsb_m_s2: f64,
    /// The gyro's coloured (vibration) noise components, added on every
    /// axis, independent between axes and components.
    #[serde(default)]
    pub gyro_vibration: Vec<VibrationConfig>,
}

fn one_section() -> usize {
    1
}

fn yes() -> bool {
    true
}

/// One coloured-noise component: white noise through a resonant band-pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationConfig {
    /// Centre frequency \[Hz\], below the raw rate's Nyquist frequency.
    pub centre_hz: f64,
    /// −3 dB width of the whole cascade \[Hz\], at least
    /// [`super::noise::MIN_WIDTH_HZ`].
    pub width_hz: f64,
    /// Number of identical second-order sections, 1 to
    /// [`super::noise::MAX_SECTIONS`]: more sections give steeper skirts
    /// (each falls off at 20 dB per decade).
    #[serde(default = "one_section")]
    pub sections: usize,
    /// Standard deviation of this component on each axis \[rad/s\].
    pub std_rad_s: f64,
}

/// The wheel encoders (one per wheel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Counts per revolution of the wheel (the motor encoder's counts per
    /// motor turn times the gear ratio; need not be an integer).
    pub counts_per_wheel_rev: f64,
    /// Whether the angle is quantized to whole counts (default); if not, the
    /// reading's angle is exact (its counts are still whole).
    #[serde(default = "yes")]
    pub quantized: bool,
}

/// The three motors with their current-controlled drivers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorConfig {
    /// The rate at which commands arrive, one per [`super::Motors::step`]
    /// \[Hz\].
    pub loop_rate_hz: f64,
    /// Torque constant at the wheel: the motor's torque constant times the
    /// gear ratio \[N m/A\].
    pub wheel_torque_constant_nm_a: f64,
    /// The wheel torque at the driver's current limit \[N m\] (the current
    /// limit is this / `wheel_torque_constant_nm_a`).
    pub max_torque_nm: f64,
    /// Time constant of the current loop \[s\]; 0 = none.
    pub current_lag_s: f64,
    /// Transport delay in whole loop samples, at most
    /// [`super::MAX_DELAY_SAMPLES`].
    pub delay_samples: usize,
    /// Standard deviation of the measured current \[A\].
    #[serde(default)]
    pub current_noise_std_a: f64,
}

fn check_positive(field: &str, v: f64, what: &str) -> Result<(), SensorError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SensorError::invalid(
            field,
            v,
            &format!("{what} must be positive and finite"),
        ))
    }
}

fn check_non_negative(field: &str, v: f64, what: &str) -> Result<(), SensorError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SensorError::invalid(
            field,
            v,
            &format!("{what} must be zero or positive and finite"),
        ))
    }
}

fn check_finite3(field: &str, v: &[f64; 3], what: &str) -> Result<(), SensorError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SensorError::invalid(
            field,
            format!("{v:?}"),
            &format!("{what} must be finite"),
        ))
    }
}

impl VibrationConfig {
    /// Checks every rule for a component at `path` (e.g.
    /// `imu.gyro_vibration[0]`) shaped at `sample_rate_hz`.
    pub fn validate(&self, path: &str, sample_rate_hz: f64) -> Result<(), SensorError> {
        let nyquist = sample_rate_hz / 2.0;
        if !(self.centre_hz.is_finite() && self.centre_hz > 0.0 && self.centre_hz < nyquist) {
            return Err(SensorError::invalid(
                format!("{path}.centre_hz"),
                self.centre_hz,
                &format!(
                    "the centre frequency must lie strictly between 0 and the raw rate's Nyquist frequency ({nyquist} Hz)"
                ),
            ));
        }
        if !(self.width_hz.is_finite() && self.width_hz >= super::noise::MIN_WIDTH_HZ) {
            return Err(SensorError::invalid(
                format!("{path}.width_hz"),
                self.width_hz,
                &format!(
                    "the width must be finite and at least {} Hz",
                    super::noise::MIN_WIDTH_HZ
                ),
            ));
        }
        if !(1..=super::noise::MAX_SECTIONS).contains(&self.sections) {
            return Err(SensorError::invalid(
                format!("{path}.sections"),
                self.sections,
                &format!(
                    "the number of sections must be 1 to {}",
                    super::noise::MAX_SECTIONS
                ),
            ));
        }
        check_non_negative(
            &format!("{path}.std_rad_s"),
            self.std_rad_s,
            "a standard deviation",
        )
    }
}

impl ImuConfig {
    /// Checks every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), SensorError> {
        check_positive("imu.rate_hz", self.rate_hz, "a rate")?;
        check_positive("imu.raw_rate_hz", self.raw_rate_hz, "a rate")?;
        let ratio = self.raw_rate_hz / self.rate_hz;
        if !(1.0..=MAX_OVERSAMPLING_RATIO).contains(&ratio) {
            return Err(SensorError::invalid(
                "imu.raw_rate_hz",
                self.raw_rate_hz,
                &format!(
                    "the raw rate must be 1 to {MAX_OVERSAMPLING_RATIO} times imu.rate_hz ({} Hz)",
                    self.rate_hz
                ),
            ));
        }
        check_finite3(
            "imu.position_body_m",
            &self.position_body_m,
            "the IMU's position",
        )?;
        check_non_negative(
            "imu.gyro_white_rad_s_sqrt_hz",
            self.gyro_white_rad_s_sqrt_hz,
            "a noise density",
        )?;
        check_finite3("imu.gyro_bias_rad_s", &self.gyro_bias_rad_s, "a bias")?;
        check_non_negative(
            "imu.gyro_bias_walk_rad_s2_sqrt_hz",
            self.gyro_bias_walk_rad_s2_sqrt_hz,
            "a random-walk density",
        )?;
        check_non_negative("imu.gyro_lsb_rad_s", self.gyro_lsb_rad_s, "a resolution")?;
        check_non_negative(
            "imu.accel_white_std_m_s2",
            self.accel_white_std_m_s2,
            "a standard deviation",
        )?;
        check_finite3("imu.accel_bias_m_s2", &self.accel_bias_m_s2, "a bias")?;
        check_non_negative("imu.accel_lsb_m_s2", self.accel_lsb_m_s2, "a resolution")?;
        for (i, v) in self.gyro_vibration.iter().enumerate() {
            v.validate(&format!("imu.gyro_vibration[{i}]"), self.raw_rate_hz)?;
        }
        Ok(())
    }
}

impl EncoderConfig {
    /// Checks every rule.
    pub fn validate(&self) -> Result<(), SensorError> {
        check_positive(
            "encoder.counts_per_wheel_rev",
            self.counts_per_wheel_rev,
            "the counts per revolution",
        )
    }
}

impl MotorConfig {
    /// Checks every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), SensorError> {
        check_positive("motor.loop_rate_hz", self.loop_rate_hz, "a rate")?;
        check_positive(
            "motor.wheel_torque_constant_nm_a",
            self.wheel_torque_constant_nm_a,
            "a torque constant",
        )?;
        check_positive("motor.max_torque_nm", self.max_torque_nm, "a torque limit")?;
        check_non_negative("motor.current_lag_s", self.current_lag_s, "a time constant")?;
        if self.delay_samples > super::MAX_DELAY_SAMPLES {
            return Err(SensorError::invalid(
                "motor.delay_samples",
                self.delay_samples,
                &format!(
                    "the delay may be at most {} samples",
                    super::MAX_DELAY_SAMPLES
                ),
            ));
        }
        check_non_negative(
            "motor.current_noise_std_a",
            self.current_noise_std_a,
            "a standard deviation",
        )
    }
}

/// The motor encoder's counts per motor turn in the `thesis` profile (a
/// 512-line quadrature encoder).
pub const THESIS_ENCODER_COUNTS_PER_MOTOR_REV: f64 = 2048.0;
/// The gear ratio k the `thesis` profile assumes (`config/robot.toml`).
pub const THESIS_GEAR_RATIO: f64 = 27.57;
/// The motor's torque constant in the `thesis` profile \[N m/A\].
pub const THESIS_MOTOR_TORQUE_CONSTANT_NM_A: f64 = 0.0335;
/// The maximum wheel torque (Eq. 4.6) \[N m\].
pub const THESIS_MAX_TORQUE_NM: f64 = 3.75;

impl SensorProfile {
    /// Realistic noise shaped like Fig. 5.6 and 5.9 (the numbers and their
    /// reasons are in the module's documentation).
    pub fn thesis() -> Self {
        let deg = |d: f64| d.to_radians();
        let vib =
            |centre_hz: f64, width_hz: f64, sections: usize, std_rad_s: f64| VibrationConfig {
                centre_hz,
                width_hz,
                sections,
                std_rad_s,
            };
        Self {
            imu: ImuConfig {
                rate_hz: 200.0,
                raw_rate_hz: 760.0,
                oversampling: true,
                position_body_m: [0.0, 0.0, 0.40],
                gyro_white_rad_s_sqrt_hz: deg(0.005),
                gyro_bias_rad_s: [deg(0.2), deg(-0.15), deg(0.1)],
                gyro_bias_walk_rad_s2_sqrt_hz: 5.0e-5,
                gyro_lsb_rad_s: deg(1.0 / 65.5),
                accel_white_std_m_s2: 0.04,
                accel_bias_m_s2: [0.03, -0.02, 0.05],
                accel_lsb_m_s2: 4.0 * 9.81 / 32768.0,
                gyro_vibration: vec![
                    vib(10.0, 2.0, 1, 4.0e-3),
                    vib(26.0, 10.0, 3, 1.0e-2),
                    vib(37.0, 8.0, 3, 1.6e-2),
                    vib(45.0, 8.0, 3, 6.0e-3),
                ],
            },
            encoder: EncoderConfig {
                counts_per_wheel_rev: THESIS_ENCODER_COUNTS_PER_MOTOR_REV * THESIS_GEAR_RATIO,
                quantized: true,
            },
            motor: MotorConfig {
                loop_rate_hz: 200.0,
                wheel_torque_constant_nm_a: THESIS_MOTOR_TORQUE_CONSTANT_NM_A * THESIS_GEAR_RATIO,
                max_torque_nm: THESIS_MAX_TORQUE_NM,
                current_lag_s: 5.0e-4,
                delay_samples: 1,
                current_noise_std_a: 0.02,
            },
        }
    }

    /// No noise, no bias, no lag, no delay: the IMU samples the truth at its
    /// ticks, the motors apply the (limited) command at once; the encoders
    /// are still quantized.
    pub fn off() -> Self {
        let thesis = Self::thesis();
        Self {
            imu: ImuConfig {
                rate_hz: 200.0,
                raw_rate_hz: 200.0,
                oversampling: false,
                position_body_m: thesis.imu.position_body_m,
                gyro_white_rad_s_sqrt_hz: 0.0,
                gyro_bias_rad_s: [0.0; 3],
                gyro_bias_walk_rad_s2_sqrt_hz: 0.0,
                gyro_lsb_rad_s: 0.0,
                accel_white_std_m_s2: 0.0,
                accel_bias_m_s2: [0.0; 3],
                accel_lsb_m_s2: 0.0,
                gyro_vibration: Vec::new(),
            },
            encoder: thesis.encoder,
            motor: MotorConfig {
                current_lag_s: 0.0,
                delay_samples: 0,
                current_noise_std_a: 0.0,
                ..thesis.motor
            },
        }
    }

    /// The profile called `name` (`thesis` or `off`).
    pub fn named(name: &str) -> Result<Self, SensorError> {
        Ok(name.parse::<ProfileName>()?.profile())
    }

    /// A profile from TOML text (the shape in the module's documentation),
    /// validated.
    pub fn from_toml_str(text: &str) -> Result<Self, SensorError> {
        let p: Self = toml::from_str(text).map_err(|e| SensorError::Parse {
            message: e.to_string(),
        })?;
        p.validate()?;
        Ok(p)
    }

    /// The profile as TOML text.
    pub fn to_toml_string(&self) -> Result<String, SensorError> {
        toml::to_string(self).map_err(|e| SensorError::Parse {
            message: e.to_string(),
        })
    }

    /// Checks every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), SensorError> {
        self.imu.validate()?;
        self.encoder.validate()?;
        self.motor.validate()
    }
}
