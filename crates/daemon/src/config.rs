//! The configuration file (`config/robot.toml`): its sections, loading, and
//! errors that name the file, the field and the rule.

use crate::daemon_config::{LoggingSection, RealtimeSection, TelemetrySection};
use bbr_plant::{ConfigError, ModelConfig, RobotConfig, RobotParams};
use bbr_robot::lqr_design::LqrConfig;
use bbr_robot::settings::{ControllerSection, MotorsSection, ReferenceConfig, SafetySection};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The shipped configuration, embedded in the binary: what `bbr` uses when no
/// `--config` is given.
pub const EMBEDDED_CONFIG: &str = include_str!("../../../config/robot.toml");

/// The name the embedded configuration goes by in messages.
pub const EMBEDDED_NAME: &str = "<embedded config/robot.toml>";

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[robot]`: the physical robot.
    pub robot: RobotConfig,
    /// `[model]`: modelling choices.
    #[serde(default)]
    pub model: ModelConfig,
    /// `[motors]`: the motors' limits.
    #[serde(default)]
    pub motors: MotorsSection,
    /// `[lqr]`: the LQR design's weights and rate.
    #[serde(default)]
    pub lqr: LqrConfig,
    /// `[reference]`: the reference generator's limits.
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// `[mpc]`: the model-predictive position controller (`--controller mpc`).
    #[serde(default)]
    pub mpc: bbr_robot::mpc::MpcConfig,
    /// `[plant]`: the effects the thesis's model leaves out, for the
    /// simulated robot (`bbr sim`, `bbr run --virtual`); all off by default.
    #[serde(default)]
    pub plant: bbr_plant::effects::PlantEffects,
    /// `[serial]`: the robot's serial links (`bbr run`), as `bbr_io::IoConfig`
    /// (`[serial.imu]`, `[serial.motors]`); absent in simulation.
    #[serde(default)]
    pub serial: Option<bbr_io::config::IoConfig>,
    /// `[controller]`: the daemon's controller, estimator and gains file.
    #[serde(default)]
    pub controller: ControllerSection,
    /// `[safety]`: the safety state machine's limits.
    #[serde(default)]
    pub safety: SafetySection,
    /// `[realtime]`: the loop thread's scheduling.
    #[serde(default)]
    pub realtime: RealtimeSection,
    /// `[logging]`: the MCAP log.
    #[serde(default)]
    pub logging: LoggingSection,
    /// `[telemetry]`: shared-memory telemetry and commands.
    #[serde(default)]
    pub telemetry: TelemetrySection,
    /// `[excite]`: the test signal of `--excite SECONDS` (for `bbr identify`).
    #[serde(default)]
    pub excite: bbr_core::excitation::ExcitationSettings,
}

/// A configuration that cannot be used.
#[derive(Debug, Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read config file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML or does not have the expected shape.
    #[error("{origin}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        origin: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What is wrong (an unknown key, a missing field, a syntax error).
        message: String,
    },
    /// A value of the `[lqr]` section breaks a rule.
    #[error("{origin}: {error}")]
    InvalidLqr {
        /// The file.
        origin: String,
        /// The field and the rule.
        error: bbr_robot::lqr_design::LqrConfigError,
    },
    /// A value of the `[mpc]` section breaks a rule.
    #[error("{origin}: {error}")]
    InvalidMpc {
        /// The file.
        origin: String,
        /// The field and the rule.
        error: bbr_robot::mpc::MpcConfigError,
    },
    /// A value of the `[serial]` section breaks a rule.
    #[error("{origin}: serial.{error}")]
    InvalidSerial {
        /// The file.
        origin: String,
        /// The field (below `serial.`) and the rule.
        error: bbr_io::error::ConfigError,
    },
    /// A value of the `[excite]` section breaks a rule.
    #[error("{origin}: {error}")]
    InvalidExcite {
        /// The file.
        origin: String,
        /// The field and the rule.
        error: bbr_core::excitation::ExcitationError,
    },
    /// A value breaks a rule.
    #[error("{origin}: {error}")]
    Invalid {
        /// The file.
        origin: String,
        /// The field and the rule.
        error: ConfigError,
    },
}

/// 1-based line and column of a byte offset in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |i| before.len() - i - 1)
        + 1;
    (line, column)
}

impl Config {
    /// Parses and validates a configuration; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, LoadError> {
        let mut config: Config = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map_or((1, 1), |span| line_column(text, span.start));
            LoadError::Parse {
                origin: origin.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        config.robot_params().map_err(|error| LoadError::Invalid {
            origin: origin.to_string(),
            error,
        })?;
        config
            .motors
            .validate()
            .map_err(|error| LoadError::Invalid {
                origin: origin.to_string(),
                error,
            })?;
        config
            .apply_motor_limit(text)
            .map_err(|error| LoadError::Invalid {
                origin: origin.to_string(),
                error,
            })?;
        if let Some(serial) = &config.serial {
            serial
                .validate()
                .map_err(|error| LoadError::InvalidSerial {
                    origin: origin.to_string(),
                    error,
                })?;
        }
        config
            .lqr
            .validate()
            .map_err(|error| LoadError::InvalidLqr {
                origin: origin.to_string(),
                error,
            })?;
        config
            .reference
            .limits()
            .map_err(|error| LoadError::Invalid {
                origin: origin.to_string(),
                error,
            })?;
        config
            .plant
            .validate()
            .and_then(|()| config.controller.validate())
            .and_then(|()| config.safety.validate())
            .and_then(|()| config.realtime.validate())
            .and_then(|()| config.logging.validate())
            .and_then(|()| config.telemetry.validate())
            .map_err(|error| LoadError::Invalid {
                origin: origin.to_string(),
                error,
            })?;
        config
            .slip_limit_above_the_encoders_counts()
            .map_err(|error| LoadError::Invalid {
                origin: origin.to_string(),
                error,
            })?;
        config
            .mpc
            .validate(config.lqr.loop_rate_hz)
            .map_err(|error| LoadError::InvalidMpc {
                origin: origin.to_string(),
                error,
            })?;
        config
            .excite
            .validate(config.motors.max_torque_nm, config.lqr.loop_rate_hz)
            .map_err(|error| LoadError::InvalidExcite {
                origin: origin.to_string(),
                error,
            })?;
        Ok(config)
    }

    /// The slip detector's acceleration limit against the motor board's
    /// encoders ([`encoder_counts_accel_rad_s2`]): a limit below what the
    /// counts alone make fires on them (at 200 Hz: encoders under
    /// about 1005 counts a turn with the default 500 rad/s²). Encoders
    /// given in turns (ODrive) are not counted.
    fn slip_limit_above_the_encoders_counts(&self) -> Result<(), bbr_plant::ConfigError> {
        let Some(bbr_io::config::IoConfig {
            motors: bbr_io::config::MotorsConfig::Board(board),
            ..
        }) = &self.serial
        else {
            return Ok(());
        };
        let rate_hz = self.lqr.loop_rate_hz;
        let counts_rad_s2 = encoder_counts_accel_rad_s2(board.counts_per_rev, rate_hz);
        let limit = self.safety.slip_accel_limit_rad_s2;
        if limit < counts_rad_s2 {
            return Err(bbr_plant::ConfigError::Invalid {
                field: "safety.slip_accel_limit_rad_s2".into(),
                value: limit.to_string(),
                rule: format!(
                    "must be at least {counts_rad_s2:.0} rad/s^2: serial.motors.board.counts_per_rev = {} at {rate_hz} Hz reads a steadily turning wheel's acceleration {counts_rad_s2:.0} rad/s^2 off (two counts a tick squared), so the slip detector would fire on the counts",
                    board.counts_per_rev
                ),
            });
        }
        Ok(())
    }

    /// The `[excite]` test signal for `seconds` (`--excite`), within the
    /// motors' limit and the loop's rate.
    pub fn excitation(
        &self,
        seconds: f64,
    ) -> Result<bbr_core::excitation::Excitation, bbr_core::excitation::ExcitationError> {
        bbr_core::excitation::Excitation::new(
            &self.excite,
            seconds,
            self.motors.max_torque_nm,
            self.lqr.loop_rate_hz,
        )
    }

    /// Reads, parses and validates a configuration file.
    pub fn load(path: &Path) -> Result<Self, LoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The file at `path`, or the embedded default when `None`.
    pub fn load_or_embedded(path: Option<&Path>) -> Result<Self, LoadError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME),
        }
    }

    /// Takes `[motors] max_torque_nm` for the torque bounds the file does
    /// not set itself (`[lqr] max_torque_nm`, Bryson's weight; `[mpc]
    /// torque_limit_nm`), and refuses an MPC bound beyond the motors'.
    fn apply_motor_limit(&mut self, text: &str) -> Result<(), ConfigError> {
        let limit = self.motors.max_torque_nm;
        let table: toml::Table = toml::from_str(text).unwrap_or_default();
        let given = |section: &str, key: &str| {
            table
                .get(section)
                .and_then(|s| s.as_table())
                .is_some_and(|s| s.contains_key(key))
        };
        if !given("lqr", "max_torque_nm") {
            self.lqr.max_torque_nm = limit;
        }
        if !given("mpc", "torque_limit_nm") {
            self.mpc.torque_limit_nm = limit;
        } else if self.mpc.torque_limit_nm > limit {
            return Err(ConfigError::Invalid {
                field: "mpc.torque_limit_nm".into(),
                value: format!("{}", self.mpc.torque_limit_nm),
                rule: format!("must not exceed [motors] max_torque_nm = {limit} N m"),
            });
        }
        Ok(())
    }

    /// The derived parameters of the robot.
    pub fn robot_params(&self) -> Result<RobotParams, ConfigError> {
        RobotParams::from_config(&self.robot)
    }
}

/// How far off a wheel's acceleration is read from encoders of
/// `counts_per_rev` at `rate_hz` \[rad/s²\]: an angle read to a count is off
/// by up to half a count, so a second difference by up to two counts a
/// tick squared, `4π / (counts_per_rev T²)`. The slip detector's limit must
/// be above it, or it fires on the counts.
pub fn encoder_counts_accel_rad_s2(counts_per_rev: u32, rate_hz: f64) -> f64 {
    4.0 * std::f64::consts::PI / f64::from(counts_per_rev.max(1)) * rate_hz * rate_hz
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
    }

    #[test]
    fn the_embedded_config_is_the_thesis_robot() {
        let c = Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap();
        assert_eq!(c.robot, RobotConfig::thesis());
        assert_eq!(c.model, ModelConfig::default());
        assert_eq!(c.lqr, LqrConfig::default());
        assert_eq!(c.mpc, bbr_robot::mpc::MpcConfig::default());
    }

    #[test]
    fn mpc_errors_name_the_field() {
        for (from, to, field) in [
            (
                "horizon_steps = 50",
                "horizon_steps = 129",
                "mpc.horizon_steps",
            ),
            (
                "rate_hz = 50.0",
                "rate_hz = 50.0\nrate_typo = 1.0",
                "rate_typo",
            ),
            (
                "tilt_margin_deg = 0.5",
                "tilt_margin_deg = 20.0",
                "mpc.tilt_margin_deg",
            ),
            (
                "horizon_steps = 50",
                "horizon_steps = 5",
                "mpc.max_plan_age_s",
            ),
            ("step_s = 0.02", "step_s = -0.02", "mpc.step_s"),
        ] {
            let text = EMBEDDED_CONFIG.replace(from, to);
            assert_ne!(text, EMBEDDED_CONFIG, "{from}");
            let e = Config::from_toml(&text, "robot.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{to}: {e}");
        }
    }
}
