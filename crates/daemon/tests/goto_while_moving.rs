//! A new `goto` while the robot moves: the reference brakes from where it
//! is (position, velocity, acceleration) instead of restarting from rest,
//! so it stays within its limits and the robot stays up (issue 19: `goto 5
//! 0`, then `goto 0 0` 3.6 s later, knocked the robot over at 20°).

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_daemon::config::{Config, EMBEDDED_CONFIG, EMBEDDED_NAME};
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::TickTiming;
use bbr_robot::safety::Mode;
use bbr_robot::supervisor::{DaemonCommand, Verdict};
use bbr_sim::robot::SimRobot;
use bbr_sim::virtual_link::VirtualLink;

const PERIOD_NS: u64 = 5_000_000;

#[test]
fn a_new_goto_while_moving_brakes_within_the_limits_and_the_robot_stays_up() {
    let loaded = Loaded::new(Config::from_toml(EMBEDDED_CONFIG, EMBEDDED_NAME).unwrap()).unwrap();
    let limits = loaded.config.reference.limits().unwrap();
    let (v_max, a_max) = (limits.velocity_m_s(), limits.acceleration_m_s2());
    let profile = SensorProfile::thesis();
    let mut sup = build_supervisor(&loaded, &LoopChoices::default(), &profile, None).unwrap();
    let robot = SimRobot::new(
        loaded.params.model,
        loaded.model.kinematics(),
        &profile,
        11,
        State::zeros(),
        200.0,
    )
    .unwrap();
    let mut link = VirtualLink::new(
        robot,
        profile.motor.wheel_torque_constant_nm_a,
        profile.motor.delay_samples,
    );
    assert_eq!(sup.command(DaemonCommand::Arm), Verdict::Accepted);
    let dt_s = PERIOD_NS as f64 * 1e-9;
    let (first_goto, second_goto) = (400u64, 400 + 720);
    let mut prev: Option<[f64; 3]> = None;
    let mut max_tilt_rad: f64 = 0.0;
    for tick in 0..3200u64 {
        let t_ns = tick * PERIOD_NS;
        if tick == first_goto {
            let c = DaemonCommand::Goto { x_m: 5.0, y_m: 0.0 };
            assert_eq!(sup.command(c), Verdict::Accepted);
        }
        if tick == second_goto {
            let c = DaemonCommand::Goto { x_m: 0.0, y_m: 0.0 };
            assert_eq!(sup.command(c), Verdict::Accepted);
        }
        let frame = link.sense();
        let status = link.status();
        let timing = TickTiming {
            deadline_ns: t_ns,
            ..TickTiming::default()
        };
        let r = sup.tick(t_ns, &frame, &status, &timing);
        link.actuate(&r.command_nm);
        // Armed turns to balancing once the estimate has been upright for
        // 0.1 s: the 20th tick.
        let expected = if tick < 19 {
            Mode::Armed
        } else {
            Mode::Balancing
        };
        assert_eq!(r.mode, expected, "tick {tick}: {:?}", r.fault);
        let x = link.robot().state();
        max_tilt_rad = max_tilt_rad.max((x[2].cos() * x[3].cos()).acos());
        let s = &r.reference.state;
        let now = [s[0], s[5], r.reference.accel_m_s2[0]];
        assert!(now[1].abs() <= v_max + 1e-9, "tick {tick}: {now:?}");
        assert!(now[2].abs() <= a_max + 1e-9, "tick {tick}: {now:?}");
        if let Some(p) = prev {
            assert!(
                (now[0] - p[0]).abs() <= v_max * dt_s + 1e-9,
                "tick {tick}: {p:?} -> {now:?}"
            );
            assert!(
                (now[1] - p[1]).abs() <= a_max * dt_s + 1e-9,
                "tick {tick}: the speed jumps, {p:?} -> {now:?}"
            );
        }
        if tick == second_goto {
            assert!(now[1] > 0.9 * v_max, "cruising at the switch: {now:?}");
        }
        prev = Some(now);
    }
    let x = link.robot().state();
    assert!(x[0].hypot(x[1]) < 0.05, "back at the origin: {x}");
    // A 0.8 m/s² move alone leans the robot about 8°: well within the 20°
    // limit, where the restart from rest took it.
    assert!(
        max_tilt_rad < 12f64.to_radians(),
        "{}",
        max_tilt_rad.to_degrees()
    );
}
