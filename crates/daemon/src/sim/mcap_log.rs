//! The MCAP log of a run: one message per loop tick on each of five
//! channels, JSON-encoded with a JSON schema, so that the file opens in
//! Foxglove and its plot panel can pick any field by name.
//!
//! | topic | schema | fields |
//! | --- | --- | --- |
//! | `/truth` | `bbr.State` | the true state and its tilt |
//! | `/estimate` | `bbr.State` | the estimator's state and its tilt |
//! | `/reference` | `bbr.Reference` | the reference state and acceleration |
//! | `/torques` | `bbr.Torques` | virtual, commanded and applied torques |
//! | `/sensors` | `bbr.Sensors` | gyro, accelerometer and encoders |
//!
//! Each message is a JSON object with named fields (SI units, radians) and a
//! Foxglove `timestamp` object `{sec, nsec}`; the message's log time and
//! publish time are the record's simulated time `t_ns` \[ns\]. A non-finite
//! value (a diverged run) is written as `null`.
//!
//! The file is a pure function of the records: the MCAP header holds only
//! the library's constant identifier, no wall-clock time and no random id,
//! chunks are compressed by zstd in single-threaded mode (whose output does
//! not depend on the machine's core count), so identical records give
//! byte-identical files.
//!
//! [`McapLogger`] is `Send`: the daemon can own it on a best-effort logging
//! thread fed through a queue.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use serde::Serialize;
use serde_json::{Map, Value, json};

use super::record::TickRecord;

/// The topic of the true state.
pub const TOPIC_TRUTH: &str = "/truth";
/// The topic of the estimated state.
pub const TOPIC_ESTIMATE: &str = "/estimate";
/// The topic of the reference.
pub const TOPIC_REFERENCE: &str = "/reference";
/// The topic of the torques.
pub const TOPIC_TORQUES: &str = "/torques";
/// The topic of the sensor readings.
pub const TOPIC_SENSORS: &str = "/sensors";
/// Every topic of the log, in the order the channels are written.
pub const TOPICS: [&str; 5] = [
    TOPIC_TRUTH,
    TOPIC_ESTIMATE,
    TOPIC_REFERENCE,
    TOPIC_TORQUES,
    TOPIC_SENSORS,
];

/// The schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// What can go wrong while writing a log; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created.
    #[error("cannot create the MCAP log {path}: {source}")]
    Create {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed (an I/O error below it included).
    #[error("cannot write the MCAP log {path}: {source}")]
    Write {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: mcap::McapError,
    },
    /// The file could not be flushed or synced at the end.
    #[error("cannot finish the MCAP log {path}: {source}")]
    Flush {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The logging thread could not be started.
    #[error("cannot start the logging thread of the MCAP log {path}: {source}")]
    Spawn {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The logging thread panicked; the file may lack its summary.
    #[error("the logging thread of the MCAP log {path} panicked")]
    Panicked {
        /// The log file.
        path: PathBuf,
    },
    /// A setting of the log is out of range.
    #[error("MCAP log {path}: {message}")]
    Setting {
        /// The log file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A message could not be encoded as JSON.
    #[error("cannot encode a message of the MCAP log {path} as JSON: {source}")]
    Encode {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LogStats {
    /// The number of messages per topic (every topic listed, zero included).
    pub messages: BTreeMap<String, u64>,
}

impl LogStats {
    /// The number of messages of all channels.
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// The channel ids of the five topics.
#[derive(Debug, Clone, Copy)]
struct Channels {
    truth: u16,
    estimate: u16,
    reference: u16,
    torques: u16,
    sensors: u16,
}

/// Writes the MCAP log of a run, one [`TickRecord`] at a time.
///
/// Call [`McapLogger::finish`] at the end: it writes the summary and reports
/// errors. A logger dropped unfinished still completes the file (the mcap
/// writer finishes on drop) but its errors are lost; a process killed
/// mid-run leaves a file without summary, which readers can still scan.
pub struct McapLogger {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Channels,
    /// Messages written per channel, in [`TOPICS`] order.
    counts: [u64; 5],
}

impl std::fmt::Debug for McapLogger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapLogger")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl McapLogger {
    /// Creates (or truncates) the log at `path` and writes its header,
    /// schemas and channels.
    pub fn create(path: &Path) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|source| LogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let write_err = |source| LogError::Write {
            path: path.to_path_buf(),
            source,
        };
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Single-threaded zstd: no worker threads on the logging thread,
            // and output independent of the number of cores.
            .compression_threads(0)
            .profile("");
        let mut writer = options.create(BufWriter::new(file)).map_err(write_err)?;

        let mut add = |topic: &str, schema: &(&str, Value)| -> Result<u16, LogError> {
            let data = serde_json::to_vec(&schema.1).map_err(|source| LogError::Encode {
                path: path.to_path_buf(),
                source,
            })?;
            let schema_id = writer
                .add_schema(schema.0, SCHEMA_ENCODING, &data)
                .map_err(write_err)?;
            writer
                .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(write_err)
        };
        let state = ("bbr.State", state_schema());
        let channels = Channels {
            truth: add(TOPIC_TRUTH, &state)?,
            estimate: add(TOPIC_ESTIMATE, &state)?,
            reference: add(TOPIC_REFERENCE, &("bbr.Reference", reference_schema()))?,
            torques: add(TOPIC_TORQUES, &("bbr.Torques", torques_schema()))?,
            sensors: add(TOPIC_SENSORS, &("bbr.Sensors", sensors_schema()))?,
        };
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels,
            counts: [0; 5],
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes one tick: a message on each of the five channels, at the
    /// record's `t_ns`.
    pub fn log(&mut self, rec: &TickRecord) -> Result<(), LogError> {
        let timestamp = Timestamp::from_ns(rec.t_ns);
        let c = self.channels;
        let truth = StateMsg::new(timestamp, &rec.truth, rec.tilt_rad);
        self.write(c.truth, 0, rec, &truth)?;
        let e = &rec.estimate;
        let estimate = StateMsg::new(timestamp, e, tilt_rad(e[2], e[3]));
        self.write(c.estimate, 1, rec, &estimate)?;
        self.write(c.reference, 2, rec, &ReferenceMsg::new(timestamp, rec))?;
        self.write(c.torques, 3, rec, &TorquesMsg::new(timestamp, rec))?;
        self.write(c.sensors, 4, rec, &SensorsMsg::new(timestamp, rec))
    }

    fn write<M: Serialize>(
        &mut self,
        channel_id: u16,
        index: usize,
        rec: &TickRecord,
        msg: &M,
    ) -> Result<(), LogError> {
        let data = serde_json::to_vec(msg).map_err(|source| LogError::Encode {
            path: self.path.clone(),
            source,
        })?;
        let header = MessageHeader {
            channel_id,
            // MCAP sequence numbers are 32 bits: the tick wraps after
            // 248 days at 200 Hz.
            sequence: rec.tick as u32,
            log_time: rec.t_ns,
            publish_time: rec.t_ns,
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|source| LogError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.counts[index] += 1;
        Ok(())
    }

    /// Writes the last chunk, the summary and the footer, and flushes the
    /// file to disk.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        self.writer.finish().map_err(|source| LogError::Write {
            path: self.path.clone(),
            source,
        })?;
        let flush_err = |source| LogError::Flush {
            path: self.path.clone(),
            source,
        };
        let mut buffered = self.writer.into_inner();
        buffered.flush().map_err(flush_err)?;
        let file = buffered
            .into_inner()
            .map_err(|e| flush_err(e.into_error()))?;
        file.sync_all().map_err(flush_err)?;
        Ok(LogStats {
            messages: TOPICS
                .iter()
                .zip(self.counts)
                .map(|(topic, n)| (topic.to_string(), n))
                .collect(),
        })
    }
}

/// Foxglove's time: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Timestamp {
    pub(crate) sec: u64,
    pub(crate) nsec: u32,
}

impl Timestamp {
    pub(crate) fn from_ns(t_ns: u64) -> Self {
        Self {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

/// The tilt of the body axis from the vertical at body angles ψx, ψy
/// \[rad\]: with `world_from_body = Rz Ry Rx`, the body axis's vertical
/// component is cos ψx cos ψy.
pub(crate) fn tilt_rad(psi_x: f64, psi_y: f64) -> f64 {
    (psi_x.cos() * psi_y.cos()).clamp(-1.0, 1.0).acos()
}

/// `/truth` and `/estimate`.
#[derive(Serialize)]
struct StateMsg {
    timestamp: Timestamp,
    x_s: f64,
    y_s: f64,
    psi_x: f64,
    psi_y: f64,
    psi_z: f64,
    dx_s: f64,
    dy_s: f64,
    dpsi_x: f64,
    dpsi_y: f64,
    dpsi_z: f64,
    tilt_rad: f64,
}

impl StateMsg {
    /// The message of state `x` with tilt `tilt_rad` \[rad\]: the
    /// record's for the truth, [`tilt_rad`] of ψx, ψy for the estimate.
    fn new(timestamp: Timestamp, x: &[f64; 10], tilt_rad: f64) -> Self {
        Self {
            timestamp,
            x_s: x[0],
            y_s: x[1],
            psi_x: x[2],
            psi_y: x[3],
            psi_z: x[4],
            dx_s: x[5],
            dy_s: x[6],
            dpsi_x: x[7],
            dpsi_y: x[8],
            dpsi_z: x[9],
            tilt_rad,
        }
    }
}

/// `/reference`.
#[derive(Serialize)]
struct ReferenceMsg {
    timestamp: Timestamp,
    x_s: f64,
    y_s: f64,
    psi_x: f64,
    psi_y: f64,
    psi_z: f64,
    dx_s: f64,
    dy_s: f64,
    dpsi_x: f64,
    dpsi_y: f64,
    dpsi_z: f64,
    ddx_s: f64,
    ddy_s: f64,
}

impl ReferenceMsg {
    fn new(timestamp: Timestamp, rec: &TickRecord) -> Self {
        let x = &rec.reference;
        Self {
            timestamp,
            x_s: x[0],
            y_s: x[1],
            psi_x: x[2],
            psi_y: x[3],
            psi_z: x[4],
            dx_s: x[5],
            dy_s: x[6],
            dpsi_x: x[7],
            dpsi_y: x[8],
            dpsi_z: x[9],
            ddx_s: rec.reference_accel_m_s2[0],
            ddy_s: rec.reference_accel_m_s2[1],
        }
    }
}

/// `/torques`.
#[derive(Serialize)]
struct TorquesMsg {
    timestamp: Timestamp,
    tau_virtual_x: f64,
    tau_virtual_y: f64,
    tau_virtual_z: f64,
    tau_command_1: f64,
    tau_command_2: f64,
    tau_command_3: f64,
    tau_applied_1: f64,
    tau_applied_2: f64,
    tau_applied_3: f64,
    saturated: bool,
}

impl TorquesMsg {
    fn new(timestamp: Timestamp, rec: &TickRecord) -> Self {
        Self {
            timestamp,
            tau_virtual_x: rec.tau_virtual_nm[0],
            tau_virtual_y: rec.tau_virtual_nm[1],
            tau_virtual_z: rec.tau_virtual_nm[2],
            tau_command_1: rec.tau_command_nm[0],
            tau_command_2: rec.tau_command_nm[1],
            tau_command_3: rec.tau_command_nm[2],
            tau_applied_1: rec.tau_applied_nm[0],
            tau_applied_2: rec.tau_applied_nm[1],
            tau_applied_3: rec.tau_applied_nm[2],
            saturated: rec.saturated,
        }
    }
}

/// `/sensors`.
#[derive(Serialize)]
struct SensorsMsg {
    timestamp: Timestamp,
    gyro_x: f64,
    gyro_y: f64,
    gyro_z: f64,
    accel_x: f64,
    accel_y: f64,
    accel_z: f64,
    encoder_1: i64,
    encoder_2: i64,
    encoder_3: i64,
}

impl SensorsMsg {
    fn new(timestamp: Timestamp, rec: &TickRecord) -> Self {
        Self {
            timestamp,
            gyro_x: rec.gyro_rad_s[0],
            gyro_y: rec.gyro_rad_s[1],
            gyro_z: rec.gyro_rad_s[2],
            accel_x: rec.accel_m_s2[0],
            accel_y: rec.accel_m_s2[1],
            accel_z: rec.accel_m_s2[2],
            encoder_1: rec.encoder_counts[0],
            encoder_2: rec.encoder_counts[1],
            encoder_3: rec.encoder_counts[2],
        }
    }
}

/// The ten state fields: (name, description with unit).
pub(crate) const STATE_FIELDS: [(&str, &str); 10] = [
    ("x_s", "Ball position along the world x axis [m]"),
    ("y_s", "Ball position along the world y axis [m]"),
    (
        "psi_x",
        "Body angle about the x axis; positive tilts the body towards +y [rad]",
    ),
    (
        "psi_y",
        "Body angle about the y axis; positive tilts the body towards +x [rad]",
    ),
    ("psi_z", "Body angle about the vertical axis (yaw) [rad]"),
    ("dx_s", "Ball velocity along x [m/s]"),
    ("dy_s", "Ball velocity along y [m/s]"),
    ("dpsi_x", "Rate of psi_x [rad/s]"),
    ("dpsi_y", "Rate of psi_y [rad/s]"),
    ("dpsi_z", "Rate of psi_z [rad/s]"),
];

/// A JSON schema of an object with the Foxglove `timestamp` and the given
/// properties, all required.
fn object_schema(title: &str, description: &str, properties: &[(&str, Value)]) -> Value {
    timed_object_schema(title, description, "Simulated time of the tick", properties)
}

/// [`object_schema`] with the `timestamp`'s description given.
pub(crate) fn timed_object_schema(
    title: &str,
    description: &str,
    time_description: &str,
    properties: &[(&str, Value)],
) -> Value {
    let mut props = Map::new();
    props.insert(
        "timestamp".to_string(),
        json!({
            "type": "object",
            "title": "time",
            "description": time_description,
            "properties": {
                "sec": {"type": "integer", "minimum": 0, "description": "Whole seconds [s]"},
                "nsec": {
                    "type": "integer",
                    "minimum": 0,
                    "maximum": 999_999_999,
                    "description": "Nanoseconds past sec [ns]"
                }
            },
            "required": ["sec", "nsec"]
        }),
    );
    let mut required = vec![Value::from("timestamp")];
    for (name, schema) in properties {
        props.insert((*name).to_string(), schema.clone());
        required.push(Value::from(*name));
    }
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required,
    })
}

pub(crate) fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

pub(crate) fn state_properties() -> Vec<(&'static str, Value)> {
    STATE_FIELDS
        .iter()
        .map(|(name, description)| (*name, number(description)))
        .collect()
}

fn state_schema() -> Value {
    let mut props = state_properties();
    props.push((
        "tilt_rad",
        number("Tilt of the body axis from the vertical, acos(cos psi_x cos psi_y) [rad]"),
    ));
    object_schema(
        "bbr.State",
        "State of the ball-balancing robot (true or estimated), SI units and radians",
        &props,
    )
}

fn reference_schema() -> Value {
    let mut props = state_properties();
    props.push((
        "ddx_s",
        number("Reference ball acceleration along x [m/s^2]"),
    ));
    props.push((
        "ddy_s",
        number("Reference ball acceleration along y [m/s^2]"),
    ));
    object_schema(
        "bbr.Reference",
        "Reference state and ball acceleration, SI units and radians",
        &props,
    )
}

fn torques_schema() -> Value {
    let mut props = Vec::new();
    let virtual_ = [
        ("tau_virtual_x", "x"),
        ("tau_virtual_y", "y"),
        ("tau_virtual_z", "z"),
    ];
    for (name, axis) in virtual_ {
        props.push((
            name,
            number(&format!(
                "Controller's virtual torque about {axis} (before allocation) [N m]"
            )),
        ));
    }
    let command = [
        ("tau_command_1", 1),
        ("tau_command_2", 2),
        ("tau_command_3", 3),
    ];
    for (name, wheel) in command {
        props.push((
            name,
            number(&format!(
                "Torque commanded to wheel {wheel} after filtering, allocation and saturation [N m]"
            )),
        ));
    }
    let applied = [
        ("tau_applied_1", 1),
        ("tau_applied_2", 2),
        ("tau_applied_3", 3),
    ];
    for (name, wheel) in applied {
        props.push((
            name,
            number(&format!(
                "Torque applied by motor {wheel} (after delay and current lag) [N m]"
            )),
        ));
    }
    props.push((
        "saturated",
        json!({
            "type": "boolean",
            "description": "Whether the allocation limited a wheel torque this tick"
        }),
    ));
    object_schema(
        "bbr.Torques",
        "Virtual, commanded and applied wheel torques",
        &props,
    )
}

fn sensors_schema() -> Value {
    let mut props = Vec::new();
    for (name, axis) in [("gyro_x", "x"), ("gyro_y", "y"), ("gyro_z", "z")] {
        props.push((
            name,
            number(&format!("Gyro reading about the body {axis} axis [rad/s]")),
        ));
    }
    for (name, axis) in [("accel_x", "x"), ("accel_y", "y"), ("accel_z", "z")] {
        props.push((
            name,
            number(&format!(
                "Accelerometer reading (specific force) along the body {axis} axis [m/s^2]"
            )),
        ));
    }
    for (name, wheel) in [("encoder_1", 1), ("encoder_2", 2), ("encoder_3", 3)] {
        props.push((
            name,
            json!({
                "type": "integer",
                "description": format!("Encoder count of wheel {wheel} [counts]")
            }),
        ));
    }
    object_schema(
        "bbr.Sensors",
        "Sensor readings used by the controller this tick",
        &props,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every message's keys are its schema's properties and required list.
    #[test]
    fn messages_match_their_schemas() {
        let rec = TickRecord::default();
        let t = Timestamp::from_ns(0);
        let cases: [(Value, Value); 4] = [
            (
                serde_json::to_value(StateMsg::new(t, &rec.truth, 0.0)).unwrap(),
                state_schema(),
            ),
            (
                serde_json::to_value(ReferenceMsg::new(t, &rec)).unwrap(),
                reference_schema(),
            ),
            (
                serde_json::to_value(TorquesMsg::new(t, &rec)).unwrap(),
                torques_schema(),
            ),
            (
                serde_json::to_value(SensorsMsg::new(t, &rec)).unwrap(),
                sensors_schema(),
            ),
        ];
        for (msg, schema) in cases {
            let mut keys: Vec<&String> = msg.as_object().unwrap().keys().collect();
            let mut props: Vec<&String> =
                schema["properties"].as_object().unwrap().keys().collect();
            let mut required: Vec<&str> = schema["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            keys.sort();
            props.sort();
            required.sort_unstable();
            assert_eq!(keys, props, "{}", schema["title"]);
            let keys: Vec<&str> = keys.iter().map(|s| s.as_str()).collect();
            assert_eq!(keys, required, "{}", schema["title"]);
            for (name, prop) in schema["properties"].as_object().unwrap() {
                let d = prop["description"].as_str().unwrap();
                assert!(
                    name == "timestamp" || name == "saturated" || d.ends_with(']'),
                    "{name}: no unit in {d:?}"
                );
            }
        }
    }

    #[test]
    fn timestamp_splits_nanoseconds() {
        let t = Timestamp::from_ns(12_345_000_000_007);
        assert_eq!((t.sec, t.nsec), (12_345, 7));
    }

    #[test]
    fn tilt_of_a_pure_pitch_is_the_pitch() {
        assert!((tilt_rad(0.0, 0.3) - 0.3).abs() < 1e-12);
        assert!((tilt_rad(-0.2, 0.0) - 0.2).abs() < 1e-12);
        assert!(tilt_rad(0.1, 0.1) > 0.1);
    }

    #[test]
    fn logger_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<McapLogger>();
    }
}
