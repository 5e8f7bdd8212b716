//! The log's header: everything `bbr replay` needs to rebuild the loop the
//! daemon ran, as one MCAP metadata record ([`HEADER_METADATA`]) written
//! before the first chunk.
//!
//! | key | value |
//! | --- | --- |
//! | `format` | [`LOG_FORMAT`] |
//! | `bbr_version` | the version of the `bbr` that wrote the log |
//! | `started_utc` | the wall-clock start, ISO 8601 (information only) |
//! | `command` | the command line or a description of the run (information only) |
//! | `config_origin` | the configuration's file (or the embedded config's name) |
//! | `config_toml` | the configuration's text as used |
//! | `kinematics` | the model's kinematics (`physical`, `thesis`) |
//! | `sensor_profile_toml` | the sensor profile the estimators were set up with |
//! | `choices` | the loop's choices (JSON: controller, estimator, filter, allocation, LQR gains) |
//! | `loop_rate_hz` | the loop rate \[Hz\] (also in the config's `[lqr]`) |
//! | `clock` | `wall` (the robot, `bbr run --virtual`) or `simulated` (`bbr sim`: the loop's time from 0, and no wall-clock start, so that a run's log is a pure function of its inputs) |
//! | `seed` | the simulated sensors' noise seed (`none` on the robot) |

use bbr_core::control::AllocationMethod;
use bbr_plant::Kinematics;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::settings::SisoDesignKind;
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::{SystemTime, UNIX_EPOCH};

/// The name of the header's metadata record.
pub const HEADER_METADATA: &str = "bbr.header";
/// The name of the metadata record written at the end (the log's counts).
pub const STATS_METADATA: &str = "bbr.log_stats";
/// The header's `format` value: this layout of channels and header.
pub const LOG_FORMAT: &str = "bbr-log 2";

/// A header key missing or unreadable.
#[derive(Debug, thiserror::Error)]
pub enum HeaderError {
    /// A key is missing.
    #[error("the header has no `{key}`")]
    Missing {
        /// The key.
        key: &'static str,
    },
    /// A key's value cannot be read.
    #[error("the header's `{key}` is invalid: {message}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Which clock the run's times are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogClock {
    /// The machine's clock (the robot, `bbr run --virtual`).
    Wall,
    /// Simulated time from 0 (`bbr sim`).
    Simulated,
}

impl LogClock {
    /// Its name in the header.
    pub fn name(self) -> &'static str {
        match self {
            LogClock::Wall => "wall",
            LogClock::Simulated => "simulated",
        }
    }
}

/// What the log's header records of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogHeader {
    /// Which clock the run's times are on.
    pub clock: LogClock,
    /// The simulated sensors' noise seed (none on the robot).
    pub seed: Option<u64>,
    /// The `bbr` version that wrote the log.
    pub bbr_version: String,
    /// The wall-clock start (ISO 8601, UTC); information only.
    pub started_utc: String,
    /// The command line or a description of the run; information only.
    pub command: String,
    /// Where the configuration came from (a file, or the embedded config's name).
    pub config_origin: String,
    /// The configuration's text as used (`bbr replay` parses it again).
    pub config_toml: String,
    /// The model's kinematics (the controller is designed on that model).
    pub kinematics: Kinematics,
    /// The sensor profile the estimators were set up with.
    pub sensor_profile: SensorProfile,
    /// The loop's choices (the controller at the start; switches are in
    /// the records).
    pub choices: LoopChoices,
    /// The loop rate \[Hz\].
    pub loop_rate_hz: f64,
}

/// [`LoopChoices`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ChoicesJson {
    controller: ControllerKind,
    /// The SISO cascade; a log from before the field ran the thesis's.
    #[serde(default = "thesis_siso")]
    siso_design: SisoDesignKind,
    estimator: EstimatorKind,
    torque_filter: bool,
    average_gyro: bool,
    /// The discrete LQR gains (3 rows of 10), when given from a file.
    lqr_gains: Option<Vec<[f64; 10]>>,
    flip_lqr_sign: bool,
    lqr_feedforward: bool,
    /// `clip` or `qp`.
    allocation: String,
    /// The QP's yaw weight (dimensionless), for `qp`.
    allocation_yaw_weight: Option<f64>,
    /// The motors' limit \[N m\].
    max_torque_nm: f64,
    /// The calibration's torque scales (a log from before them: none).
    #[serde(default = "unit_scales")]
    torque_scale: [f64; 3],
    /// The calibration's IMU level offset \[rad\].
    #[serde(default)]
    imu_level_offset_rad: [f64; 2],
}

fn unit_scales() -> [f64; 3] {
    [1.0; 3]
}

fn thesis_siso() -> SisoDesignKind {
    SisoDesignKind::Thesis
}

impl From<&LoopChoices> for ChoicesJson {
    fn from(c: &LoopChoices) -> Self {
        Self {
            controller: c.controller,
            siso_design: c.siso_design,
            estimator: c.estimator,
            torque_filter: c.torque_filter,
            average_gyro: c.average_gyro,
            lqr_gains: c
                .lqr_gains
                .map(|k| (0..3).map(|r| std::array::from_fn(|j| k[(r, j)])).collect()),
            flip_lqr_sign: c.flip_lqr_sign,
            lqr_feedforward: c.lqr_feedforward,
            allocation: c.allocation.name().to_string(),
            allocation_yaw_weight: match c.allocation {
                AllocationMethod::Clip => None,
                AllocationMethod::Qp { yaw_weight } => Some(yaw_weight),
            },
            max_torque_nm: c.max_torque_nm,
            torque_scale: c.calibration.torque_scale,
            imu_level_offset_rad: c.calibration.imu_level_offset_rad,
        }
    }
}

impl ChoicesJson {
    fn into_choices(self) -> Result<LoopChoices, String> {
        let lqr_gains = match self.lqr_gains {
            None => None,
            Some(rows) => {
                if rows.len() != 3 {
                    return Err(format!("lqr_gains has {} rows, not 3", rows.len()));
                }
                Some(SMatrix::<f64, 3, 10>::from_fn(|r, j| rows[r][j]))
            }
        };
        let allocation = match (self.allocation.as_str(), self.allocation_yaw_weight) {
            ("clip", _) => AllocationMethod::Clip,
            ("qp", Some(yaw_weight)) => AllocationMethod::Qp { yaw_weight },
            ("qp", None) => return Err("allocation qp without allocation_yaw_weight".into()),
            (other, _) => return Err(format!("unknown allocation {other:?}")),
        };
        Ok(LoopChoices {
            controller: self.controller,
            siso_design: self.siso_design,
            estimator: self.estimator,
            torque_filter: self.torque_filter,
            average_gyro: self.average_gyro,
            lqr_gains,
            flip_lqr_sign: self.flip_lqr_sign,
            lqr_feedforward: self.lqr_feedforward,
            allocation,
            max_torque_nm: self.max_torque_nm,
            calibration: bbr_robot::calibration::Calibration {
                torque_scale: self.torque_scale,
                imu_level_offset_rad: self.imu_level_offset_rad,
            },
            // The MPC's settings are the config's `[mpc]`, in the header's
            // config.
            ..LoopChoices::default()
        })
    }
}

/// `t` as ISO 8601 in UTC with milliseconds, e.g. `2026-12-13T08:10:25.123Z`.
pub fn iso8601_utc(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Days to the civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        d.subsec_millis()
    )
}

impl LogHeader {
    /// A header for a simulated run (`bbr sim`): no wall-clock start, so
    /// that the log is a pure function of the run's inputs.
    pub fn simulated(mut self, seed: u64) -> Self {
        self.clock = LogClock::Simulated;
        self.started_utc = "none (simulated clock)".into();
        self.seed = Some(seed);
        self
    }

    /// A header for a run starting now, with this build's version.
    pub fn new(
        command: String,
        config_origin: String,
        config_toml: String,
        kinematics: Kinematics,
        sensor_profile: SensorProfile,
        choices: LoopChoices,
        loop_rate_hz: f64,
    ) -> Self {
        Self {
            clock: LogClock::Wall,
            seed: None,
            bbr_version: env!("CARGO_PKG_VERSION").to_string(),
            started_utc: iso8601_utc(SystemTime::now()),
            command,
            config_origin,
            config_toml,
            kinematics,
            sensor_profile,
            choices,
            loop_rate_hz,
        }
    }

    /// The header as the metadata record's map.
    pub fn to_metadata(&self) -> Result<BTreeMap<String, String>, HeaderError> {
        let invalid = |key: &'static str| move |e: String| HeaderError::Invalid { key, message: e };
        let profile = self
            .sensor_profile
            .to_toml_string()
            .map_err(|e| invalid("sensor_profile_toml")(e.to_string()))?;
        let choices = serde_json::to_string(&ChoicesJson::from(&self.choices))
            .map_err(|e| invalid("choices")(e.to_string()))?;
        let kinematics = serde_json::to_value(self.kinematics)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .ok_or_else(|| invalid("kinematics")("not a name".into()))?;
        Ok([
            ("format", LOG_FORMAT.to_string()),
            ("bbr_version", self.bbr_version.clone()),
            ("started_utc", self.started_utc.clone()),
            ("command", self.command.clone()),
            ("config_origin", self.config_origin.clone()),
            ("config_toml", self.config_toml.clone()),
            ("kinematics", kinematics),
            ("sensor_profile_toml", profile),
            ("choices", choices),
            // `{:?}` is the shortest text that parses back to the same f64.
            ("loop_rate_hz", format!("{:?}", self.loop_rate_hz)),
            ("clock", self.clock.name().to_string()),
            (
                "seed",
                self.seed.map_or("none".to_string(), |s| s.to_string()),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect())
    }

    /// The header from the metadata record's map.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, HeaderError> {
        let get = |key: &'static str| m.get(key).ok_or(HeaderError::Missing { key });
        let invalid = |key: &'static str, message: String| HeaderError::Invalid { key, message };
        let format = get("format")?;
        if format != LOG_FORMAT {
            return Err(invalid(
                "format",
                format!("{format:?}, this bbr reads {LOG_FORMAT:?}"),
            ));
        }
        let kinematics: Kinematics =
            serde_json::from_value(serde_json::Value::String(get("kinematics")?.clone()))
                .map_err(|e| invalid("kinematics", e.to_string()))?;
        let sensor_profile = SensorProfile::from_toml_str(get("sensor_profile_toml")?)
            .map_err(|e| invalid("sensor_profile_toml", e.to_string()))?;
        let choices: ChoicesJson =
            serde_json::from_str(get("choices")?).map_err(|e| invalid("choices", e.to_string()))?;
        let choices = choices.into_choices().map_err(|e| invalid("choices", e))?;
        let rate = get("loop_rate_hz")?;
        let loop_rate_hz = rate
            .parse::<f64>()
            .map_err(|e| invalid("loop_rate_hz", format!("{rate:?}: {e}")))?;
        let clock = match get("clock")?.as_str() {
            "wall" => LogClock::Wall,
            "simulated" => LogClock::Simulated,
            other => {
                return Err(invalid(
                    "clock",
                    format!("{other:?} is not wall or simulated"),
                ));
            }
        };
        let seed = match get("seed")?.as_str() {
            "none" => None,
            s => Some(
                s.parse::<u64>()
                    .map_err(|e| invalid("seed", format!("{s:?}: {e}")))?,
            ),
        };
        Ok(Self {
            clock,
            seed,
            bbr_version: get("bbr_version")?.clone(),
            started_utc: get("started_utc")?.clone(),
            command: get("command")?.clone(),
            config_origin: get("config_origin")?.clone(),
            config_toml: get("config_toml")?.clone(),
            kinematics,
            sensor_profile,
            choices,
            loop_rate_hz,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const EMBEDDED_CONFIG: &str = include_str!("../../../config/robot.toml");

    fn header(choices: LoopChoices) -> LogHeader {
        LogHeader::new(
            "bbr run --test".into(),
            "<embedded>".into(),
            EMBEDDED_CONFIG.into(),
            Kinematics::Thesis,
            SensorProfile::thesis(),
            choices,
            200.0,
        )
    }

    #[test]
    fn the_header_round_trips_through_metadata() {
        let mut k = SMatrix::<f64, 3, 10>::zeros();
        for (i, v) in k.iter_mut().enumerate() {
            *v = (i as f64 + 0.1) / 3.0 * if i % 2 == 0 { 1.0 } else { -1e-7 };
        }
        for choices in [
            LoopChoices::default(),
            LoopChoices {
                controller: ControllerKind::Siso,
                siso_design: SisoDesignKind::Thesis,
                estimator: EstimatorKind::Kalman,
                torque_filter: true,
                average_gyro: false,
                lqr_gains: Some(k),
                flip_lqr_sign: true,
                lqr_feedforward: false,
                allocation: AllocationMethod::Qp {
                    yaw_weight: 1.0 / 3.0,
                },
                ..LoopChoices::default()
            },
        ] {
            let h = header(choices);
            let back = LogHeader::from_metadata(&h.to_metadata().unwrap()).unwrap();
            assert_eq!(back, h);
        }
    }

    #[test]
    fn a_missing_or_bad_key_is_named() {
        let h = header(LoopChoices::default());
        let mut m = h.to_metadata().unwrap();
        m.remove("choices");
        let e = LogHeader::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("`choices`"), "{e}");
        let mut m = h.to_metadata().unwrap();
        m.insert("format".into(), "something else".into());
        let e = LogHeader::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("`format`"), "{e}");
    }

    #[test]
    fn iso8601_of_known_instants() {
        let at = |s: u64, ms: u64| {
            iso8601_utc(UNIX_EPOCH + std::time::Duration::from_millis(s * 1000 + ms))
        };
        assert_eq!(at(0, 0), "1970-01-01T00:00:00.000Z");
        // 2000-02-29 12:34:56 UTC (a leap day).
        assert_eq!(at(951_827_696, 7), "2000-02-29T12:34:56.007Z");
        assert_eq!(at(1_797_149_425, 999), "2026-12-13T08:10:25.999Z");
    }
}
