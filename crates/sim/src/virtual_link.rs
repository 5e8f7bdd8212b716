//! The simulated robot in the loop's own process, as a [`RobotLink`]: what
//! `bbr sim` and `bbr run --virtual` drive. Each `actuate` integrates the plant over one loop
//! period (1 kHz RK4 with the sensor and motor models of `bbr sim`), so the
//! loop runs in real time against it without serial ports, and its timing
//! can be measured on any machine.
//!
//! Faults can be injected (a silent IMU, motor fault bits, a current
//! mismatch, a NaN from the gyro, a push), for the tests of the safety
//! state machine and for trying the daemon's reactions.

use crate::robot::SimRobot;
use crate::scenario::Scenario;
use bbr_plant::model3d::ExternalForce;
use bbr_robot::frame::SensorFrame;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LinkStatus;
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
    scenario: Option<Scenario>,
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
        }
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
        let mut frame = self.robot.sense();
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
        self.robot.step(wheel_nm, &offset_nm, &push);
    }

    fn status(&mut self) -> LinkStatus {
        let k = self.torque_constant_nm_a;
        let mut measured = self.robot.measured_current_a();
        let mut status = LinkStatus {
            silent_sensor: None,
            stale_sensor: None,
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
