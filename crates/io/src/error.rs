//! The crate's errors (at start-up: the loop side has none but
//! [`crate::SendError`]).

use thiserror::Error;

/// A bad value in a link's config.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("config field `{field}` {rule}")]
pub struct ConfigError {
    /// The field, as a path: `imu.port.baud`, `motors.odrive.wheels[2].axis`.
    pub field: String,
    /// What is wrong with it.
    pub rule: String,
}

impl ConfigError {
    pub(crate) fn invalid(field: impl Into<String>, rule: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            rule: rule.into(),
        }
    }
}

/// Why a link could not start.
#[derive(Debug, Error)]
pub enum IoError {
    /// The config is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A serial port could not be opened.
    #[error("cannot open serial port {path}: {reason}")]
    Open {
        /// The port's path.
        path: String,
        /// What the system said.
        reason: String,
    },
    /// The link's thread, runtime or wake-up socket could not be made.
    #[error("cannot start the {what}: {source}")]
    Start {
        /// Which part.
        what: &'static str,
        /// The system's error.
        source: std::io::Error,
    },
    /// The link's thread stopped before it reported that it was running.
    #[error("the {name} thread stopped during start-up")]
    ThreadDied {
        /// The thread's name.
        name: &'static str,
    },
}
