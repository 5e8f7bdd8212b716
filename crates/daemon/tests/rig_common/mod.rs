#![allow(dead_code)] // each test binary uses a part of it
//! The daemon's supervised tick over the simulated robot, stepped by hand
//! on the simulated clock: the rig of the tests that drive commands and
//! modes tick by tick.

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::{LoopRecord, TickTiming};
use bbr_robot::supervisor::Supervisor;
use bbr_sim::robot::SimRobot;
use bbr_sim::virtual_link::VirtualLink;

/// The loop's period at 200 Hz \[ns\].
pub const PERIOD_NS: u64 = 5_000_000;

/// The embedded config's supervisor (idle) and the simulated robot with the
/// thesis's noise (seed `seed`), starting at `x0`.
pub fn supervised_robot(seed: u64, x0: State) -> (Loaded, Supervisor, VirtualLink) {
    let loaded = Loaded::new(Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap()).unwrap();
    let profile = SensorProfile::thesis();
    let sup = build_supervisor(&loaded, &LoopChoices::default(), &profile, None).unwrap();
    let robot = SimRobot::new(
        loaded.params.model,
        loaded.model.kinematics(),
        &profile,
        seed,
        x0,
        200.0,
    )
    .unwrap();
    let link = VirtualLink::new(
        robot,
        profile.motor.wheel_torque_constant_nm_a,
        profile.motor.delay_samples,
    );
    (loaded, sup, link)
}

/// Tick `tick`: sense, the supervised tick, actuate.
pub fn step(sup: &mut Supervisor, link: &mut VirtualLink, tick: u64) -> LoopRecord {
    let t_ns = tick * PERIOD_NS;
    let frame = link.sense();
    let status = link.status();
    let timing = TickTiming {
        deadline_ns: t_ns,
        ..TickTiming::default()
    };
    let r = sup.tick(t_ns, &frame, &status, &timing);
    link.actuate(&r.command_nm);
    r
}

/// The true tilt of the simulated body \[deg\].
pub fn true_tilt_deg(link: &VirtualLink) -> f64 {
    let x = link.robot().state();
    (x[2].cos() * x[3].cos())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}
