//! What every channel of the log shares: the encodings (JSON with JSON
//! schemas, which Foxglove opens), the Foxglove `timestamp`, the state's
//! field names, and the errors of writing a log (each names the file).

use serde::Serialize;
use serde_json::{Map, Value, json};
use std::path::PathBuf;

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

/// Foxglove's time: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Timestamp {
    pub sec: u64,
    pub nsec: u32,
}

impl Timestamp {
    pub fn from_ns(t_ns: u64) -> Self {
        Self {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

/// The tilt of the body axis from the vertical at body angles ψx, ψy
/// \[rad\]: with `world_from_body = Rz Ry Rx`, the body axis's vertical
/// component is cos ψx cos ψy.
pub fn tilt_rad(psi_x: f64, psi_y: f64) -> f64 {
    (psi_x.cos() * psi_y.cos()).clamp(-1.0, 1.0).acos()
}

/// The ten state fields: (name, description with unit).
pub const STATE_FIELDS: [(&str, &str); 10] = [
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

/// A JSON schema of an object with the Foxglove `timestamp` (described by
/// `time_description`) and the given properties, all required.
pub fn timed_object_schema(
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

/// A number's schema.
pub fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

/// The ten state fields' schemas.
pub fn state_properties() -> Vec<(&'static str, Value)> {
    STATE_FIELDS
        .iter()
        .map(|(name, description)| (*name, number(description)))
        .collect()
}
