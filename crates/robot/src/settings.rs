//! The robot's sections of the configuration file that the loop is built
//! from: `[motors]`, `[controller]`, `[safety]` and `[reference]`. Each has a default
//! (so a file may leave it out) and a `validate` whose error names the
//! field.

use crate::control_loop::ControllerKind;
use crate::estimator::EstimatorKind;
use crate::safety::SafetyLimits;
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
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

/// The `[reference]` section: the 4th-order reference generator's limits
/// (Sec. 4.4.4: 1 m/s and 4 m/s²; the jerk and snap limits are bbr's).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Maximum speed \[m/s\].
    pub velocity_m_s: f64,
    /// Maximum acceleration \[m/s²\].
    pub acceleration_m_s2: f64,
    /// Maximum jerk \[m/s³\].
    pub jerk_m_s3: f64,
    /// Maximum snap \[m/s⁴\].
    pub snap_m_s4: f64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            velocity_m_s: 1.0,
            acceleration_m_s2: 0.8,
            jerk_m_s3: 50.0,
            snap_m_s4: 1000.0,
        }
    }
}

impl ReferenceConfig {
    /// The limits, or the first that is not positive and finite.
    pub fn limits(&self) -> Result<bbr_core::reference::ReferenceLimits, ConfigError> {
        for (field, v) in [
            ("velocity_m_s", self.velocity_m_s),
            ("acceleration_m_s2", self.acceleration_m_s2),
            ("jerk_m_s3", self.jerk_m_s3),
            ("snap_m_s4", self.snap_m_s4),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::Invalid {
                    field: format!("reference.{field}"),
                    value: format!("{v}"),
                    rule: "must be positive and finite".into(),
                });
            }
        }
        bbr_core::reference::ReferenceLimits::new(
            self.velocity_m_s,
            self.acceleration_m_s2,
            self.jerk_m_s3,
            self.snap_m_s4,
        )
        .map_err(|e| ConfigError::Invalid {
            field: "reference".into(),
            value: String::new(),
            rule: e.to_string(),
        })
    }
}

/// The largest `[motors] max_torque_nm` taken \[N m\]: a wheel torque beyond
/// it is a typo, not a motor a ballbot of this size carries.
pub const MAX_MOTOR_TORQUE_NM: f64 = 50.0;

/// `[motors]`: the limits of the robot's motors, which every part that
/// bounds a torque takes: the allocation (and so the saturated fraction),
/// the MPC's bounds, the LQR's Bryson weight by default, the requirement
/// check, the pictures and the simulated motors' current limit.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorsSection {
    /// The largest wheel torque the motors give \[N m\] (Eq. 4.6: 3.75,
    /// a 4.06 A current limit).
    pub max_torque_nm: f64,
}

impl Default for MotorsSection {
    fn default() -> Self {
        Self {
            max_torque_nm: bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM,
        }
    }
}

impl MotorsSection {
    /// Checks the limit.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let v = self.max_torque_nm;
        if !(v.is_finite() && v > 0.0 && v <= MAX_MOTOR_TORQUE_NM) {
            return Err(invalid(
                "motors.max_torque_nm",
                v,
                &format!("must be in (0, {MAX_MOTOR_TORQUE_NM}] N m"),
            ));
        }
        Ok(())
    }
}
