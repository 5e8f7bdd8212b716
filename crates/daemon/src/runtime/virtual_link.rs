//! `bbr run --virtual`: the simulated robot in the daemon's own process, as
//! a [`RobotLink`]. Each `actuate` integrates the plant over one loop
//! period (1 kHz RK4 with the sensor and motor models of `bbr sim`), so the
//! loop runs in real time against it without serial ports, and its timing
//! can be measured on any machine.
//!
//! Faults can be injected (a silent IMU, motor fault bits, a current
//! mismatch, a NaN from the gyro, a push), for the tests of the safety
//! state machine and for trying the daemon's reactions.

use super::frame::SensorFrame;
use super::link::RobotLink;
use super::loop_record::LinkStatus;
use crate::sim::robot::SimRobot;
use bbr_plant::model3d::ExternalForce;
use nalgebra::Vector3;

/// A fault to inject into the virtual robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Injection {
    /// The IMU link reports itself silent.
    SilentImu,
    /// The motor drivers report these fault bits.
    MotorFaultBits(u32),
    /// The measured currents are off by this much \[A\].
    CurrentOffsetA(f64),
    /// The gyro reads NaN.
    NanGyro,
    /// A horizontal force on the body at 0.6 m above the ball's centre \[N\]
    /// (x, y), while the injection lasts.
    Push([f64; 2]),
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
        }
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
        let mut frame = self.robot.sense();
        if self.injection == Some(Injection::NanGyro) {
            frame.gyro_rad_s[..frame.gyro_count].fill(Vector3::repeat(f64::NAN));
        }
        frame
    }

    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        self.commands_nm.rotate_right(1);
        self.commands_nm[0] = *wheel_nm;
        let push = match self.injection {
            Some(Injection::Push([fx, fy])) => ExternalForce {
                force_world_n: Vector3::new(fx, fy, 0.0),
                height_m: 0.6,
            },
            _ => ExternalForce::default(),
        };
        self.robot.step(wheel_nm, &Vector3::zeros(), &push);
    }

    fn status(&mut self) -> LinkStatus {
        let k = self.torque_constant_nm_a;
        let mut measured = self.robot.measured_current_a();
        let mut status = LinkStatus {
            silent_sensor: None,
            motor_fault_bits: 0,
            currents_a: None,
        };
        match self.injection {
            Some(Injection::SilentImu) => status.silent_sensor = Some("imu"),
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
