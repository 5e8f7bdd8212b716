//! The daemon's sections of the configuration file: the controller, the
//! safety limits, the real-time settings, logging and telemetry. Each has a
//! default (so the robot's file may leave it out) and a `validate` whose
//! error names the field.

use crate::runtime::control_loop::ControllerKind;
use crate::runtime::estimator::EstimatorKind;
use crate::runtime::safety::SafetyLimits;
use bbr_core::control::AllocationMethod;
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

/// How wheel torques beyond the motors' limit are handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AllocationKind {
    /// Each wheel clipped on its own.
    #[default]
    Clip,
    /// The saturation-aware QP.
    Qp,
}

/// `[controller]`: what runs in the loop.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// The controller at start (`lqr`, `siso`, `none`).
    pub kind: ControllerKind,
    /// The estimator (`complementary`, `kalman`; `truth` only in simulation).
    pub estimator: EstimatorKind,
    /// LQR gains from `bbr gains --out`, checked against the parameters'
    /// hash, the kinematics and the loop rate (default: designed at start
    /// from `[lqr]`). A relative path is taken from the config file's folder.
    pub gains_file: Option<PathBuf>,
    /// The FIR torque filter of Sec. 5.1.2.
    pub torque_filter: bool,
    /// Average the oversampled gyro samples of a tick (Sec. 5.1.2).
    pub average_gyro: bool,
    /// Feed the reference acceleration forward in the LQR.
    pub lqr_feedforward: bool,
    /// The torque allocation (`clip` or `qp`).
    pub allocation: AllocationKind,
    /// The QP allocation's yaw weight (default: the allocator's).
    pub yaw_weight: Option<f64>,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Lqr,
            estimator: EstimatorKind::Complementary,
            gains_file: None,
            torque_filter: false,
            average_gyro: true,
            lqr_feedforward: true,
            allocation: AllocationKind::Clip,
            yaw_weight: None,
        }
    }
}

impl ControllerSection {
    /// Checks the rules the types do not.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.estimator == EstimatorKind::Truth {
            return Err(invalid(
                "controller.estimator",
                "truth",
                "the true state exists only in simulation: use complementary or kalman",
            ));
        }
        if let Some(w) = self.yaw_weight {
            if self.allocation != AllocationKind::Qp {
                return Err(invalid(
                    "controller.yaw_weight",
                    w,
                    "needs allocation = \"qp\"",
                ));
            }
            if !(w.is_finite() && w > 0.0 && w <= 1e4) {
                return Err(invalid("controller.yaw_weight", w, "must be in (0, 1e4]"));
            }
        }
        Ok(())
    }

    /// The allocation method.
    pub fn allocation_method(&self) -> AllocationMethod {
        match (self.allocation, self.yaw_weight) {
            (AllocationKind::Clip, _) => AllocationMethod::Clip,
            (AllocationKind::Qp, Some(yaw_weight)) => AllocationMethod::Qp { yaw_weight },
            (AllocationKind::Qp, None) => AllocationMethod::qp(),
        }
    }
}

/// `[safety]`: the limits of the safety state machine.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySection {
    /// Tilt beyond which the loop faults \[deg\].
    pub max_tilt_deg: f64,
    /// How long the torques ramp in when balancing starts \[s\].
    pub ramp_s: f64,
    /// Overruns in a row that make a fault.
    pub overrun_streak: u32,
    /// Largest allowed |measured − commanded| wheel current \[A\].
    pub current_mismatch_a: f64,
    /// Ticks in a row a current mismatch must last to be a fault.
    pub current_mismatch_ticks: u32,
}

impl Default for SafetySection {
    fn default() -> Self {
        let d = SafetyLimits::default();
        Self {
            max_tilt_deg: d.tilt_limit_rad.to_degrees(),
            ramp_s: d.ramp_s,
            overrun_streak: d.overrun_streak,
            current_mismatch_a: d.current_mismatch_a,
            current_mismatch_ticks: d.current_mismatch_ticks,
        }
    }
}

impl SafetySection {
    /// Checks the limits.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.max_tilt_deg.is_finite() && self.max_tilt_deg > 0.0 && self.max_tilt_deg < 90.0) {
            return Err(invalid(
                "safety.max_tilt_deg",
                self.max_tilt_deg,
                "must be in (0, 90)",
            ));
        }
        if !(self.ramp_s.is_finite() && (0.0..=10.0).contains(&self.ramp_s)) {
            return Err(invalid("safety.ramp_s", self.ramp_s, "must be in [0, 10]"));
        }
        if self.overrun_streak == 0 {
            return Err(invalid("safety.overrun_streak", 0, "must be at least 1"));
        }
        if self.current_mismatch_ticks == 0 {
            return Err(invalid(
                "safety.current_mismatch_ticks",
                0,
                "must be at least 1",
            ));
        }
        if !(self.current_mismatch_a.is_finite() && self.current_mismatch_a > 0.0) {
            return Err(invalid(
                "safety.current_mismatch_a",
                self.current_mismatch_a,
                "must be positive",
            ));
        }
        Ok(())
    }

    /// The limits in the state machine's units.
    pub fn limits(&self) -> SafetyLimits {
        SafetyLimits {
            tilt_limit_rad: self.max_tilt_deg.to_radians(),
            ramp_s: self.ramp_s,
            overrun_streak: self.overrun_streak,
            current_mismatch_a: self.current_mismatch_a,
            current_mismatch_ticks: self.current_mismatch_ticks,
        }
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
        if let Some(cpu) = self.cpu {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(invalid(
                    "realtime.cpu",
                    cpu,
                    "must be below CPU_SETSIZE (1024)",
                ));
            }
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
