//! One whole tick of the daemon's loop, as `bbr run` runs it: estimate,
//! control, filter, allocate and the safety state machine (the
//! `Supervisor`), then the record handed to telemetry and to the log's
//! queue. The frames are recorded beforehand from the simulated robot, so
//! the plant's own integration is not in the figure. Target: under 5 µs.
//! (The publishing thread drains the telemetry queue; at criterion's pace,
//! far above 200 Hz, a full queue drops samples, which costs no more.)

use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_daemon::runtime::log_thread::LogThread;
use bbr_daemon::runtime::supervised::build_supervisor;
use bbr_daemon::runtime::telemetry_port::TelemetryPort;
use bbr_log::LogHeader;
use bbr_plant::BallBot;
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::driver::{RecordSink, TelemetrySink};
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::frame::SensorFrame;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::{LinkStatus, TickTiming};
use bbr_robot::supervisor::{DaemonCommand, Supervisor};
use bbr_sim::robot::SimRobot;
use bbr_sim::virtual_link::VirtualLink;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

const FRAMES: usize = 2000;

fn header(estimator: EstimatorKind) -> LogHeader {
    LogHeader::new(
        "bench".into(),
        EMBEDDED_NAME.into(),
        EMBEDDED_CONFIG.into(),
        bbr_plant::Kinematics::Physical,
        SensorProfile::thesis(),
        LoopChoices {
            estimator,
            ..LoopChoices::default()
        },
        200.0,
    )
}

fn setup(estimator: EstimatorKind) -> Option<(Supervisor, Vec<(SensorFrame, LinkStatus)>)> {
    let config = Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).ok()?;
    let params = config.robot_params().ok()?;
    let model = BallBot::new(params.model, config.model.kinematics);
    let profile = SensorProfile::thesis();
    let choices = LoopChoices {
        estimator,
        ..LoopChoices::default()
    };
    let limits = config.reference.limits().ok()?;
    let armed = || {
        let mut s = build_supervisor(
            &model,
            &config.lqr,
            &choices,
            &profile,
            config.safety.limits(),
            limits,
            &[],
        )
        .ok()?;
        s.command(DaemonCommand::Arm);
        Some(s)
    };
    let mut recorder = armed()?;
    let robot = SimRobot::new(
        params.model,
        model.kinematics(),
        &profile,
        1,
        State::zeros(),
        200.0,
    )
    .ok()?;
    let mut link = VirtualLink::new(
        robot,
        profile.motor.wheel_torque_constant_nm_a,
        profile.motor.delay_samples,
    );
    let mut frames = Vec::with_capacity(FRAMES);
    for k in 0..FRAMES as u64 {
        let frame = link.sense();
        let status = link.status();
        let r = recorder.tick(k * 5_000_000, &frame, &status, &TickTiming::default());
        link.actuate(&r.command_nm);
        frames.push((frame, status));
    }
    Some((armed()?, frames))
}

fn tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("daemon_tick");
    for estimator in [EstimatorKind::Complementary, EstimatorKind::Kalman] {
        let Some((mut sup, frames)) = setup(estimator) else {
            return;
        };
        let mut i = 0usize;
        let mut t_ns = 0u64;
        group.bench_function(format!("supervised tick ({})", estimator.name()), |b| {
            b.iter(|| {
                let (frame, status) = &frames[i % FRAMES];
                i += 1;
                t_ns += 5_000_000;
                black_box(sup.tick(t_ns, frame, status, &TickTiming::default()))
            })
        });
        // The whole tick as the loop runs it: the supervised tick, then the
        // telemetry sample into its queue (a thread publishes it over
        // iceoryx2) and the record into the log's queue, both drained by
        // their threads as in the daemon.
        let instance = format!("bench{}-{}", std::process::id(), estimator.name());
        let (Ok((port, mut telemetry)), Some(dir)) = (
            TelemetryPort::start(&instance),
            std::env::temp_dir().to_str().map(String::from),
        ) else {
            return;
        };
        let log_path = std::path::Path::new(&dir).join(format!("{instance}.mcap"));
        let Ok((log, mut queue)) =
            LogThread::start(&log_path, header(estimator), 4096, Duration::from_secs(1))
        else {
            return;
        };
        group.bench_function(
            format!("whole tick with telemetry and log ({})", estimator.name()),
            |b| {
                b.iter(|| {
                    let (frame, status) = &frames[i % FRAMES];
                    i += 1;
                    t_ns += 5_000_000;
                    let r = sup.tick(t_ns, frame, status, &TickTiming::default());
                    TelemetrySink::publish(&mut telemetry, &r);
                    RecordSink::push(&mut queue, &r);
                    black_box(r.command_nm)
                })
            },
        );
        let _ = port.stop();
        let _ = log.finish();
        let _ = std::fs::remove_file(&log_path);
    }
    group.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
