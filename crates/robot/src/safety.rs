//! The safety state machine of the robot's loop (issue: the daemon):
//! idle → armed → balancing (torques ramped in over `ramp_s`) → stopped or
//! fault. The torque is zero in idle, armed, stopped and fault, from the
//! very tick a fault is seen; leaving fault needs an explicit reset.
//!
//! Pure logic on plain inputs (no clock, no I/O, no allocation): the loop
//! feeds it each tick's findings and passes its torques through it.

use bbr_core::estimate::{SlipDetector, SlipSettings, WheelSlip};
use nalgebra::Vector3;
use serde::Serialize;

/// The modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Powered, motors off, waiting to be armed.
    Idle,
    /// Armed: balancing starts at the first tick the estimate has settled
    /// upright (within `arm_tilt_rad` and `arm_tilt_rate_rad_s` for
    /// `arm_settle_s`, counted from before the arm as well).
    Armed,
    /// Balancing: the controller's torques reach the motors (ramped in).
    Balancing,
    /// Stopped on request: zero torque; can be armed again.
    Stopped,
    /// Stopped by a fault: zero torque until reset.
    Fault,
}

impl Mode {
    /// The mode's name, as the log and the telemetry write it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Idle => "idle",
            Mode::Armed => "armed",
            Mode::Balancing => "balancing",
            Mode::Stopped => "stopped",
            Mode::Fault => "fault",
        }
    }
}

/// Why the loop faulted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FaultReason {
    /// The tilt passed the limit \[rad\].
    TiltLimit {
        /// The tilt seen.
        tilt_rad: f64,
        /// The limit.
        limit_rad: f64,
    },
    /// A sensor link was silent past its timeout.
    SensorSilent {
        /// Which (`imu`, `motors`).
        sensor: &'static str,
    },
    /// A sensor link's frames still came (heartbeats) but no fresh data
    /// (IMU sample, motor feedback) for its timeout.
    StaleData {
        /// Which (`imu`, `motors`).
        sensor: &'static str,
    },
    /// The motor drivers reported fault bits.
    MotorFault {
        /// The bits, as reported.
        bits: u32,
    },
    /// A wheel's measured current differed from the commanded one.
    CurrentMismatch {
        /// The wheel (0-2).
        wheel: usize,
        /// Commanded \[A\].
        commanded_a: f64,
        /// Measured \[A\].
        measured_a: f64,
    },
    /// A NaN or infinity in the estimate or the command.
    NonFinite,
    /// A NaN or infinite wheel current (commanded or measured), or one so
    /// large that its low-pass overflows: the current-mismatch check cannot
    /// judge it, so it is a fault of its own (the filter does not take it).
    NonFiniteCurrent {
        /// The wheel (0-2).
        wheel: usize,
    },
    /// Too many ticks in a row overran their deadline.
    OverrunStreak {
        /// How many.
        ticks: u32,
    },
    /// A wheel slips on the ball (`[safety] slip = "fault"`; see
    /// [`bbr_core::estimate::slip`]).
    WheelSlip {
        /// The wheel (0-2), when the cause tells it (a spin-up does, a
        /// slide does not).
        wheel: Option<usize>,
        /// `spin_up` or `slide`.
        cause: &'static str,
        /// The wheel's acceleration at the fault \[rad/s²\].
        accel_rad_s2: f64,
        /// The ball's spin about the vertical the wheels imply \[rad/s\].
        spin_rad_s: f64,
    },
}

impl FaultReason {
    fn wheel_slip(s: &WheelSlip) -> Self {
        FaultReason::WheelSlip {
            wheel: s.wheel,
            cause: s.cause.name(),
            accel_rad_s2: s.accel_rad_s2,
            spin_rad_s: s.spin_rad_s,
        }
    }
}

impl std::fmt::Display for FaultReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FaultReason::TiltLimit {
                tilt_rad,
                limit_rad,
            } => write!(
                f,
                "tilt {:.1} deg beyond the limit of {:.1} deg",
                tilt_rad.to_degrees(),
                limit_rad.to_degrees()
            ),
            FaultReason::SensorSilent { sensor } => write!(f, "the {sensor} link is silent"),
            FaultReason::StaleData { sensor } => write!(
                f,
                "no fresh {sensor} data for the link's timeout (its frames still come)"
            ),
            FaultReason::MotorFault { bits } => write!(f, "motor fault bits {bits:#06x}"),
            FaultReason::CurrentMismatch {
                wheel,
                commanded_a,
                measured_a,
            } => write!(
                f,
                "wheel {} current {measured_a:.2} A, commanded {commanded_a:.2} A",
                wheel + 1
            ),
            FaultReason::NonFinite => write!(f, "a NaN or infinity in the estimate or the command"),
            FaultReason::NonFiniteCurrent { wheel } => write!(
                f,
                "wheel {} current is NaN or infinite: the current check cannot judge it",
                wheel + 1
            ),
            FaultReason::OverrunStreak { ticks } => write!(f, "{ticks} overruns in a row"),
            FaultReason::WheelSlip {
                wheel: Some(w),
                accel_rad_s2,
                ..
            } => write!(
                f,
                "wheel {} slips on the ball: it spun up at {accel_rad_s2:.0} rad/s^2",
                w + 1
            ),
            FaultReason::WheelSlip {
                wheel: None,
                spin_rad_s,
                ..
            } => write!(
                f,
                "a wheel slides on the ball: the wheels imply a ball spin of {spin_rad_s:.2} rad/s about the vertical"
            ),
        }
    }
}

/// A request to the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Idle or stopped → armed.
    Arm,
    /// Armed or balancing → stopped.
    Disarm,
    /// Fault → idle.
    Reset,
    /// Idle or stopped → balancing at once at full torque (no ramp): a
    /// simulated robot let go with the controller on.
    Release,
}

/// Why a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// Not while in fault.
    #[error("not while in fault: reset first")]
    InFault,
    /// Not in this mode.
    #[error("not possible in mode {0:?}")]
    WrongMode(Mode),
}

/// The time constant of the low-pass on the commanded and measured
/// currents before they are compared \[s\].
pub const CURRENT_FILTER_S: f64 = 0.05;

/// What a slip found while balancing does (`[safety] slip`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SlipAction {
    /// A fault: zero torque from that tick (as Kugle stops).
    #[default]
    Fault,
    /// A warning: the slip is in the tick's record (the log's `/mode`, the
    /// telemetry's `slip`), and balancing goes on.
    Warn,
}

impl SlipAction {
    /// Its name in the config.
    pub fn name(self) -> &'static str {
        match self {
            SlipAction::Fault => "fault",
            SlipAction::Warn => "warn",
        }
    }
}

/// The limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Tilt beyond which the loop faults \[rad\] (default 20°).
    pub tilt_limit_rad: f64,
    /// How long the torques ramp in when balancing starts \[s\] (default 1 s).
    pub ramp_s: f64,
    /// Overruns in a row that make a fault (default 5).
    pub overrun_streak: u32,
    /// Largest allowed |measured − commanded| current \[A\] (default 1 A).
    pub current_mismatch_a: f64,
    /// Ticks in a row a current mismatch must last to be a fault (default
    /// 5, 25 ms: the current loop's lag and the transport delay make
    /// single-tick mismatches on a noisy torque).
    pub current_mismatch_ticks: u32,
    /// Armed turns to balancing only with the estimated tilt within this
    /// \[rad\] (default 3°, as OpenBallBot's daemon) ...
    pub arm_tilt_rad: f64,
    /// ... and its rate within this \[rad/s\] (default 10°/s) ...
    pub arm_tilt_rate_rad_s: f64,
    /// ... for this long in a row \[s\] (default 0.1 s): an estimate that
    /// has settled, not one passing upright on its way (issue 19: re-armed
    /// 1 s after a fall, balancing began on an estimate 16° off).
    pub arm_settle_s: f64,
    /// Goto targets and waypoints lie within this distance of the start
    /// (the origin of the odometry) \[m\] (default 10).
    pub workspace_radius_m: f64,
    /// A trajectory's length, from the reference through its waypoints,
    /// is at most this \[m\] (default 50).
    pub max_trajectory_m: f64,
    /// At most this many commands are taken in any second (default 10);
    /// disarm is never refused for it.
    pub max_commands_per_s: u32,
    /// The slip detector's thresholds (default Kugle's: 500 rad/s² for
    /// 15 ms; and a ball spin of 1 rad/s). Settings it refuses are
    /// replaced by the defaults (the config refuses them first, naming the
    /// field).
    pub slip: SlipSettings,
    /// What a slip while balancing does (default: a fault).
    pub slip_action: SlipAction,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        Self {
            tilt_limit_rad: 20f64.to_radians(),
            ramp_s: 1.0,
            overrun_streak: 5,
            current_mismatch_a: 1.0,
            current_mismatch_ticks: 5,
            arm_tilt_rad: 3f64.to_radians(),
            arm_tilt_rate_rad_s: 10f64.to_radians(),
            arm_settle_s: 0.1,
            workspace_radius_m: 10.0,
            max_trajectory_m: 50.0,
            max_commands_per_s: 10,
            slip: SlipSettings::default(),
            slip_action: SlipAction::Fault,
        }
    }
}

/// What the loop found this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickFindings {
    /// The estimated tilt from the vertical \[rad\].
    pub tilt_rad: f64,
    /// The estimated tilt's rate, |(ψ̇_x, ψ̇_y)| \[rad/s\].
    pub tilt_rate_rad_s: f64,
    /// A silent sensor link, if any.
    pub silent_sensor: Option<&'static str>,
    /// A sensor link without fresh data, if any.
    pub stale_sensor: Option<&'static str>,
    /// The motor drivers' fault bits (0: none).
    pub motor_fault_bits: u32,
    /// Commanded and measured currents \[A\], when the drivers report them.
    pub currents_a: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Whether this tick overran its deadline.
    pub overran: bool,
    /// The encoders' wheel angles \[rad\] (for the slip detector).
    pub wheel_angle_rad: Vector3<f64>,
    /// The odometry's integrated ball spin about the vertical \[rad\].
    pub ball_spin_rad: f64,
}

/// The state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    limits: SafetyLimits,
    dt_s: f64,
    mode: Mode,
    fault: Option<FaultReason>,
    balancing_s: f64,
    overruns_in_a_row: u32,
    mismatches_in_a_row: u32,
    currents_filtered_a: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Ticks in a row the estimate has been settled upright (any mode).
    settled_ticks: u32,
    slip: SlipDetector,
    /// The slip found this tick, if any.
    last_slip: Option<WheelSlip>,
}

impl Safety {
    /// A state machine in `Idle`, for a loop with sample time `dt_s` \[s\].
    pub fn new(limits: SafetyLimits, dt_s: f64) -> Self {
        let slip = SlipDetector::new_or_default(limits.slip, dt_s);
        Self {
            limits,
            dt_s,
            mode: Mode::Idle,
            fault: None,
            balancing_s: 0.0,
            overruns_in_a_row: 0,
            mismatches_in_a_row: 0,
            currents_filtered_a: None,
            settled_ticks: 0,
            slip,
            last_slip: None,
        }
    }

    /// The slip the detector found this tick (while balancing or not; only
    /// while balancing does it act).
    pub fn slip(&self) -> Option<WheelSlip> {
        self.last_slip
    }

    /// Whether the estimate has been settled upright long enough to start
    /// balancing: within `arm_tilt_rad` and `arm_tilt_rate_rad_s` for
    /// `arm_settle_s` (at least one tick).
    pub fn settled(&self) -> bool {
        let needed = (self.limits.arm_settle_s / self.dt_s).round().max(1.0);
        f64::from(self.settled_ticks) >= needed
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The fault's reason, while in fault.
    pub fn fault(&self) -> Option<FaultReason> {
        self.fault
    }

    /// Handles a request.
    pub fn request(&mut self, r: Request) -> Result<Mode, Refusal> {
        self.mode = match (r, self.mode) {
            (Request::Arm, Mode::Idle | Mode::Stopped) => Mode::Armed,
            (Request::Arm | Request::Disarm | Request::Release, Mode::Fault) => {
                return Err(Refusal::InFault);
            }
            (Request::Release, Mode::Idle | Mode::Stopped) => {
                self.balancing_s = self.limits.ramp_s;
                Mode::Balancing
            }
            (Request::Disarm, Mode::Armed | Mode::Balancing) => Mode::Stopped,
            (Request::Reset, Mode::Fault) => {
                self.fault = None;
                // Every filter and streak starts afresh.
                self.overruns_in_a_row = 0;
                self.mismatches_in_a_row = 0;
                self.currents_filtered_a = None;
                self.slip.reset();
                Mode::Idle
            }
            (_, m) => return Err(Refusal::WrongMode(m)),
        };
        Ok(self.mode)
    }

    fn trip(&mut self, reason: FaultReason) {
        self.mode = Mode::Fault;
        self.fault = Some(reason);
    }

    /// One tick: checks the findings, then returns the torques that may reach
    /// the motors — zero unless balancing, ramped in over the first
    /// `ramp_s`, zero from the tick of a fault on.
    pub fn tick(&mut self, f: &TickFindings, command_nm: &Vector3<f64>) -> Vector3<f64> {
        self.overruns_in_a_row = if f.overran {
            self.overruns_in_a_row + 1
        } else {
            0
        };
        self.last_slip = self.slip.step(
            &f.wheel_angle_rad,
            f.ball_spin_rad,
            bbr_core::estimate::slip::attitude_trusted(f.tilt_rad, f.tilt_rate_rad_s),
        );
        let (mismatch, non_finite_wheel) = match f.currents_a {
            Some((commanded, measured)) => self.filter_currents(&commanded, &measured),
            None => (None, None),
        };
        self.mismatches_in_a_row = if mismatch.is_some() {
            self.mismatches_in_a_row + 1
        } else {
            0
        };
        // A NaN compares false: it is never settled.
        let upright = f.tilt_rad.abs() <= self.limits.arm_tilt_rad
            && f.tilt_rate_rad_s.abs() <= self.limits.arm_tilt_rate_rad_s;
        self.settled_ticks = if upright {
            self.settled_ticks.saturating_add(1)
        } else {
            0
        };
        if matches!(self.mode, Mode::Armed | Mode::Balancing) {
            let finite = f.tilt_rad.is_finite() && command_nm.iter().all(|v| v.is_finite());
            if !finite {
                self.trip(FaultReason::NonFinite);
            } else if let Some(wheel) = non_finite_wheel {
                self.trip(FaultReason::NonFiniteCurrent { wheel });
            } else if let Some(sensor) = f.silent_sensor {
                self.trip(FaultReason::SensorSilent { sensor });
            } else if let Some(sensor) = f.stale_sensor {
                self.trip(FaultReason::StaleData { sensor });
            } else if f.motor_fault_bits != 0 {
                self.trip(FaultReason::MotorFault {
                    bits: f.motor_fault_bits,
                });
            } else if self.overruns_in_a_row >= self.limits.overrun_streak {
                self.trip(FaultReason::OverrunStreak {
                    ticks: self.overruns_in_a_row,
                });
            } else if let Some(slip) = self.last_slip
                && self.mode == Mode::Balancing
                && self.limits.slip_action == SlipAction::Fault
            {
                self.trip(FaultReason::wheel_slip(&slip));
            } else if self.mode == Mode::Balancing && f.tilt_rad.abs() > self.limits.tilt_limit_rad
            {
                self.trip(FaultReason::TiltLimit {
                    tilt_rad: f.tilt_rad,
                    limit_rad: self.limits.tilt_limit_rad,
                });
            } else if let Some((wheel, commanded_a, measured_a)) = mismatch
                && self.mismatches_in_a_row >= self.limits.current_mismatch_ticks
            {
                self.trip(FaultReason::CurrentMismatch {
                    wheel,
                    commanded_a,
                    measured_a,
                });
            }
        }
        if self.mode == Mode::Armed && self.settled() {
            self.mode = Mode::Balancing;
            self.balancing_s = 0.0;
        }
        if self.mode != Mode::Balancing {
            return Vector3::zeros();
        }
        self.balancing_s += self.dt_s;
        command_nm * self.ramp()
    }

    /// Low-passes both currents (τ = 50 ms) and compares them: the wheel
    /// that differs beyond the limit, with the filtered currents, and the
    /// wheel whose current is not finite. The drivers follow the command a
    /// few milliseconds late (transport, current loop), which on a noisy
    /// torque makes large one-tick differences; a motor that does not
    /// follow differs on average. A non-finite current never enters the
    /// filter (a NaN there would switch the check off for good), and a
    /// filter that overflows starts afresh.
    fn filter_currents(
        &mut self,
        commanded: &Vector3<f64>,
        measured: &Vector3<f64>,
    ) -> (Option<(usize, f64, f64)>, Option<usize>) {
        let non_finite = |c: &Vector3<f64>, m: &Vector3<f64>| {
            (0..3).find(|&i| !(c[i].is_finite() && m[i].is_finite()))
        };
        if let Some(wheel) = non_finite(commanded, measured) {
            return (None, Some(wheel));
        }
        let a = (self.dt_s / CURRENT_FILTER_S).min(1.0);
        let (c, m) = match &mut self.currents_filtered_a {
            Some((c, m)) => {
                *c += (commanded - *c) * a;
                *m += (measured - *m) * a;
                (*c, *m)
            }
            None => *self.currents_filtered_a.insert((*commanded, *measured)),
        };
        if let Some(wheel) = non_finite(&c, &m) {
            self.currents_filtered_a = None;
            return (None, Some(wheel));
        }
        let mismatch = (0..3)
            .find(|&i| (c[i] - m[i]).abs() > self.limits.current_mismatch_a)
            .map(|i| (i, c[i], m[i]));
        (mismatch, None)
    }

    /// The factor the torques are multiplied by now: 0 unless balancing,
    /// rising to 1 over the first `ramp_s` of balancing.
    pub fn ramp(&self) -> f64 {
        if self.mode != Mode::Balancing {
            0.0
        } else if self.limits.ramp_s > 0.0 {
            (self.balancing_s / self.limits.ramp_s).min(1.0)
        } else {
            1.0
        }
    }

    /// The limits.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    /// The ticks an upright estimate takes to settle: 0.1 s at 200 Hz.
    const SETTLE_TICKS: usize = 20;

    /// A state machine in idle whose estimate has settled upright.
    fn fresh() -> Safety {
        let mut s = Safety::new(SafetyLimits::default(), DT);
        for _ in 0..SETTLE_TICKS {
            s.tick(&TickFindings::default(), &Vector3::zeros());
        }
        assert!(s.settled());
        s
    }

    fn balancing() -> Safety {
        let mut s = fresh();
        s.request(Request::Arm).unwrap();
        s.tick(&TickFindings::default(), &Vector3::zeros());
        assert_eq!(s.mode(), Mode::Balancing);
        s
    }

    #[test]
    fn zero_torque_until_armed_and_a_one_second_ramp() {
        let mut s = fresh();
        let tau = Vector3::new(1.0, -2.0, 0.5);
        assert_eq!(s.tick(&TickFindings::default(), &tau), Vector3::zeros());
        s.request(Request::Arm).unwrap();
        let first = s.tick(&TickFindings::default(), &tau);
        assert!((first - tau * (DT / 1.0)).norm() < 1e-12, "{first}");
        let mut last = first;
        for _ in 0..199 {
            last = s.tick(&TickFindings::default(), &tau);
        }
        assert!((last - tau).norm() < 1e-12, "full torque after 1 s: {last}");
        let halfway = {
            let mut t = balancing();
            let mut out = Vector3::zeros();
            for _ in 0..100 {
                out = t.tick(&TickFindings::default(), &tau);
            }
            out
        };
        // balancing() ran one tick already: 101 ticks of the 200-tick ramp.
        assert!((halfway - tau * (101.0 * DT)).norm() < 1e-12, "{halfway}");
    }

    #[test]
    fn every_fault_zeroes_the_torque_in_the_same_tick_with_its_reason() {
        let tau = Vector3::new(1.0, 1.0, 1.0);
        let cases: [(TickFindings, Vector3<f64>, &str); 6] = [
            (
                TickFindings {
                    tilt_rad: 0.4,
                    ..Default::default()
                },
                tau,
                "tilt 22.9 deg beyond the limit of 20.0 deg",
            ),
            (
                TickFindings {
                    silent_sensor: Some("imu"),
                    ..Default::default()
                },
                tau,
                "the imu link is silent",
            ),
            (
                TickFindings {
                    stale_sensor: Some("motors"),
                    ..Default::default()
                },
                tau,
                "no fresh motors data for the link's timeout (its frames still come)",
            ),
            (
                TickFindings {
                    motor_fault_bits: 0x4,
                    ..Default::default()
                },
                tau,
                "motor fault bits 0x0004",
            ),
            (
                TickFindings::default(),
                Vector3::new(f64::NAN, 0.0, 0.0),
                "a NaN or infinity in the estimate or the command",
            ),
            (
                TickFindings {
                    tilt_rad: f64::INFINITY,
                    ..Default::default()
                },
                tau,
                "a NaN or infinity in the estimate or the command",
            ),
        ];
        for (findings, command, reason) in cases {
            let mut s = balancing();
            let out = s.tick(&findings, &command);
            assert_eq!(out, Vector3::zeros(), "{reason}");
            assert_eq!(s.mode(), Mode::Fault);
            assert_eq!(s.fault().unwrap().to_string(), reason);
            // Zero from then on, even when all is well again.
            assert_eq!(s.tick(&TickFindings::default(), &tau), Vector3::zeros());
        }
        // A current mismatch is a fault once it has lasted 5 ticks.
        let mismatch = TickFindings {
            currents_a: Some((Vector3::new(1.0, 1.0, 1.0), Vector3::new(1.0, 3.0, 1.0))),
            ..Default::default()
        };
        let mut s = balancing();
        for _ in 0..4 {
            s.tick(&mismatch, &tau);
        }
        s.tick(&TickFindings::default(), &tau);
        for _ in 0..4 {
            assert_ne!(
                s.tick(&mismatch, &tau),
                Vector3::zeros(),
                "a streak restarts"
            );
        }
        assert_eq!(s.tick(&mismatch, &tau), Vector3::zeros());
        assert_eq!(
            s.fault().unwrap().to_string(),
            "wheel 2 current 3.00 A, commanded 1.00 A"
        );
        let mut s = balancing();
        for i in 0..5 {
            let out = s.tick(
                &TickFindings {
                    overran: true,
                    ..Default::default()
                },
                &tau,
            );
            assert_eq!(out == Vector3::zeros(), i == 4, "tick {i}");
        }
        assert_eq!(s.fault().unwrap().to_string(), "5 overruns in a row");
    }

    #[test]
    fn leaving_fault_needs_a_reset_and_requests_are_refused_with_a_reason() {
        let mut s = balancing();
        s.tick(
            &TickFindings {
                motor_fault_bits: 1,
                ..Default::default()
            },
            &Vector3::zeros(),
        );
        assert_eq!(s.request(Request::Arm), Err(Refusal::InFault));
        assert_eq!(
            Refusal::InFault.to_string(),
            "not while in fault: reset first"
        );
        assert_eq!(s.request(Request::Reset), Ok(Mode::Idle));
        assert!(s.fault().is_none());
        assert_eq!(
            s.request(Request::Reset),
            Err(Refusal::WrongMode(Mode::Idle))
        );
        assert_eq!(
            s.request(Request::Disarm),
            Err(Refusal::WrongMode(Mode::Idle))
        );
        s.request(Request::Arm).unwrap();
        assert_eq!(s.request(Request::Disarm), Ok(Mode::Stopped));
        assert_eq!(
            s.tick(&TickFindings::default(), &Vector3::new(1.0, 0.0, 0.0)),
            Vector3::zeros()
        );
        assert_eq!(s.request(Request::Arm), Ok(Mode::Armed));
    }

    #[test]
    fn a_nan_or_infinite_current_is_a_fault_of_its_own_and_reset_clears_the_filter() {
        let ok = Vector3::new(0.5, -0.5, 0.2);
        let with = |c: Vector3<f64>, m: Vector3<f64>| TickFindings {
            currents_a: Some((c, m)),
            ..Default::default()
        };
        let tau = Vector3::new(1.0, 1.0, 1.0);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for (commanded, wheel) in [(true, 0), (false, 2)] {
                let mut c = ok;
                let mut m = ok;
                if commanded {
                    c[wheel] = bad;
                } else {
                    m[wheel] = bad;
                }
                let mut s = balancing();
                s.tick(&with(ok, ok), &tau);
                assert_eq!(s.tick(&with(c, m), &tau), Vector3::zeros(), "{bad}");
                assert_eq!(
                    s.fault(),
                    Some(FaultReason::NonFiniteCurrent { wheel }),
                    "{bad}"
                );
                // After a reset the check works: a dead motor is found.
                s.request(Request::Reset).unwrap();
                s.request(Request::Arm).unwrap();
                let dead = with(Vector3::new(2.0, 0.0, 0.0), Vector3::zeros());
                let mut ticks = 0;
                while s.mode() != Mode::Fault && ticks < 100 {
                    s.tick(&dead, &tau);
                    ticks += 1;
                }
                assert!(
                    matches!(
                        s.fault(),
                        Some(FaultReason::CurrentMismatch { wheel: 0, .. })
                    ),
                    "{bad}: {:?} after {ticks} ticks",
                    s.fault()
                );
            }
        }
        // A NaN while idle does not poison the filter for later.
        let mut s = fresh();
        s.tick(&with(Vector3::repeat(f64::NAN), ok), &tau);
        assert_eq!(s.mode(), Mode::Idle);
        s.request(Request::Arm).unwrap();
        let dead = with(Vector3::new(0.0, 2.0, 0.0), Vector3::zeros());
        for _ in 0..100 {
            s.tick(&dead, &tau);
        }
        assert!(matches!(
            s.fault(),
            Some(FaultReason::CurrentMismatch { wheel: 1, .. })
        ));
        // A current so large that the filter overflows is refused too.
        let mut s = balancing();
        s.tick(&with(Vector3::repeat(1e308), Vector3::repeat(-1e308)), &tau);
        s.tick(&with(Vector3::repeat(-1e308), Vector3::repeat(1e308)), &tau);
        assert!(
            matches!(s.fault(), Some(FaultReason::NonFiniteCurrent { .. })),
            "{:?}",
            s.fault()
        );
    }

    #[test]
    fn armed_waits_for_an_estimate_settled_upright() {
        let tau = Vector3::new(1.0, 0.0, 0.0);
        let at = |tilt_deg: f64, rate_deg_s: f64| TickFindings {
            tilt_rad: tilt_deg.to_radians(),
            tilt_rate_rad_s: rate_deg_s.to_radians(),
            ..Default::default()
        };
        // Issue 19: re-armed after a fall on an estimate 16 deg off. Within
        // the 20 deg fault limit, but not settled: it waits, torque zero.
        let mut s = Safety::new(SafetyLimits::default(), DT);
        s.request(Request::Arm).unwrap();
        for _ in 0..400 {
            assert_eq!(s.tick(&at(16.0, 0.0), &tau), Vector3::zeros());
        }
        assert_eq!(s.mode(), Mode::Armed, "16 deg is no fault before balancing");
        // Upright but swinging through: not settled.
        for _ in 0..400 {
            s.tick(&at(1.0, 30.0), &tau);
        }
        assert_eq!(s.mode(), Mode::Armed);
        // Each of 3.1 deg or 10.5 deg/s breaks the settling; 2.9 deg at
        // 9.5 deg/s for 0.1 s (20 ticks) starts balancing on the 20th.
        for (tilt, rate) in [(3.1, 0.0), (0.0, 10.5)] {
            for _ in 0..SETTLE_TICKS - 1 {
                s.tick(&at(2.9, 9.5), &tau);
            }
            s.tick(&at(tilt, rate), &tau);
            assert_eq!(s.mode(), Mode::Armed, "{tilt} deg, {rate} deg/s");
        }
        for i in 1..=SETTLE_TICKS {
            let out = s.tick(&at(2.9, 9.5), &tau);
            let balancing = i == SETTLE_TICKS;
            assert_eq!(s.mode() == Mode::Balancing, balancing, "tick {i}");
            assert_eq!(out == Vector3::zeros(), !balancing, "tick {i}");
        }
        // A NaN estimate never counts as settled.
        let mut s = Safety::new(SafetyLimits::default(), DT);
        for _ in 0..100 {
            s.tick(&at(f64::NAN, 0.0), &Vector3::zeros());
        }
        assert!(!s.settled());
        // Settled before the arm counts: a robot held upright starts at once.
        let mut s = fresh();
        s.request(Request::Arm).unwrap();
        s.tick(&at(0.5, 1.0), &tau);
        assert_eq!(s.mode(), Mode::Balancing);
    }

    #[test]
    fn a_late_noisy_current_is_no_mismatch_but_a_dead_motor_is() {
        // Commanded ±1.5 A of white noise around 0.3 A, measured 2 ticks
        // late: one-tick differences reach 3 A, the average none.
        let mut seed = 12345u64;
        let mut noise = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.0
        };
        let mut s = balancing();
        let mut history = [Vector3::zeros(); 3];
        for _ in 0..2000 {
            let c = Vector3::new(0.3 + noise(), noise(), -0.3 + noise());
            history.rotate_right(1);
            history[0] = c;
            let f = TickFindings {
                currents_a: Some((c, history[2])),
                ..Default::default()
            };
            s.tick(&f, &Vector3::new(1.0, 1.0, 1.0));
        }
        assert_eq!(s.mode(), Mode::Balancing, "{:?}", s.fault());
        // Wheel 3 stops following: its current reads 0 while 2 A is asked.
        let mut ticks = 0;
        while s.mode() == Mode::Balancing && ticks < 200 {
            let c = Vector3::new(noise(), noise(), 2.0 + noise());
            let m = Vector3::new(c[0], c[1], 0.0);
            let f = TickFindings {
                currents_a: Some((c, m)),
                ..Default::default()
            };
            s.tick(&f, &Vector3::new(1.0, 1.0, 1.0));
            ticks += 1;
        }
        assert_eq!(s.mode(), Mode::Fault);
        assert!(matches!(
            s.fault(),
            Some(FaultReason::CurrentMismatch { wheel: 2, .. })
        ));
        assert!(ticks < 40, "found after {ticks} ticks");
    }
}
