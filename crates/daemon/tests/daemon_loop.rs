//! The daemon's loop on the simulated clock: deterministic, the same
//! control loop as `bbr sim`, and each fault zeroing the torque in the tick
//! it is seen, with its reason in the record that telemetry and the log get.

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_plant::BallBot;
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::{LoopChoices, build_loop};
use bbr_robot::clock::Clock;
use bbr_robot::driver::{
    CommandSource, LoopEnd, LoopSettings, Ports, RecordSink, TelemetrySink, run_loop,
};
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::pacer::{Pacer, SimPacer};
use bbr_robot::safety::{FaultReason, Mode};
use bbr_robot::supervisor::{DaemonCommand, Supervisor, Verdict};
use bbr_robot::timing_stats::TimingStats;
use bbr_sim::robot::SimRobot;
use bbr_sim::virtual_link::{Injection, VirtualLink};
use nalgebra::Vector3;
use std::cell::Cell;
use std::rc::Rc;
use std::sync::atomic::AtomicBool;

const PERIOD_NS: u64 = 5_000_000;

fn loaded() -> Loaded {
    let config = Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap();
    let params = config.robot_params().unwrap();
    let model = BallBot::new(params.model, config.model.kinematics);
    Loaded {
        config,
        params,
        model,
    }
}

/// The daemon's loop over the virtual robot, armed: the complementary
/// filter on the `thesis` noise. Moves are checked on the true state
/// (`estimator: Truth`): the complementary filter reads the ball's
/// acceleration as tilt (2.9° RMS during a 0.8 m/s² move even with ideal
/// sensors; see the README), which is the estimator's matter, not the loop's.
fn setup_with(
    seed: u64,
    profile: SensorProfile,
    choices: LoopChoices,
) -> (Loaded, Supervisor, VirtualLink) {
    let loaded = loaded();
    let mut sup = build_supervisor(&loaded, &choices, &profile, None).unwrap();
    assert_eq!(sup.command(DaemonCommand::Arm), Verdict::Accepted);
    let robot = SimRobot::new(
        loaded.params.model,
        loaded.model.kinematics(),
        &profile,
        seed,
        State::zeros(),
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

fn setup(seed: u64) -> (Loaded, Supervisor, VirtualLink) {
    setup_with(seed, SensorProfile::thesis(), LoopChoices::default())
}

fn on_truth() -> LoopChoices {
    LoopChoices {
        estimator: bbr_robot::estimator::EstimatorKind::Truth,
        ..LoopChoices::default()
    }
}

/// Records what the loop hands to telemetry and to the log.
#[derive(Default)]
struct Capture {
    published: Vec<LoopRecord>,
    logged: Vec<LoopRecord>,
}

struct Telemetry<'a>(&'a mut Vec<LoopRecord>);
impl TelemetrySink for Telemetry<'_> {
    fn publish(&mut self, r: &LoopRecord) {
        self.0.push(*r);
    }
}
struct Log<'a>(&'a mut Vec<LoopRecord>);
impl RecordSink for Log<'_> {
    fn push(&mut self, r: &LoopRecord) {
        self.0.push(*r);
    }
    fn dropped(&self) -> u64 {
        0
    }
}

/// Commands at given ticks; the answers.
#[derive(Default)]
struct Script {
    at: Vec<(u64, DaemonCommand)>,
    answers: Vec<(u64, Verdict, u64)>,
    /// The next tick (the loop's `on_tick` moves it on).
    tick: Rc<Cell<u64>>,
}
impl CommandSource for Script {
    fn poll(&mut self) -> Option<(u64, DaemonCommand)> {
        let now = self.tick.get();
        let i = self.at.iter().position(|(t, _)| *t <= now)?;
        let (t, c) = self.at.remove(i);
        Some((t, c))
    }
    fn answer(&mut self, id: u64, verdict: Verdict, tick: u64) {
        self.answers.push((id, verdict, tick));
    }
}

/// Runs `ticks` ticks; `each` may change the link before each tick.
fn run(
    sup: &mut Supervisor,
    link: &mut VirtualLink,
    pacer: &mut dyn Pacer,
    ticks: u64,
    script: &mut Script,
    mut each: impl FnMut(u64, &mut VirtualLink),
) -> Capture {
    let mut cap = Capture::default();
    let stop = AtomicBool::new(false);
    let mut stats = TimingStats::default();
    // The link is changed between ticks through a wrapper that calls `each`.
    struct Hooked<'a, F: FnMut(u64, &mut VirtualLink)> {
        link: &'a mut VirtualLink,
        each: F,
        tick: u64,
    }
    impl<F: FnMut(u64, &mut VirtualLink)> bbr_robot::link::RobotLink for Hooked<'_, F> {
        fn sense(&mut self) -> bbr_robot::frame::SensorFrame {
            (self.each)(self.tick, self.link);
            self.tick += 1;
            self.link.sense()
        }
        fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
            self.link.actuate(wheel_nm)
        }
        fn status(&mut self) -> bbr_robot::loop_record::LinkStatus {
            self.link.status()
        }
    }
    let mut hooked = Hooked {
        link,
        each: &mut each,
        tick: 0,
    };
    let mut published = Vec::new();
    let mut logged = Vec::new();
    let mut telemetry = Telemetry(&mut published);
    let mut log = Log(&mut logged);
    let settings = LoopSettings {
        period_ns: PERIOD_NS,
        max_ticks: Some(ticks),
        stop: &stop,
        phase_lock: false,
    };
    let tick = Rc::clone(&script.tick);
    let end = run_loop(
        sup,
        &mut hooked,
        pacer,
        Ports {
            telemetry: &mut telemetry,
            log: &mut log,
            commands: script,
        },
        &settings,
        &mut stats,
        |r| tick.set(r.tick + 1),
    );
    assert_eq!(end, LoopEnd::Duration);
    cap.published = published;
    cap.logged = logged;
    cap
}

#[test]
fn on_the_simulated_clock_the_loop_is_deterministic() {
    let go = |seed| {
        let (_, mut sup, mut link) = setup_with(seed, SensorProfile::thesis(), on_truth());
        let mut script = Script {
            at: vec![(400, DaemonCommand::Goto { x_m: 0.5, y_m: 0.2 })],
            ..Default::default()
        };
        let cap = run(
            &mut sup,
            &mut link,
            &mut SimPacer::new(),
            2000,
            &mut script,
            |_, _| {},
        );
        assert_eq!(
            script.answers,
            vec![(400, Verdict::Accepted, 400)],
            "the goto taken in its tick"
        );
        (cap, link.robot().state().to_owned())
    };
    let (a, xa) = go(7);
    let (b, xb) = go(7);
    assert_eq!(a.published.len(), 2000);
    assert_eq!(a.published, b.published, "the same run twice");
    assert_eq!(xa, xb);
    assert_eq!(
        a.published, a.logged,
        "telemetry and the log get the same records"
    );
    // It balanced and went to (0.5, 0.2).
    let last = a.published.last().unwrap();
    assert_eq!(last.mode, Mode::Balancing);
    assert!((xa[0] - 0.5).hypot(xa[1] - 0.2) < 0.05, "{xa}");
    let (c, _) = go(8);
    assert_ne!(a.published, c.published, "the seed matters");
}

#[test]
fn the_daemon_runs_the_same_control_loop_as_bbr_sim() {
    let (loaded, mut sup, mut link) = setup(3);
    let cap = run(
        &mut sup,
        &mut link,
        &mut SimPacer::new(),
        600,
        &mut Script::default(),
        |_, _| {},
    );
    // bbr sim's loop, fed the same frames and references, with the torque
    // the safety state machine let through: the same outputs, bit for bit.
    let mut control = build_loop(
        &loaded.model,
        &loaded.config.lqr,
        &LoopChoices::default(),
        &SensorProfile::thesis(),
    )
    .unwrap();
    for r in &cap.logged {
        let out = control.tick(&r.frame, &r.reference, &Default::default());
        assert_eq!(out, r.output, "tick {}", r.tick);
        control.scale_applied_torque(r.ramp);
        let expected = out.wheel_nm * r.ramp;
        assert_eq!(r.command_nm, expected, "tick {}", r.tick);
    }
    // Armed at tick 0, balancing once the estimate has been upright for
    // 0.1 s (the 20th tick), then the ramp: 1 s from that tick.
    let first = cap
        .logged
        .iter()
        .position(|r| r.mode == Mode::Balancing)
        .unwrap();
    assert_eq!(first, 19);
    assert!(
        cap.logged[..first]
            .iter()
            .all(|r| r.command_nm == Vector3::zeros())
    );
    assert!((cap.logged[first + 99].ramp - 0.5).abs() < 1e-9);
    assert_eq!(cap.logged[first + 199].ramp, 1.0);
}

/// A clock on which every tick's work takes `work_ns` from tick `from` on.
struct SlowPacer {
    inner: SimPacer,
    work_ns: u64,
    from_ns: u64,
    woke_ns: u64,
}
impl Clock for SlowPacer {
    fn now_ns(&self) -> u64 {
        if self.woke_ns >= self.from_ns {
            self.woke_ns + self.work_ns
        } else {
            self.inner.now_ns()
        }
    }
}
impl Pacer for SlowPacer {
    fn wait_until(&mut self, deadline_ns: u64) -> u64 {
        let now = self.now_ns().max(deadline_ns);
        self.woke_ns = self.inner.wait_until(now);
        self.woke_ns
    }
}

#[test]
fn each_fault_zeroes_the_torque_in_its_tick_with_its_reason() {
    const AT: u64 = 300;
    let cases: [(Option<Injection>, &str); 5] = [
        (Some(Injection::SilentImu), "sensor_silent"),
        (Some(Injection::MotorFaultBits(0x20)), "motor_fault"),
        (Some(Injection::CurrentOffsetA(3.0)), "current_mismatch"),
        (Some(Injection::NanGyro), "non_finite"),
        (Some(Injection::Push([400.0, 0.0])), "tilt_limit"),
    ];
    for (injection, kind) in cases {
        let (_, mut sup, link) = setup(5);
        // The body hangs in a harness that catches it when the torque is
        // zero (as `bbr virtual-robot`'s): a fault is not a fall, and an
        // arm after the reset finds it where it was caught.
        let mut link = link.with_harness();
        let mut script = Script {
            at: vec![
                (AT + 100, DaemonCommand::Arm),
                (AT + 101, DaemonCommand::Reset),
                (AT + 102, DaemonCommand::Arm),
            ],
            ..Default::default()
        };
        let cap = run(
            &mut sup,
            &mut link,
            &mut SimPacer::new(),
            AT + 150,
            &mut script,
            |tick, link| {
                if tick == AT {
                    link.inject(injection);
                }
                if tick == AT + 90 {
                    link.inject(None);
                }
            },
        );
        let recs = &cap.published;
        let first = recs
            .iter()
            .position(|r| r.mode == Mode::Fault)
            .unwrap_or_else(|| panic!("{kind}: no fault"));
        let r = &recs[first];
        let detail = serde_json::to_value(r.fault.unwrap()).unwrap();
        assert_eq!(detail["kind"], kind, "{kind}: {detail}");
        assert_eq!(
            r.command_nm,
            Vector3::zeros(),
            "{kind}: torque in the fault's tick"
        );
        assert_eq!(recs[first - 1].mode, Mode::Balancing, "{kind}");
        assert_ne!(recs[first - 1].command_nm, Vector3::zeros(), "{kind}");
        // Seen in the tick the link first reports it (the current check
        // filters and waits; a push needs time to tip the robot).
        let delay = first as u64 - AT;
        match kind {
            // Both currents low-passed (50 ms), then 5 ticks of it.
            "current_mismatch" => assert!((4..=10).contains(&delay), "{kind}: {delay}"),
            "tilt_limit" => assert!(delay < 100, "{kind}: {delay}"),
            _ => assert_eq!(delay, 0, "{kind}"),
        }
        assert!(
            recs[first..(AT + 102) as usize]
                .iter()
                .all(|r| r.command_nm == Vector3::zeros()),
            "{kind}: zero until armed again"
        );
        assert_eq!(cap.logged[first].fault, r.fault, "the log has it too");
        // Arm is refused in fault; reset is taken.
        assert_eq!(
            script.answers[0].1,
            Verdict::Refused("not while in fault: reset first"),
            "{kind}"
        );
        assert_eq!(script.answers[1].1, Verdict::Accepted, "{kind}");
        assert_eq!(recs[(AT + 101) as usize].mode, Mode::Idle, "{kind}");
        // After the reset the loop balances again: the estimator, which a
        // NaN had poisoned, starts afresh, and the robot caught near
        // upright settles. (The pushed robot was caught beyond 20 deg: it
        // stays armed, with zero torque, its estimate not settled upright.)
        assert_eq!(script.answers[2].1, Verdict::Accepted, "{kind}");
        let end = recs.last().unwrap();
        if kind == "tilt_limit" {
            assert_eq!(end.mode, Mode::Armed, "{kind}");
        } else {
            assert_eq!(end.mode, Mode::Balancing, "{kind}: {:?}", end.fault);
            assert!(end.output.estimate.iter().all(|v| v.is_finite()), "{kind}");
        }
    }

    // An overrun streak: from 1 s on, each tick's work takes 6 ms.
    let (_, mut sup, mut link) = setup(5);
    let mut pacer = SlowPacer {
        inner: SimPacer::new(),
        work_ns: 6_000_000,
        from_ns: 1_000_000_000,
        woke_ns: 0,
    };
    let cap = run(
        &mut sup,
        &mut link,
        &mut pacer,
        300,
        &mut Script::default(),
        |_, _| {},
    );
    let first = cap
        .published
        .iter()
        .position(|r| r.mode == Mode::Fault)
        .expect("an overrun fault");
    let r = &cap.published[first];
    assert!(
        matches!(r.fault, Some(FaultReason::OverrunStreak { ticks: 5 })),
        "{:?}",
        r.fault
    );
    assert_eq!(r.command_nm, Vector3::zeros());
    assert_eq!(r.timing.overruns, 5);
    assert!(r.timing.compute_ns >= 6_000_000);
}

#[test]
fn commands_are_answered_in_their_tick_with_reasons() {
    let (_, mut sup, mut link) = setup_with(1, SensorProfile::thesis(), on_truth());
    let mut pts = [[0.0; 2]; 32];
    pts[0] = [0.3, 0.0];
    pts[1] = [0.3, 0.3];
    let mut script = Script {
        at: vec![
            (
                10,
                DaemonCommand::Controller(bbr_robot::control_loop::ControllerKind::Siso),
            ),
            (20, DaemonCommand::Disarm),
            (21, DaemonCommand::Goto { x_m: 1.0, y_m: 0.0 }),
            (
                22,
                DaemonCommand::Controller(bbr_robot::control_loop::ControllerKind::Siso),
            ),
            (23, DaemonCommand::Reset),
            (24, DaemonCommand::Arm),
            (
                400,
                DaemonCommand::Trajectory {
                    points_m: pts,
                    count: 2,
                },
            ),
        ],
        ..Default::default()
    };
    let cap = run(
        &mut sup,
        &mut link,
        &mut SimPacer::new(),
        1400,
        &mut script,
        |_, _| {},
    );
    let verdicts: Vec<Verdict> = script.answers.iter().map(|a| a.1).collect();
    assert_eq!(
        verdicts,
        vec![
            Verdict::Refused("not while armed or balancing: disarm first"),
            Verdict::Accepted,
            Verdict::Refused("only while balancing: arm first"),
            Verdict::Accepted,
            Verdict::Refused("not in fault: nothing to reset"),
            Verdict::Accepted,
            Verdict::Accepted,
        ]
    );
    // Each took effect in the tick it was answered in.
    assert_eq!(cap.published[20].mode, Mode::Stopped);
    assert_eq!(cap.published[20].command_nm, Vector3::zeros());
    assert_eq!(
        cap.published[22].controller,
        bbr_robot::control_loop::ControllerKind::Siso
    );
    assert_eq!(cap.published[24].mode, Mode::Balancing);
    let x = link.robot().state();
    assert!(
        (x[0] - 0.3).hypot(x[1] - 0.3) < 0.05,
        "SISO followed the trajectory: {x}"
    );
}
