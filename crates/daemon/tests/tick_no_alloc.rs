//! The daemon's whole tick allocates nothing after start-up: waiting for the
//! deadline, taking commands, sensing, estimating, controlling, filtering,
//! allocating, the safety state machine (a fault and a reset included),
//! actuating, and handing the tick to telemetry (iceoryx2, through its
//! queue) and to the MCAP log. A counting global allocator, on the loop's
//! thread only, while real telemetry, command and log threads run beside it.

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_daemon::runtime::command_bridge::CommandBridge;
use bbr_daemon::runtime::log_thread::LogThread;
use bbr_daemon::runtime::realtime_pacer::MonotonicPacer;
use bbr_daemon::runtime::telemetry_port::TelemetryPort;
use bbr_log::LogHeader;
use bbr_plant::BallBot;
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::driver::{LoopSettings, Ports, run_loop};
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::frame::SensorFrame;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LinkStatus;
use bbr_robot::safety::Mode;
use bbr_robot::timing_stats::TimingStats;
use bbr_sim::robot::SimRobot;
use bbr_sim::virtual_link::{Injection, VirtualLink};
use bbr_telemetry::{Command, CommandClient, ControllerCode, TelemetrySubscriber};
use nalgebra::Vector3;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

mod alloc_common;

#[global_allocator]
static ALLOCATOR: alloc_common::Counting = alloc_common::Counting;

/// The virtual robot, with a NaN from the gyro at ticks 100 and 101 (0.5 s).
struct Glitchy {
    link: VirtualLink,
    tick: u64,
}

impl RobotLink for Glitchy {
    fn sense(&mut self) -> SensorFrame {
        self.link.inject(match self.tick {
            100..102 => Some(Injection::NanGyro),
            _ => None,
        });
        self.tick += 1;
        self.link.sense()
    }
    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        self.link.actuate(wheel_nm)
    }
    fn status(&mut self) -> LinkStatus {
        self.link.status()
    }
}

/// The whole tick of `estimator` and `controller`; with `identifying`, the
/// `--excite` test signal running and a calibration undone (a torque scale
/// per wheel, the IMU's level offset), as after `bbr identify --out`.
fn whole_tick(
    estimator: EstimatorKind,
    controller: ControllerKind,
    torque_filter: bool,
    identifying: bool,
) {
    let instance = format!(
        "alloc{}-{}-{}{}",
        std::process::id(),
        estimator.name(),
        controller.name(),
        if identifying { "-id" } else { "" }
    );
    let config = Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap();
    let params = config.robot_params().unwrap();
    let model = BallBot::new(params.model, config.model.kinematics);
    let loaded = Loaded {
        config,
        params,
        model,
    };
    let profile = SensorProfile::thesis();
    let calibration = if identifying {
        bbr_robot::calibration::Calibration {
            torque_scale: [1.0, 0.9, 1.1],
            imu_level_offset_rad: [0.01, -0.015],
        }
    } else {
        bbr_robot::calibration::Calibration::default()
    };
    let choices = LoopChoices {
        estimator,
        controller,
        torque_filter,
        calibration,
        ..LoopChoices::default()
    };
    let mut sup = build_supervisor(&loaded, &choices, &profile, None).unwrap();
    if identifying {
        // The signal from the first tick over the whole run.
        let mut settings = loaded.config.excite;
        settings.start_s = 0.0;
        sup.set_excitation(Some(
            bbr_core::excitation::Excitation::new(&settings, 60.0, 3.75, 200.0).unwrap(),
        ));
    }
    let robot = SimRobot::new(
        loaded.params.model,
        loaded.model.kinematics(),
        &profile,
        3,
        State::zeros(),
        200.0,
    )
    .unwrap();
    // In a harness (as `bbr virtual-robot`'s): the fault's zero torque
    // does not drop the body, so the arm after the reset finds it upright
    // and balancing starts again once the estimate has settled.
    let mut link = Glitchy {
        link: VirtualLink::new(
            robot,
            profile.motor.wheel_torque_constant_nm_a,
            profile.motor.delay_samples,
        )
        .with_harness(),
        tick: 0,
    };
    let (port, mut telemetry) = TelemetryPort::start(&instance).unwrap();
    let (bridge, mut commands) = CommandBridge::start(&instance).unwrap();
    let subscriber = TelemetrySubscriber::create(&instance).unwrap();
    let log_path = std::env::temp_dir().join(format!("{instance}.mcap"));
    let header = LogHeader::new(
        "test".into(),
        EMBEDDED_NAME.into(),
        EMBEDDED_CONFIG.into(),
        loaded.model.kinematics(),
        profile.clone(),
        choices.clone(),
        200.0,
    );
    let (log, mut queue) =
        LogThread::start(&log_path, header, 4096, Duration::from_millis(200)).unwrap();

    // Another process's commands, in time with the run below: arm; after
    // the NaN's fault (the body caught upright by the harness), reset and
    // arm again; go to a point; a refused switch. (Balancing starts only on
    // an estimate settled upright: a fault in the middle of a move leaves
    // the body caught leaning, and an arm then rightly waits.)
    let client_instance = instance.clone();
    let client = std::thread::spawn(move || {
        let client = CommandClient::create(&client_instance).unwrap();
        let mut verdicts = Vec::new();
        let mut elapsed = Duration::ZERO;
        for (at_ms, c) in [
            (300, Command::Arm),
            (600, Command::Reset),
            (610, Command::Arm),
            (1200, Command::Goto { x_m: 0.1, y_m: 0.0 }),
            (1400, Command::Controller(ControllerCode::Siso)),
        ] {
            std::thread::sleep(Duration::from_millis(at_ms) - elapsed);
            elapsed = Duration::from_millis(at_ms);
            let r = client
                .send(&c)
                .unwrap()
                .wait_response(Duration::from_secs(2))
                .unwrap();
            verdicts.push(r.is_accepted());
        }
        verdicts
    });

    let stop = AtomicBool::new(false);
    let mut stats = TimingStats::default();
    let mut pacer = MonotonicPacer::start(200);
    let mut modes = Vec::with_capacity(1000);
    let mut faulted = false;
    let settings = LoopSettings {
        period_ns: 5_000_000,
        max_ticks: Some(1000),
        stop: &stop,
        phase_lock: false,
    };
    // Counting starts after 20 ticks (the first publish, the queues' first
    // use) and covers every tick from then on, whole.
    run_loop(
        &mut sup,
        &mut link,
        &mut pacer,
        Ports {
            telemetry: &mut telemetry,
            log: &mut queue,
            commands: &mut commands,
        },
        &settings,
        &mut stats,
        |r| {
            if r.tick == 20 {
                alloc_common::count(true);
            }
            faulted |= r.mode == Mode::Fault;
            if modes.len() < modes.capacity() {
                modes.push(r.mode);
            }
        },
    );
    alloc_common::count(false);
    let calls = alloc_common::calls();
    let verdicts = client.join().unwrap();
    let mut received = 0;
    while let Ok(Some(_)) = subscriber.receive() {
        received += 1;
    }
    let tstats = port.stop().unwrap();
    bridge.stop().unwrap();
    let lstats = log.finish().unwrap();
    std::fs::remove_file(&log_path).ok();
    assert_eq!(
        calls,
        0,
        "allocator calls in 980 ticks ({}, {}, filter {torque_filter})",
        estimator.name(),
        controller.name()
    );
    // The run did what it should have, so the count covered it all.
    assert_eq!(verdicts, vec![true, true, true, true, false], "commands");
    assert!(faulted, "the NaN faulted the loop");
    let fault_at = modes.iter().position(|m| *m == Mode::Fault).unwrap();
    assert!(
        modes[fault_at..].contains(&Mode::Balancing),
        "balancing again after the reset"
    );
    assert_eq!(tstats.published, 1000);
    assert!(received > 0);
    assert_eq!(lstats.writer.records, 1000);
}

#[test]
fn the_whole_tick_allocates_nothing() {
    whole_tick(
        EstimatorKind::Complementary,
        ControllerKind::Lqr,
        false,
        false,
    );
    // The test signal of `--excite` and the calibration of `bbr identify`.
    whole_tick(
        EstimatorKind::Complementary,
        ControllerKind::Lqr,
        false,
        true,
    );
    // The FIR with the LQR: the daemon refuses the SISO cascade with it
    // (its loop is unstable so, `unstable_loop_refused.rs`).
    whole_tick(EstimatorKind::Kalman, ControllerKind::Lqr, true, false);
    whole_tick(EstimatorKind::Kalman, ControllerKind::Siso, false, false);
    // The MPC with its plans made in the ticks (`[mpc] planner = "tick"`,
    // the default): a plan begun every fourth tick, 13 solver iterations a
    // tick.
    whole_tick(
        EstimatorKind::Complementary,
        ControllerKind::Mpc,
        false,
        false,
    );
}
