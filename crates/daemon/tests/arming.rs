//! Arming waits for an estimate settled upright (issue 19: re-armed 1 s
//! after a fall, balancing started on an estimate 16° off and drove up to
//! 1.8 N m at 59.5° true tilt). Balancing starts only once the estimated
//! tilt has stayed within `[safety] arm_tilt_deg` (3°) and its rate within
//! `arm_tilt_rate_deg_s` (10°/s) for `arm_settle_s` (0.1 s); until then the
//! torque is zero.

use bbr_plant::model3d::State;
use bbr_robot::safety::Mode;
use bbr_robot::supervisor::{DaemonCommand, Supervisor, Verdict};
use bbr_sim::virtual_link::VirtualLink;

mod rig_common;
use rig_common::{step, supervised_robot, true_tilt_deg};

fn setup(tilt_deg: f64) -> (Supervisor, VirtualLink) {
    let mut x0 = State::zeros();
    x0[2] = tilt_deg.to_radians();
    let (_, sup, link) = supervised_robot(3, x0);
    (sup, link)
}

/// Runs `ticks` ticks from tick `from`; returns each tick's mode, largest
/// wheel torque and true tilt.
fn run(
    sup: &mut Supervisor,
    link: &mut VirtualLink,
    from: u64,
    ticks: u64,
) -> Vec<(Mode, f64, f64)> {
    (from..from + ticks)
        .map(|tick| {
            let r = step(sup, link, tick);
            (r.mode, r.command_nm.amax(), true_tilt_deg(link))
        })
        .collect()
}

#[test]
fn arming_a_leaning_robot_drives_no_torque_and_an_upright_one_starts_after_settling() {
    // A robot leaning 16 deg, inside the 20 deg fault limit: armed, it
    // waits with zero torque while it falls (before, it balanced at once).
    let (mut sup, mut link) = setup(16.0);
    assert_eq!(sup.command(DaemonCommand::Arm), Verdict::Accepted);
    for (i, (mode, tau, tilt)) in run(&mut sup, &mut link, 0, 80).into_iter().enumerate() {
        assert_eq!(mode, Mode::Armed, "tick {i}: tilt {tilt:.1} deg");
        assert_eq!(tau, 0.0, "tick {i}: {tau} N m at {tilt:.1} deg");
    }
    // Upright from the start: balancing on the 20th tick (0.1 s settled),
    // zero torque before it, and the robot stays up for 5 s.
    let (mut sup, mut link) = setup(0.0);
    assert_eq!(sup.command(DaemonCommand::Arm), Verdict::Accepted);
    let ticks = run(&mut sup, &mut link, 0, 1000);
    let first = ticks.iter().position(|t| t.0 == Mode::Balancing).unwrap();
    assert_eq!(first, 19, "balancing from tick {first}");
    assert!(ticks[..first].iter().all(|t| t.1 == 0.0));
    assert!(ticks[first..].iter().all(|t| t.0 == Mode::Balancing));
    let peak = ticks.iter().map(|t| t.2).fold(0.0, f64::max);
    assert!(peak < 1.0, "peak tilt {peak} deg");
}
