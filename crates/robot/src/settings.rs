//! The robot's sections of the configuration file that the loop is built
//! from: `[motors]`, `[controller]`, `[safety]` and `[reference]`. Each has a default
//! (so a file may leave it out) and a `validate` whose error names the
//! field.

use crate::control_loop::ControllerKind;
use crate::estimator::EstimatorKind;
use crate::safety::{SafetyLimits, SlipAction};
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

/// Which SISO cascade runs (issue 14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SisoDesignKind {
    /// The thesis's cascade with an integral on the position controllers
    /// ([`bbr_core::siso::design::SisoSpec::implementable`]).
    #[default]
    Implementable,
    /// The thesis's cascade as printed (Sec. 4.4), to reproduce its figures.
    Thesis,
}

impl SisoDesignKind {
    /// The design's parameters.
    pub fn spec(self) -> bbr_core::siso::design::SisoSpec {
        match self {
            Self::Implementable => bbr_core::siso::design::SisoSpec::implementable(),
            Self::Thesis => bbr_core::siso::design::SisoSpec::thesis(),
        }
    }

    /// The name in the config and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Implementable => "implementable",
            Self::Thesis => "thesis",
        }
    }
}

/// `[controller]`: what runs in the loop.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// The controller at start (`lqr`, `siso`, `none`).
    pub kind: ControllerKind,
    /// The SISO cascade (`implementable`, `thesis`).
    pub siso_design: SisoDesignKind,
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
    /// Ticks from the IMU sample to the torque reaching the wheels, as
    /// `bbr design check` judges the implemented loops (default 1: the
    /// torque of tick k acts from tick k + 1; at most
    /// [`MAX_COMPUTATION_DELAY_TICKS`]).
    pub computation_delay_ticks: u32,
    /// The IMU board's roll and pitch against the body \[deg\] (as `bbr
    /// identify` finds them, with the accelerometer's bias over g); the
    /// loop turns the readings back before the estimator (each within
    /// ±10°).
    pub imu_level_offset_deg: [f64; 2],
}

/// The longest computation delay the design check accepts \[ticks\]
/// (25 ms at 200 Hz: more than the SISO pitch loop's whole phase margin).
pub const MAX_COMPUTATION_DELAY_TICKS: u32 = 5;

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Lqr,
            siso_design: SisoDesignKind::Implementable,
            estimator: EstimatorKind::Complementary,
            gains_file: None,
            torque_filter: false,
            average_gyro: true,
            lqr_feedforward: true,
            allocation: AllocationKind::Clip,
            yaw_weight: None,
            computation_delay_ticks: 1,
            imu_level_offset_deg: [0.0; 2],
        }
    }
}

impl ControllerSection {
    /// The calibration of this section and `motors`.
    pub fn calibration(&self, motors: &MotorsSection) -> crate::calibration::Calibration {
        crate::calibration::Calibration {
            torque_scale: motors.torque_scale,
            imu_level_offset_rad: self.imu_level_offset_deg.map(f64::to_radians),
        }
    }

    /// Checks the rules the types do not.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.estimator == EstimatorKind::Truth {
            return Err(invalid(
                "controller.estimator",
                "truth",
                "the true state exists only in simulation: use complementary or kalman",
            ));
        }
        self.calibration(&MotorsSection::default()).validate()?;
        if self.computation_delay_ticks > MAX_COMPUTATION_DELAY_TICKS {
            return Err(invalid(
                "controller.computation_delay_ticks",
                self.computation_delay_ticks,
                "must be at most 5 ticks",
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

/// The ceilings of the `[safety]` values that weaken a check: a value
/// beyond one is refused with the bound named (issue 19:
/// `max_tilt_deg = 89`, `overrun_streak = 4000000000` and
/// `current_mismatch_a = 1e308` were taken and switched the checks off).
pub mod safety_ceiling {
    /// `max_tilt_deg` \[deg\]: beyond 30° the wheels slip on the ball
    /// (Sec. 7.2 recommends brackets for it) and no catch is left.
    pub const MAX_TILT_DEG: f64 = 30.0;
    /// `overrun_streak`: 40 ticks, 200 ms at 200 Hz, without a fresh command.
    pub const OVERRUN_STREAK: u32 = 40;
    /// `current_mismatch_ticks`: 40 ticks, 200 ms of a motor that does not follow.
    pub const CURRENT_MISMATCH_TICKS: u32 = 40;
    /// `current_mismatch_a` \[A\]: the motors' 4.06 A current limit (Eq. 4.6),
    /// rounded down: a larger mismatch cannot occur, so the check would be off.
    pub const CURRENT_MISMATCH_A: f64 = 4.0;
    /// `arm_tilt_deg` \[deg\]: a catch from further is the ramp's job no more.
    pub const ARM_TILT_DEG: f64 = 10.0;
    /// `arm_tilt_rate_deg_s` \[deg/s\].
    pub const ARM_TILT_RATE_DEG_S: f64 = 60.0;
    /// `arm_settle_s`: at least this long \[s\] (10 ticks at 200 Hz) ...
    pub const ARM_SETTLE_MIN_S: f64 = 0.05;
    /// ... and at most this long \[s\].
    pub const ARM_SETTLE_MAX_S: f64 = 10.0;
    /// `workspace_radius_m` \[m\].
    pub const WORKSPACE_RADIUS_M: f64 = 100.0;
    /// `max_trajectory_m` \[m\].
    pub const MAX_TRAJECTORY_M: f64 = 1000.0;
    /// `max_commands_per_s`.
    pub const MAX_COMMANDS_PER_S: u32 = 100;
    /// `slip_accel_limit_rad_s2` \[rad/s²\]: a wheel that slips under the
    /// motor's limit spins up at about 1400 rad/s² (bbr's plant, the thesis's
    /// robot); twice Kugle's 500 still catches it, a higher limit might not.
    pub const SLIP_ACCEL_LIMIT_RAD_S2: f64 = 1000.0;
    /// `slip_spin_limit_rad_s` \[rad/s\]: five times the default.
    pub const SLIP_SPIN_LIMIT_RAD_S: f64 = 5.0;
    /// `slip_hold_s` \[s\]: 100 ms of slip before a fault, 20 ticks at 200 Hz.
    pub const SLIP_HOLD_S: f64 = 0.1;
}

/// A float in `[lo, hi]` (or `(lo, hi]` when `open_low`), named in the error.
fn float_in(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    open_low: bool,
    unit: &str,
) -> Result<(), ConfigError> {
    let low_ok = if open_low { v > lo } else { v >= lo };
    if v.is_finite() && low_ok && v <= hi {
        return Ok(());
    }
    let open = if open_low { "(" } else { "[" };
    Err(invalid(
        field,
        v,
        &format!("must be in {open}{lo}, {hi}]{unit}"),
    ))
}

/// An integer in `[lo, hi]`, named in the error.
fn int_in(field: &str, v: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        return Ok(());
    }
    Err(invalid(field, v, &format!("must be {lo} to {hi}")))
}

/// `[safety]`: the limits of the safety state machine and of the commands.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySection {
    /// Tilt beyond which the loop faults \[deg\] (at most 30).
    pub max_tilt_deg: f64,
    /// How long the torques ramp in when balancing starts \[s\].
    pub ramp_s: f64,
    /// Overruns in a row that make a fault (at most 40).
    pub overrun_streak: u32,
    /// Largest allowed |measured − commanded| wheel current \[A\] (at most 4).
    pub current_mismatch_a: f64,
    /// Ticks in a row a current mismatch must last to be a fault (at most 40).
    pub current_mismatch_ticks: u32,
    /// Balancing starts only with the estimated tilt within this \[deg\] ...
    pub arm_tilt_deg: f64,
    /// ... its rate within this \[deg/s\] ...
    pub arm_tilt_rate_deg_s: f64,
    /// ... for this long \[s\].
    pub arm_settle_s: f64,
    /// Goto targets and waypoints within this distance of the start \[m\].
    pub workspace_radius_m: f64,
    /// The longest trajectory taken \[m\].
    pub max_trajectory_m: f64,
    /// Commands taken per second at most (disarm always is).
    pub max_commands_per_s: u32,
    /// What a wheel slip while balancing does: `fault` (default) or `warn`.
    pub slip: SlipAction,
    /// A wheel accelerating faster than this slips \[rad/s²\] (Kugle's
    /// 500; at most 1000) ...
    pub slip_accel_limit_rad_s2: f64,
    /// ... or the wheels imply a ball spin about the vertical faster than
    /// this \[rad/s\] (at most 5) ...
    pub slip_spin_limit_rad_s: f64,
    /// ... for this long in a row \[s\] (Kugle's 15 ms; at most 0.1).
    pub slip_hold_s: f64,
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
            arm_tilt_deg: d.arm_tilt_rad.to_degrees(),
            arm_tilt_rate_deg_s: d.arm_tilt_rate_rad_s.to_degrees(),
            arm_settle_s: d.arm_settle_s,
            workspace_radius_m: d.workspace_radius_m,
            max_trajectory_m: d.max_trajectory_m,
            max_commands_per_s: d.max_commands_per_s,
            slip: d.slip_action,
            slip_accel_limit_rad_s2: d.slip.accel_limit_rad_s2,
            slip_spin_limit_rad_s: d.slip.spin_limit_rad_s,
            slip_hold_s: d.slip.hold_s,
        }
    }
}

impl SafetySection {
    /// Checks the limits against their floors and ceilings.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use safety_ceiling as c;
        float_in(
            "safety.max_tilt_deg",
            self.max_tilt_deg,
            0.0,
            c::MAX_TILT_DEG,
            true,
            " deg",
        )?;
        float_in("safety.ramp_s", self.ramp_s, 0.0, 10.0, false, " s")?;
        int_in(
            "safety.overrun_streak",
            self.overrun_streak,
            1,
            c::OVERRUN_STREAK,
        )?;
        int_in(
            "safety.current_mismatch_ticks",
            self.current_mismatch_ticks,
            1,
            c::CURRENT_MISMATCH_TICKS,
        )?;
        float_in(
            "safety.current_mismatch_a",
            self.current_mismatch_a,
            0.0,
            c::CURRENT_MISMATCH_A,
            true,
            " A",
        )?;
        float_in(
            "safety.arm_tilt_deg",
            self.arm_tilt_deg,
            0.0,
            c::ARM_TILT_DEG,
            true,
            " deg",
        )?;
        if self.arm_tilt_deg >= self.max_tilt_deg {
            return Err(invalid(
                "safety.arm_tilt_deg",
                self.arm_tilt_deg,
                &format!("must be below max_tilt_deg ({})", self.max_tilt_deg),
            ));
        }
        float_in(
            "safety.arm_tilt_rate_deg_s",
            self.arm_tilt_rate_deg_s,
            0.0,
            c::ARM_TILT_RATE_DEG_S,
            true,
            " deg/s",
        )?;
        float_in(
            "safety.arm_settle_s",
            self.arm_settle_s,
            c::ARM_SETTLE_MIN_S,
            c::ARM_SETTLE_MAX_S,
            false,
            " s",
        )?;
        float_in(
            "safety.workspace_radius_m",
            self.workspace_radius_m,
            0.0,
            c::WORKSPACE_RADIUS_M,
            true,
            " m",
        )?;
        float_in(
            "safety.max_trajectory_m",
            self.max_trajectory_m,
            0.0,
            c::MAX_TRAJECTORY_M,
            true,
            " m",
        )?;
        int_in(
            "safety.max_commands_per_s",
            self.max_commands_per_s,
            1,
            c::MAX_COMMANDS_PER_S,
        )?;
        float_in(
            "safety.slip_accel_limit_rad_s2",
            self.slip_accel_limit_rad_s2,
            0.0,
            c::SLIP_ACCEL_LIMIT_RAD_S2,
            true,
            " rad/s^2",
        )?;
        float_in(
            "safety.slip_spin_limit_rad_s",
            self.slip_spin_limit_rad_s,
            0.0,
            c::SLIP_SPIN_LIMIT_RAD_S,
            true,
            " rad/s",
        )?;
        float_in(
            "safety.slip_hold_s",
            self.slip_hold_s,
            0.0,
            c::SLIP_HOLD_S,
            true,
            " s",
        )?;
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
            arm_tilt_rad: self.arm_tilt_deg.to_radians(),
            arm_tilt_rate_rad_s: self.arm_tilt_rate_deg_s.to_radians(),
            arm_settle_s: self.arm_settle_s,
            workspace_radius_m: self.workspace_radius_m,
            max_trajectory_m: self.max_trajectory_m,
            max_commands_per_s: self.max_commands_per_s,
            slip: bbr_core::estimate::SlipSettings {
                accel_limit_rad_s2: self.slip_accel_limit_rad_s2,
                spin_limit_rad_s: self.slip_spin_limit_rad_s,
                hold_s: self.slip_hold_s,
            },
            slip_action: self.slip,
        }
    }
}

/// The ceilings of `[reference]`: a demanded motion beyond them needs a
/// lean the tilt limit does not leave (issue 19: 1e6 m/s was taken).
pub mod reference_ceiling {
    /// Speed \[m/s\]: twice the thesis's 1 m/s (Sec. 4.4.4).
    pub const VELOCITY_M_S: f64 = 2.0;
    /// Acceleration \[m/s²\]: the thesis's 4 m/s² (Sec. 4.4.4), a lean of
    /// about 22° in steady acceleration.
    pub const ACCELERATION_M_S2: f64 = 4.0;
    /// Jerk \[m/s³\].
    pub const JERK_M_S3: f64 = 500.0;
    /// Snap \[m/s⁴\].
    pub const SNAP_M_S4: f64 = 1.0e4;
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
        for (field, v, ceiling, unit) in [
            (
                "velocity_m_s",
                self.velocity_m_s,
                reference_ceiling::VELOCITY_M_S,
                " m/s",
            ),
            (
                "acceleration_m_s2",
                self.acceleration_m_s2,
                reference_ceiling::ACCELERATION_M_S2,
                " m/s^2",
            ),
            (
                "jerk_m_s3",
                self.jerk_m_s3,
                reference_ceiling::JERK_M_S3,
                " m/s^3",
            ),
            (
                "snap_m_s4",
                self.snap_m_s4,
                reference_ceiling::SNAP_M_S4,
                " m/s^4",
            ),
        ] {
            float_in(&format!("reference.{field}"), v, 0.0, ceiling, true, unit)?;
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
    /// The torque each wheel gives per torque commanded (as `bbr identify`
    /// finds it; each in \[0.5, 1.5\]); the loop divides its commands by it.
    pub torque_scale: [f64; 3],
}

impl Default for MotorsSection {
    fn default() -> Self {
        Self {
            max_torque_nm: bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM,
            torque_scale: [1.0; 3],
        }
    }
}

impl MotorsSection {
    /// Checks the limit and the scales.
    pub fn validate(&self) -> Result<(), ConfigError> {
        crate::calibration::Calibration {
            torque_scale: self.torque_scale,
            ..crate::calibration::Calibration::default()
        }
        .validate()?;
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
