//! Runs a scenario: the control loop against the simulated robot on the
//! simulated clock, one record per tick.

use super::record::TickRecord;
use super::robot::SimRobot;
use super::scenario::{Scenario, ScenarioKind};
use super::summary::{Summary, SummaryBuilder};
use crate::design::lqr::LqrConfig;
use crate::runtime::assemble::{LoopChoices, MpcPlannerMode, build_loop};
use crate::runtime::clock::{Clock, SimClock};
use crate::runtime::frame::SensorFrame;
use crate::runtime::link::RobotLink;
use bbr_core::mpc::ReferencePreview;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::{BallBot, Kinematics, ModelParams};
use nalgebra::Vector3;
use std::time::Instant;

/// Stop integrating once the body lies this far over \[rad\]: it has long
/// fallen (the floor is not modelled).
const STOP_TILT_RAD: f64 = 1.2;

/// What a run needs.
#[derive(Debug, Clone)]
pub struct SimSetup {
    /// The robot's parameters.
    pub params: ModelParams,
    /// The model's kinematics (the plant's and the controller design's).
    pub kinematics: Kinematics,
    /// The LQR weights and the loop rate.
    pub lqr: LqrConfig,
    /// The loop's choices.
    pub choices: LoopChoices,
    /// The sensors' noise profile and its name.
    pub profile: SensorProfile,
    /// The profile's name, for the summary.
    pub noise_name: String,
    /// The noise seed.
    pub seed: u64,
}

/// The simulated robot under a scenario's disturbances, as the loop sees it.
pub struct SimLink<'a> {
    robot: SimRobot,
    scenario: &'a Scenario,
    clock: SimClock,
    tick_ns: u64,
}

impl SimLink<'_> {
    /// The robot.
    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }
}

impl RobotLink for SimLink<'_> {
    fn sense(&mut self) -> SensorFrame {
        self.robot.sense()
    }

    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        let t_s = self.clock.now_ns() as f64 * 1e-9;
        self.robot.step(
            wheel_nm,
            &self.scenario.torque_offset_nm,
            &self.scenario.push(t_s),
        );
        self.clock.advance_ns(self.tick_ns);
    }
}

/// Runs `scenario`; `on_record` sees every tick's record (for the log and
/// the pictures). Deterministic: the same setup gives the same records.
pub fn run(
    setup: &SimSetup,
    scenario: &Scenario,
    mut on_record: impl FnMut(&TickRecord),
) -> anyhow::Result<Summary> {
    let model = BallBot::new(setup.params, setup.kinematics);
    // The MPC's planner is stepped on the simulated clock: deterministic.
    let choices = LoopChoices {
        mpc_planner: MpcPlannerMode::Inline,
        ..setup.choices.clone()
    };
    let mut control = build_loop(&model, &setup.lqr, &choices, &setup.profile)?;
    let mpc_step_s = setup.choices.mpc.step_s;
    let preview_len = control.mpc().map(|m| m.horizon_len());
    let robot = SimRobot::new(
        setup.params,
        setup.kinematics,
        &setup.profile,
        setup.seed,
        scenario.initial_state(),
        setup.lqr.loop_rate_hz,
    )?;
    let dt_s = 1.0 / setup.lqr.loop_rate_hz;
    let mut link = SimLink {
        robot,
        scenario,
        clock: SimClock::new(),
        tick_ns: (dt_s * 1e9).round() as u64,
    };
    let ticks = (scenario.duration_s / dt_s).round() as u64;
    let setpoint = scenario.setpoint_m();
    let move_start = scenario.move_start_s();
    let mut summary = SummaryBuilder::new(dt_s);
    let wall = Instant::now();
    for tick in 0..ticks {
        let t_s = link.clock.now_ns() as f64 * 1e-9;
        let frame = link.sense();
        let reference = scenario.reference(t_s);
        let preview = preview_len.map(|n| {
            ReferencePreview::from_fn(n, |k| {
                let r = scenario.reference(t_s + (k + 1) as f64 * mpc_step_s);
                ([r.state[0], r.state[1]], [r.state[5], r.state[6]])
            })
        });
        let out = control.tick_previewed(
            &frame,
            &reference,
            preview.as_ref(),
            &scenario.measurement_offset(t_s),
        );
        let robot = link.robot();
        let truth = *robot.state();
        let record = TickRecord {
            t_ns: frame.t_ns,
            tick,
            truth: truth.into(),
            estimate: out.estimate.into(),
            reference: reference.state.into(),
            reference_accel_m_s2: reference.accel_m_s2,
            tau_virtual_nm: out.tau_virtual_nm.into(),
            tau_command_nm: out.wheel_nm.into(),
            tau_applied_nm: robot.applied_torque_nm().into(),
            saturated: out.saturated,
            gyro_rad_s: frame.gyro_latest().into(),
            accel_m_s2: frame.accel_m_s2.into(),
            encoder_counts: frame.encoder_counts,
            tilt_rad: robot.tilt_rad(),
        };
        summary.add(&record, setpoint, move_start);
        on_record(&record);
        if robot.tilt_rad() > STOP_TILT_RAD {
            break;
        }
        link.actuate(&out.wheel_nm);
    }
    let elapsed = wall.elapsed().as_secs_f64();
    let simulated = link.clock.now_ns() as f64 * 1e-9;
    let is_move = matches!(scenario.kind, ScenarioKind::Move | ScenarioKind::Demo);
    let mut summary = summary.finish(
        scenario.kind.name(),
        setup.choices.controller.name(),
        setup.choices.estimator.name(),
        &setup.noise_name,
        setup.kinematics.name(),
        setup.seed,
        setpoint,
        is_move,
        if elapsed > 0.0 {
            simulated / elapsed
        } else {
            f64::INFINITY
        },
    );
    summary.mpc = control.mpc_counters();
    Ok(summary)
}
