//! `[safety]` bounds on commands (issue 19: `bbr cmd goto 1e6 0` was taken
//! and the robot drove off at 1 m/s): goto targets and waypoints within
//! `workspace_radius_m` (10 m) of the start, trajectories at most
//! `max_trajectory_m` (50 m) long, at most `max_commands_per_s` (10)
//! commands in any second; each refused with the bound named. Disarm is
//! never refused for the rate.

use bbr_plant::model3d::State;
use bbr_robot::reference_plan::MAX_WAYPOINTS;
use bbr_robot::safety::Mode;
use bbr_robot::supervisor::{DaemonCommand, Supervisor, Verdict};
use bbr_sim::virtual_link::VirtualLink;

mod rig_common;
use rig_common::{step, supervised_robot};

struct Rig {
    sup: Supervisor,
    link: VirtualLink,
    tick: u64,
}

impl Rig {
    /// Balancing at once (the release of `bbr sim`), one tick run.
    fn new() -> Self {
        let (_, mut sup, link) = supervised_robot(5, State::zeros());
        assert_eq!(sup.command(DaemonCommand::Release), Verdict::Accepted);
        let mut rig = Self { sup, link, tick: 0 };
        rig.run(1);
        rig
    }

    fn run(&mut self, ticks: u64) {
        for _ in 0..ticks {
            let r = step(&mut self.sup, &mut self.link, self.tick);
            assert_eq!(r.mode, Mode::Balancing, "tick {}: {:?}", self.tick, r.fault);
            self.tick += 1;
        }
    }
}

fn trajectory(points: &[[f64; 2]]) -> DaemonCommand {
    let mut points_m = [[0.0; 2]; MAX_WAYPOINTS];
    points_m[..points.len()].copy_from_slice(points);
    DaemonCommand::Trajectory {
        points_m,
        count: points.len(),
    }
}

fn refused(v: Verdict) -> &'static str {
    match v {
        Verdict::Refused(why) => why,
        Verdict::Accepted => panic!("accepted"),
    }
}

#[test]
fn targets_beyond_the_workspace_and_long_trajectories_are_refused_with_the_bound() {
    let mut rig = Rig::new();
    let sup = &mut rig.sup;
    for (x_m, y_m) in [(1e6, 0.0), (10.01, 0.0), (-7.1, 7.1)] {
        let why = refused(sup.command(DaemonCommand::Goto { x_m, y_m }));
        assert!(
            why.contains("[safety] workspace_radius_m"),
            "({x_m}, {y_m}): {why}"
        );
    }
    let why = refused(sup.command(DaemonCommand::Goto {
        x_m: f64::NAN,
        y_m: 0.0,
    }));
    assert!(why.contains("not a finite point"), "{why}");
    let why = refused(sup.command(trajectory(&[[1.0, 0.0], [0.0, 11.0]])));
    assert!(why.contains("[safety] workspace_radius_m"), "{why}");
    // 9 + 18 + 18 = 45 m is taken; one more leg, 63 m, is not.
    rig.run(200);
    let sup = &mut rig.sup;
    let long = [[9.0, 0.0], [-9.0, 0.0], [9.0, 0.0], [-9.0, 0.0]];
    let why = refused(sup.command(trajectory(&long)));
    assert!(why.contains("[safety] max_trajectory_m"), "{why}");
    assert_eq!(sup.command(trajectory(&long[..3])), Verdict::Accepted);
    // On the circle of 10 m: taken.
    rig.run(200);
    assert_eq!(
        rig.sup.command(DaemonCommand::Goto { x_m: 6.0, y_m: 8.0 }),
        Verdict::Accepted
    );
}

#[test]
fn at_most_ten_commands_a_second_and_disarm_always() {
    let mut rig = Rig::new();
    // More than a second after the release at tick 0 (a command too).
    rig.run(300);
    // Ten in one tick: taken; the eleventh, refused with the bound named.
    for i in 0..10 {
        let c = DaemonCommand::Goto {
            x_m: 0.1 * f64::from(i),
            y_m: 0.0,
        };
        assert_eq!(rig.sup.command(c), Verdict::Accepted, "command {i}");
    }
    let why = refused(rig.sup.command(DaemonCommand::Goto { x_m: 0.0, y_m: 0.0 }));
    assert!(why.contains("[safety] max_commands_per_s"), "{why}");
    // Still refused 0.995 s after them, taken again after 1 s.
    rig.run(199);
    refused(rig.sup.command(DaemonCommand::Goto { x_m: 0.0, y_m: 0.0 }));
    rig.run(1);
    assert_eq!(
        rig.sup.command(DaemonCommand::Goto { x_m: 0.0, y_m: 0.0 }),
        Verdict::Accepted
    );
    // A flood of commands never blocks a disarm.
    for _ in 0..20 {
        let _ = rig.sup.command(DaemonCommand::Goto { x_m: 0.0, y_m: 0.0 });
    }
    assert_eq!(rig.sup.command(DaemonCommand::Disarm), Verdict::Accepted);
    assert_eq!(rig.sup.mode(), Mode::Stopped);
}
