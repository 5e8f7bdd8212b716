//! Shared by the log and replay tests: the daemon's loop (estimator,
//! controller, safety state machine) against the simulated robot, one
//! [`LoopRecord`] per tick, as the daemon will produce them.

#![allow(dead_code)]

use bbr_core::control::{Reference, StateVector};
use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_log::LogHeader;
use bbr_plant::BallBot;
use bbr_plant::model3d::{ExternalForce, State};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::build_law;
use bbr_robot::assemble::{LoopChoices, build_loop};
use bbr_robot::control_loop::{ControlLoop, ControllerKind};
use bbr_robot::loop_record::{LinkStatus, LoopRecord, TickTiming};
use bbr_robot::safety::{Request, Safety, SafetyLimits, TickFindings};
use bbr_sim::robot::SimRobot;
use nalgebra::Vector3;
use std::path::PathBuf;

/// The loop's rate \[Hz\] (the embedded config's).
pub const RATE_HZ: f64 = 200.0;

/// A directory for the tests' files.
pub fn out_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The loop against the simulated robot.
pub struct SimLoop {
    pub header: LogHeader,
    model: BallBot,
    config: Config,
    control: ControlLoop,
    safety: Safety,
    robot: SimRobot,
    controller: ControllerKind,
    tick: u64,
    tick_ns: u64,
    /// Switch to this controller at this tick.
    pub switch_at: Option<(u64, ControllerKind)>,
}

impl SimLoop {
    /// The embedded config, the `thesis` sensor profile, `choices`; the
    /// robot starts tilted 2° and the loop is armed.
    pub fn new(choices: LoopChoices, seed: u64) -> Self {
        let config = Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap();
        let params = config.robot_params().unwrap();
        let kinematics = config.model.kinematics;
        let model = BallBot::new(params.model, kinematics);
        let profile = SensorProfile::thesis();
        let control = build_loop(&model, &config.lqr, &choices, &profile).unwrap();
        assert_eq!(config.lqr.loop_rate_hz, RATE_HZ);
        let dt_s = 1.0 / RATE_HZ;
        let mut safety = Safety::new(SafetyLimits::default(), dt_s);
        safety.request(Request::Arm).unwrap();
        let mut x0 = State::zeros();
        x0[2] = 2f64.to_radians();
        let robot = SimRobot::new(params.model, kinematics, &profile, seed, x0, RATE_HZ).unwrap();
        let header = LogHeader::new(
            "tests: SimLoop".into(),
            EMBEDDED_NAME.into(),
            EMBEDDED_CONFIG.into(),
            kinematics,
            profile,
            choices.clone(),
            RATE_HZ,
        );
        Self {
            header,
            model,
            controller: choices.controller,
            config,
            control,
            safety,
            robot,
            tick: 0,
            tick_ns: (1e9 / RATE_HZ).round() as u64,
            switch_at: None,
        }
    }

    /// One tick: sense, estimate, control, safety, actuate; the record.
    pub fn step(&mut self) -> LoopRecord {
        if let Some((at, kind)) = self.switch_at
            && at == self.tick
        {
            let choices = LoopChoices {
                controller: kind,
                ..self.header.choices.clone()
            };
            self.control
                .replace_law(build_law(&self.model, &self.config.lqr, &choices, kind).unwrap());
            self.controller = kind;
        }
        let t_ns = self.tick * self.tick_ns;
        let t_s = t_ns as f64 * 1e-9;
        let frame = self.robot.sense();
        // A slow circle of 5 cm: the reference moves the robot.
        let mut reference = Reference::default();
        let w = 0.5;
        reference.state[0] = 0.05 * (w * t_s).sin();
        reference.state[1] = 0.05 * (1.0 - (w * t_s).cos());
        reference.state[5] = 0.05 * w * (w * t_s).cos();
        reference.state[6] = 0.05 * w * (w * t_s).sin();
        reference.accel_m_s2 = [
            -0.05 * w * w * (w * t_s).sin(),
            0.05 * w * w * (w * t_s).cos(),
        ];
        let out = self.control.tick(&frame, &reference, &StateVector::zeros());
        let e = &out.estimate;
        let tilt = (e[2].cos() * e[3].cos()).clamp(-1.0, 1.0).acos();
        let link = LinkStatus {
            silent_sensor: None,
            stale_sensor: None,
            motor_fault_bits: 0,
            currents_a: self.tick.is_multiple_of(3).then(|| {
                (
                    out.wheel_nm * 2.0,
                    out.wheel_nm * 2.0 + Vector3::new(0.01, -0.02, 0.003),
                )
            }),
        };
        let findings = TickFindings {
            tilt_rad: tilt,
            tilt_rate_rad_s: e[7].hypot(e[8]),
            silent_sensor: None,
            stale_sensor: None,
            motor_fault_bits: 0,
            currents_a: None,
            overran: false,
            wheel_angle_rad: frame.wheel_angle_rad,
            ball_spin_rad: self.control.ball_spin_rad(),
        };
        let command_nm = self.safety.tick(&findings, &out.wheel_nm);
        self.control.scale_applied_torque(self.safety.ramp());
        let rec = LoopRecord {
            tick: self.tick,
            t_ns,
            frame,
            reference,
            measurement_offset: bbr_core::control::StateVector::zeros(),
            controller: self.controller,
            output: out,
            command_nm,
            ramp: self.safety.ramp(),
            mode: self.safety.mode(),
            fault: self.safety.fault(),
            slip: self.safety.slip(),
            link,
            timing: TickTiming {
                deadline_ns: t_ns,
                wake_latency_ns: 20_000 + (self.tick * 7919) % 50_000,
                compute_ns: 30_000 + (self.tick * 104_729) % 20_000,
                overran: self.tick.is_multiple_of(97),
                missed_ticks: self.tick / 500,
                overruns: self.tick / 97 + 1,
            },
            log_dropped: 0,
            command: (self.tick % 50 == 7).then_some(bbr_robot::loop_record::CommandNote {
                kind: bbr_robot::loop_record::CommandKind::ALL[(self.tick / 50) as usize % 7],
                accepted: self.tick % 100 < 50,
            }),
        };
        self.robot
            .step(&command_nm, &Vector3::zeros(), &ExternalForce::default());
        self.tick += 1;
        rec
    }

    /// `n` ticks.
    pub fn run(&mut self, n: usize) -> Vec<LoopRecord> {
        (0..n).map(|_| self.step()).collect()
    }
}
