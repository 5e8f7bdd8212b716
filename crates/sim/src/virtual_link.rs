//! The simulated robot in the loop's own process, as a [`RobotLink`]: what
//! `bbr sim` and `bbr run --virtual` drive. Each `actuate` integrates the plant over one loop
//! period (1 kHz RK4 with the sensor and motor models of `bbr sim`), so the
//! loop runs in real time against it without serial ports, and its timing
//! can be measured on any machine.
//!
//! Faults can be injected (a silent or stale IMU or motor link, motor
//! fault bits, a current mismatch, a NaN from the gyro, slow ticks, a
//! push), for the tests of the safety state machine and for trying the
//! daemon's reactions; [`Injection::parse_line`] reads one from a line
//! (`bbr run --virtual --inject-stdin`).
//!
//! With [`VirtualLink::with_harness`] the body hangs in a harness: it is
//! caught where it is when the loop commands zero torque for
//! [`CATCH_TICKS`] ticks in a row (a fault, a stop, idle or armed), then
//! stood up at [`RIGHTING_DEG_S`] (as an operator rights the robot before
//! arming it again), and let go at the first non-zero torque. Held, the
//! plant is not integrated, the IMU samples the held pose (the gyro reads
//! no rate) and no current flows. So a fault does not end in a fall, and
//! reset and arm recover from it: the arm waits until the estimate has
//! settled upright.

use crate::robot::SimRobot;
use crate::scenario::Scenario;
use bbr_plant::model3d::ExternalForce;
use bbr_robot::frame::SensorFrame;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LinkStatus;
use nalgebra::Vector3;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Ticks of zero torque in a row after which the harness catches the body.
pub const CATCH_TICKS: u32 = 2;

/// How fast the harness stands a caught body up \[deg/s\].
pub const RIGHTING_DEG_S: f64 = 20.0;

/// A fault to inject into the virtual robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Injection {
    /// The IMU link reports itself silent.
    SilentImu,
    /// The motor link reports itself silent.
    SilentMotors,
    /// The IMU link reports frames without fresh samples (heartbeats only).
    StaleImu,
    /// The motor link reports frames without fresh feedback.
    StaleMotors,
    /// The motor drivers report these fault bits.
    MotorFaultBits(u32),
    /// The measured currents are off by this much \[A\].
    CurrentOffsetA(f64),
    /// The gyro reads NaN.
    NanGyro,
    /// A horizontal force on the body at 0.6 m above the ball's centre \[N\]
    /// (x, y), while the injection lasts.
    Push([f64; 2]),
    /// Each tick's `sense` takes this long \[ms\] (a busy wait: the tick's
    /// computation overruns its period).
    SlowTicksMs(f64),
}

/// A line that names no [`Injection`].
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error(
    "not an injection: {line:?} ({why}); one of silent_imu, silent_motors, stale_imu, stale_motors, motor_fault BITS, current_offset_a A, nan_gyro, push FX_N FY_N, slow_ticks_ms MS, clear"
)]
pub struct ParseInjectionError {
    /// The line.
    pub line: String,
    /// What is wrong with it.
    pub why: &'static str,
}

/// The longest slow tick an injection may ask for \[ms\].
pub const MAX_SLOW_TICK_MS: f64 = 100.0;
/// The strongest push an injection may ask for \[N\].
pub const MAX_PUSH_N: f64 = 1000.0;
/// The largest current offset an injection may ask for \[A\].
pub const MAX_CURRENT_OFFSET_A: f64 = 100.0;

impl Injection {
    /// Reads a line: an injection's name and its numbers, or `clear`
    /// (`Ok(None)`). Numbers must be finite and within the `MAX_` bounds.
    pub fn parse_line(line: &str) -> Result<Option<Self>, ParseInjectionError> {
        let err = |why| ParseInjectionError {
            line: line.to_string(),
            why,
        };
        let mut words = line.split_whitespace();
        let name = words.next().ok_or_else(|| err("empty"))?;
        let mut number = |max: f64| -> Result<f64, ParseInjectionError> {
            let v: f64 = words
                .next()
                .ok_or_else(|| err("a number is missing"))?
                .parse()
                .map_err(|_| err("not a number"))?;
            if v.is_finite() && v.abs() <= max {
                Ok(v)
            } else {
                Err(err("a number is out of range"))
            }
        };
        let injection = match name {
            "clear" => None,
            "silent_imu" => Some(Self::SilentImu),
            "silent_motors" => Some(Self::SilentMotors),
            "stale_imu" => Some(Self::StaleImu),
            "stale_motors" => Some(Self::StaleMotors),
            "nan_gyro" => Some(Self::NanGyro),
            "motor_fault" => {
                let bits = number(f64::from(u32::MAX))?;
                if bits.fract() != 0.0 || bits < 1.0 {
                    return Err(err("the bits are a positive integer"));
                }
                Some(Self::MotorFaultBits(bits as u32))
            }
            "current_offset_a" => Some(Self::CurrentOffsetA(number(MAX_CURRENT_OFFSET_A)?)),
            "push" => Some(Self::Push([number(MAX_PUSH_N)?, number(MAX_PUSH_N)?])),
            "slow_ticks_ms" => {
                let ms = number(MAX_SLOW_TICK_MS)?;
                if ms <= 0.0 {
                    return Err(err("a slow tick takes a positive time"));
                }
                Some(Self::SlowTicksMs(ms))
            }
            _ => return Err(err("unknown name")),
        };
        if words.next().is_some() {
            return Err(err("too many words"));
        }
        Ok(injection)
    }
}

/// The simulated robot as the daemon's link.
pub struct VirtualLink {
    robot: SimRobot,
    torque_constant_nm_a: f64,
    /// The last commands, newest first: the drivers follow the one
    /// `delay_samples` before the newest.
    commands_nm: [Vector3<f64>; 8],
    delay_samples: usize,
    injection: Option<Injection>,
    scenario: Option<Scenario>,
    /// Whether the body hangs in a harness.
    harness: bool,
    /// Zero-torque ticks in a row so far.
    zero_ticks: u32,
    /// Caught by the harness (held).
    held: bool,
}

impl VirtualLink {
    /// A link over `robot`, whose motors give `torque_constant_nm_a` of
    /// wheel torque per ampere and take each command `delay_samples` ticks
    /// late.
    pub fn new(robot: SimRobot, torque_constant_nm_a: f64, delay_samples: usize) -> Self {
        Self {
            robot,
            torque_constant_nm_a,
            commands_nm: [Vector3::zeros(); 8],
            delay_samples: delay_samples.min(7),
            injection: None,
            scenario: None,
            harness: false,
            zero_ticks: 0,
            held: false,
        }
    }

    /// The body in a harness that catches it when the loop lets go (zero
    /// torque for [`CATCH_TICKS`] ticks) and frees it at the next torque.
    pub fn with_harness(mut self) -> Self {
        self.harness = true;
        self
    }

    /// Whether the harness holds the body now.
    pub fn held(&self) -> bool {
        self.held
    }

    /// The robot under `scenario`'s disturbances: its pushes and its
    /// torque offset on the wheels (its initial state is the robot's, its
    /// reference the supervisor's).
    pub fn with_scenario(mut self, scenario: Scenario) -> Self {
        self.scenario = Some(scenario);
        self
    }

    /// Injects a fault from the next tick on (`None`: clears it).
    pub fn inject(&mut self, injection: Option<Injection>) {
        self.injection = injection;
    }

    /// The simulated robot.
    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }
}

impl RobotLink for VirtualLink {
    fn sense(&mut self) -> SensorFrame {
        if let Some(Injection::SlowTicksMs(ms)) = self.injection {
            // The injected fault is the overrun itself: a busy wait.
            let until =
                Instant::now() + Duration::from_secs_f64(ms.clamp(0.0, MAX_SLOW_TICK_MS) * 1e-3);
            while Instant::now() < until {
                std::hint::spin_loop();
            }
        }
        let mut frame = self.robot.sense();
        if self.held {
            // Held still: the gyro reads no rate (the plant's last sample
            // was of the body still moving).
            frame.gyro_rad_s[..frame.gyro_count].fill(Vector3::zeros());
        }
        if self.injection == Some(Injection::NanGyro) {
            frame.gyro_rad_s[..frame.gyro_count].fill(Vector3::repeat(f64::NAN));
        }
        frame
    }

    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        self.commands_nm.rotate_right(1);
        self.commands_nm[0] = *wheel_nm;
        let t_s = self.robot.t_ns() as f64 * 1e-9;
        let push = match (self.injection, &self.scenario) {
            (Some(Injection::Push([fx, fy])), _) => ExternalForce {
                force_world_n: Vector3::new(fx, fy, 0.0),
                height_m: 0.6,
            },
            (_, Some(s)) => s.push(t_s),
            (_, None) => ExternalForce::default(),
        };
        let offset_nm = self
            .scenario
            .as_ref()
            .map_or(Vector3::zeros(), |s| s.torque_offset_nm);
        if self.harness {
            if wheel_nm.iter().all(|t| *t == 0.0) {
                self.zero_ticks = self.zero_ticks.saturating_add(1);
                if self.zero_ticks >= CATCH_TICKS {
                    self.held = true;
                }
            } else {
                self.zero_ticks = 0;
                self.held = false;
            }
            if self.held {
                let tick_s = self.robot.tick_s();
                self.robot.right_by(RIGHTING_DEG_S.to_radians() * tick_s);
                return;
            }
        }
        self.robot.step(wheel_nm, &offset_nm, &push);
    }

    fn status(&mut self) -> LinkStatus {
        let k = self.torque_constant_nm_a;
        // Held, the motors carry no current.
        let mut measured = if self.held {
            Vector3::zeros()
        } else {
            self.robot.measured_current_a()
        };
        let mut status = LinkStatus {
            silent_sensor: None,
            stale_sensor: None,
            motor_fault_bits: 0,
            currents_a: None,
        };
        match self.injection {
            Some(Injection::SilentImu) => status.silent_sensor = Some("imu"),
            Some(Injection::SilentMotors) => status.silent_sensor = Some("motors"),
            Some(Injection::StaleImu) => status.stale_sensor = Some("imu"),
            Some(Injection::StaleMotors) => status.stale_sensor = Some("motors"),
            Some(Injection::MotorFaultBits(bits)) => status.motor_fault_bits = bits,
            Some(Injection::CurrentOffsetA(a)) => measured += Vector3::repeat(a),
            _ => {}
        }
        if k.is_finite() && k > 0.0 {
            // The drivers' current now follows the command sent
            // `delay_samples` ticks before the last.
            let followed = self.commands_nm[self.delay_samples];
            status.currents_a = Some((followed / k, measured));
        }
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injections_read_from_their_lines() {
        let ok = |l: &str| Injection::parse_line(l).unwrap();
        assert_eq!(ok("clear"), None);
        assert_eq!(ok("stale_imu"), Some(Injection::StaleImu));
        assert_eq!(ok(" motor_fault 32 "), Some(Injection::MotorFaultBits(32)));
        assert_eq!(
            ok("current_offset_a -3"),
            Some(Injection::CurrentOffsetA(-3.0))
        );
        assert_eq!(ok("push 40 -10"), Some(Injection::Push([40.0, -10.0])));
        assert_eq!(ok("slow_ticks_ms 8"), Some(Injection::SlowTicksMs(8.0)));
        for bad in [
            "",
            "jump",
            "push 40",
            "push 40 nan",
            "push 1e6 0",
            "motor_fault 0",
            "motor_fault 1.5",
            "slow_ticks_ms 0",
            "slow_ticks_ms 1e3",
            "nan_gyro 1",
        ] {
            let e = Injection::parse_line(bad).unwrap_err();
            assert_eq!(e.line, bad);
        }
    }
}
