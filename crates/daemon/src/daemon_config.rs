//! The daemon's sections of the configuration file: the real-time
//! settings, logging and telemetry (the robot's own, `[controller]` and
//! `[safety]`, are `bbr_robot::settings`). Each has a
//! default (so the robot's file may leave it out) and a `validate` whose
//! error names the field.

use bbr_plant::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

fn invalid(field: &str, value: impl std::fmt::Display, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        field: field.to_string(),
        value: value.to_string(),
        rule: rule.to_string(),
    }
}

/// `[realtime]`: how the loop thread is scheduled. Each setting the system
/// refuses is a warning at start, not a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// SCHED_FIFO priority of the loop thread, 1 to 99 (0: the normal
    /// scheduler). Needs root or CAP_SYS_NICE.
    pub priority: u8,
    /// The CPU the loop thread is pinned to (none: not pinned).
    pub cpu: Option<usize>,
    /// Lock the process's memory (`mlockall`), so that no page fault can
    /// stall a tick.
    pub mlockall: bool,
    /// Sleep until this long before each deadline, then spin \[µs\] (0: no
    /// spin). Trades a little CPU for a smaller wake latency.
    pub spin_us: u32,
}

impl Default for RealtimeSection {
    fn default() -> Self {
        Self {
            priority: 0,
            cpu: None,
            mlockall: true,
            spin_us: 200,
        }
    }
}

impl RealtimeSection {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.priority > 99 {
            return Err(invalid(
                "realtime.priority",
                self.priority,
                "must be 0 (off) to 99",
            ));
        }
        if let Some(cpu) = self.cpu
            && cpu >= libc::CPU_SETSIZE as usize
        {
            return Err(invalid(
                "realtime.cpu",
                cpu,
                "must be below CPU_SETSIZE (1024)",
            ));
        }
        if self.spin_us > 1000 {
            return Err(invalid(
                "realtime.spin_us",
                self.spin_us,
                "must be at most 1000 (a fifth of the 200 Hz period)",
            ));
        }
        Ok(())
    }
}

/// `[logging]`: the MCAP log.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoggingSection {
    /// The MCAP file to write (none: no log unless `--log` is given).
    pub mcap: Option<PathBuf>,
    /// The records the queue from the loop to the log holds (at 200 Hz, 4096
    /// is 20 s of a stalled disk).
    pub queue_len: usize,
    /// How often the log's chunks are flushed to the file \[ms\] (at most
    /// 1000: a killed daemon loses at most this much).
    pub flush_interval_ms: u64,
}

impl Default for LoggingSection {
    fn default() -> Self {
        Self {
            mcap: None,
            queue_len: 4096,
            flush_interval_ms: 1000,
        }
    }
}

impl LoggingSection {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(16..=1 << 20).contains(&self.queue_len) {
            return Err(invalid(
                "logging.queue_len",
                self.queue_len,
                "must be 16 to 1048576",
            ));
        }
        if !(10..=1000).contains(&self.flush_interval_ms) {
            return Err(invalid(
                "logging.flush_interval_ms",
                self.flush_interval_ms,
                "must be 10 to 1000",
            ));
        }
        Ok(())
    }
}

/// `[telemetry]`: shared-memory telemetry and commands (iceoryx2).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetrySection {
    /// Publish telemetry and take commands.
    pub enabled: bool,
    /// The instance name: the services are `bbr/<instance>/telemetry` and
    /// `bbr/<instance>/command`.
    pub instance: String,
}

impl Default for TelemetrySection {
    fn default() -> Self {
        Self {
            enabled: true,
            instance: "bbr".to_string(),
        }
    }
}

impl TelemetrySection {
    /// Checks the instance name (letters, digits, `-`, `_`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let ok = !self.instance.is_empty()
            && self.instance.len() <= 64
            && self
                .instance
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(invalid(
                "telemetry.instance",
                &self.instance,
                "must be 1 to 64 letters, digits, '-' or '_'",
            ));
        }
        Ok(())
    }
}
