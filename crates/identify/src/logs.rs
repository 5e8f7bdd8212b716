//! From logs to an identification: the belief (the config the logs were
//! recorded with, or the one given), the check that every log is of that
//! robot, the balancing runs of all of them, and the fit.

use crate::data::{LogData, Segment, read_log};
use crate::error::IdentifyError;
use crate::fit::{FitSettings, Identification, fit};
use crate::model::{Belief, gyro_sample_fraction};
use crate::params::{ParamValues, nominal_values};
use bbr_log::LogFile;
use bbr_plant::{ModelConfig, RobotConfig, RobotParams};
use bbr_robot::settings::{ControllerSection, MotorsSection};
use serde::Deserialize;

/// The sections of a config the identification believes.
#[derive(Debug, Clone, Deserialize)]
struct BeliefSections {
    robot: RobotConfig,
    #[serde(default)]
    model: ModelConfig,
    #[serde(default)]
    motors: MotorsSection,
    #[serde(default)]
    controller: ControllerSection,
}

/// The config the identification starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct BeliefConfig {
    /// Where it came from (a file, or the first log's header).
    pub origin: String,
    /// Its text (what `--out` edits).
    pub text: String,
}

/// What `bbr identify` found.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The fit.
    pub identification: Identification,
    /// The config it started from.
    pub belief: BeliefConfig,
    /// The nominal values (the belief's).
    pub nominal: ParamValues,
    /// Balancing seconds used, per log.
    pub seconds_per_log: Vec<f64>,
    /// What the user should know besides the fit's warnings (a fault that
    /// cut a log short).
    pub notes: Vec<String>,
}

/// The `[robot]` table of a config text, for comparing two robots.
fn robot_table(text: &str) -> Option<toml::Table> {
    let t: toml::Table = toml::from_str(text).ok()?;
    t.get("robot")?.as_table().cloned()
}

/// The keys in which two `[robot]` tables differ, with both values.
fn differences(a: &toml::Table, b: &toml::Table) -> Vec<String> {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter_map(|k| {
            let (x, y) = (a.get(k), b.get(k));
            if x == y {
                return None;
            }
            let show = |v: Option<&toml::Value>| v.map_or("absent".to_string(), |v| v.to_string());
            Some(format!("robot.{k} {} vs {}", show(x), show(y)))
        })
        .collect()
}

/// Identifies the robot of `logs` (each read whole). `config`: the belief
/// (its origin and text); `None`: the first log's own config. Every log must
/// be of the belief's robot (its `[robot]` the same).
pub fn identify(
    logs: &[LogFile],
    config: Option<BeliefConfig>,
    settings: &FitSettings,
) -> Result<Outcome, IdentifyError> {
    let first = logs
        .first()
        .ok_or_else(|| IdentifyError::Model("no log given".into()))?;
    let belief_config = config.unwrap_or_else(|| BeliefConfig {
        origin: format!("the config in {}", first.path().display()),
        text: first.header().config_toml.clone(),
    });
    let sections: BeliefSections = toml::from_str(&belief_config.text)
        .map_err(|e| IdentifyError::Model(format!("{}: {}", belief_config.origin, e.message())))?;
    let params = RobotParams::from_config(&sections.robot)
        .map_err(|e| IdentifyError::Model(format!("{}: {e}", belief_config.origin)))?;
    let belief_robot = robot_table(&belief_config.text).unwrap_or_default();
    let header = first.header();
    let profile = &header.sensor_profile;
    let rate_hz = header.loop_rate_hz;
    let mut segments: Vec<Segment> = Vec::new();
    let mut seconds_per_log = Vec::new();
    let mut notes = Vec::new();
    let mut faults = Vec::new();
    for log in logs {
        let h = log.header();
        let theirs = robot_table(&h.config_toml).unwrap_or_default();
        let diff = differences(&belief_robot, &theirs);
        if !diff.is_empty() {
            return Err(IdentifyError::OtherRobot {
                path: log.path().to_path_buf(),
                config: belief_config.origin.clone(),
                differences: diff.join(", "),
            });
        }
        if h.loop_rate_hz != rate_hz || h.sensor_profile != *profile {
            return Err(IdentifyError::Model(format!(
                "{} was recorded at another loop rate or with another sensor profile than {}; identify them apart",
                log.path().display(),
                first.path().display()
            )));
        }
        let LogData {
            segments: s, fault, ..
        } = read_log(log)?;
        let seconds = s.iter().fold(0.0, |sum, seg| sum + seg.duration_s(rate_hz));
        if let Some((t, why)) = fault {
            faults.push((log.path().to_path_buf(), t, why.clone(), seconds));
            notes.push(format!(
                "{}: the robot faulted at {t:.2} s ({why}); the {seconds:.1} s of balancing before it are used",
                log.path().display()
            ));
        }
        seconds_per_log.push(seconds);
        segments.extend(s);
    }
    let total_s = seconds_per_log.iter().fold(0.0, |a, b| a + b);
    if total_s < crate::fit::MIN_DURATION_S
        && let Some((path, t_s, reason, seconds)) = faults.into_iter().next()
    {
        return Err(IdentifyError::EndedInFault {
            path,
            t_s,
            reason,
            seconds,
            needed: crate::fit::MIN_DURATION_S,
        });
    }
    let belief = Belief {
        params: params.model,
        kinematics: sections.model.kinematics,
        imu_position_body_m: profile.imu.position_body_m,
        rate_hz,
        gyro_fraction: gyro_sample_fraction(
            rate_hz,
            profile.imu.raw_rate_hz,
            profile.imu.oversampling,
        ),
    };
    let calibration = sections.controller.calibration(&sections.motors);
    let delay_s = profile.motor.delay_samples as f64 / rate_hz + profile.motor.current_lag_s;
    let nominal = nominal_values(
        &params.model,
        calibration.torque_scale,
        calibration.imu_level_offset_rad,
        delay_s,
    );
    let identification = fit(&belief, &segments, &nominal, settings)?;
    Ok(Outcome {
        identification,
        belief: belief_config,
        nominal,
        seconds_per_log,
        notes,
    })
}
