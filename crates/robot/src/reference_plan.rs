//! The daemon's reference: station keeping, a move to a point, or a
//! trajectory through waypoints, each move planned by the 4th-order
//! reference generator (snap-limited, Sec. 4.4.4). Fixed-size and
//! allocation-free, so that commands are taken inside the tick.

use bbr_core::control::Reference;
use bbr_core::reference::{PlanarMotionProfile, ReferenceError, ReferenceLimits};

/// The most waypoints a trajectory holds.
pub const MAX_WAYPOINTS: usize = 32;

/// A move in progress: the profile and when it started.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Move {
    profile: PlanarMotionProfile,
    start_ns: u64,
}

/// The reference over time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePlan {
    limits: ReferenceLimits,
    hold_m: [f64; 2],
    yaw_rad: f64,
    current: Option<Move>,
    waypoints_m: [[f64; 2]; MAX_WAYPOINTS],
    waypoint_count: usize,
    next_waypoint: usize,
}

impl ReferencePlan {
    /// Station keeping at the origin, heading 0.
    pub fn new(limits: ReferenceLimits) -> Self {
        Self {
            limits,
            hold_m: [0.0, 0.0],
            yaw_rad: 0.0,
            current: None,
            waypoints_m: [[0.0; 2]; MAX_WAYPOINTS],
            waypoint_count: 0,
            next_waypoint: 0,
        }
    }

    /// Station keeping at `at_m` with heading `yaw_rad`; any move is
    /// dropped.
    pub fn hold(&mut self, at_m: [f64; 2], yaw_rad: f64) {
        self.hold_m = at_m;
        self.yaw_rad = yaw_rad;
        self.current = None;
        self.waypoint_count = 0;
        self.next_waypoint = 0;
    }

    /// Whether a move is in progress at `now_ns`.
    pub fn is_moving(&self, now_ns: u64) -> bool {
        self.current.is_some_and(|m| {
            (now_ns.saturating_sub(m.start_ns) as f64) * 1e-9 < m.profile.along().duration_s()
        }) || self.next_waypoint < self.waypoint_count
    }

    /// Where the reference is at `now_ns` \[m\].
    pub fn position_m(&self, now_ns: u64) -> [f64; 2] {
        let r = self.sample_current(now_ns);
        [r.state[0], r.state[1]]
    }

    /// A move from where the reference is now to `target_m`.
    pub fn goto(&mut self, now_ns: u64, target_m: [f64; 2]) -> Result<(), ReferenceError> {
        let from = self.position_m(now_ns);
        let profile = PlanarMotionProfile::plan(from, target_m, &self.limits)?;
        self.hold_m = target_m;
        self.current = Some(Move {
            profile,
            start_ns: now_ns,
        });
        self.waypoint_count = 0;
        self.next_waypoint = 0;
        Ok(())
    }

    /// Moves through `points_m` in turn, stopping at each.
    pub fn trajectory(&mut self, now_ns: u64, points_m: &[[f64; 2]]) -> Result<(), ReferenceError> {
        let n = points_m.len().min(MAX_WAYPOINTS);
        // Every leg must plan: check them all before taking any.
        let mut from = self.position_m(now_ns);
        for p in &points_m[..n] {
            PlanarMotionProfile::plan(from, *p, &self.limits)?;
            from = *p;
        }
        let Some(first) = points_m.first() else {
            return Ok(());
        };
        self.goto(now_ns, *first)?;
        self.waypoints_m[..n].copy_from_slice(&points_m[..n]);
        self.waypoint_count = n;
        self.next_waypoint = 1;
        Ok(())
    }

    fn sample_current(&self, now_ns: u64) -> Reference {
        let mut r = Reference::default();
        r.state[0] = self.hold_m[0];
        r.state[1] = self.hold_m[1];
        r.state[4] = self.yaw_rad;
        if let Some(m) = &self.current {
            let t_s = now_ns.saturating_sub(m.start_ns) as f64 * 1e-9;
            let s = m.profile.sample(t_s);
            r.state[0] = s[0].position_m;
            r.state[1] = s[1].position_m;
            r.state[5] = s[0].velocity_m_s;
            r.state[6] = s[1].velocity_m_s;
            r.accel_m_s2 = [s[0].acceleration_m_s2, s[1].acceleration_m_s2];
        }
        r
    }

    /// The reference at `now_ns`; a finished leg of a trajectory starts the
    /// next one.
    pub fn sample(&mut self, now_ns: u64) -> Reference {
        if let Some(m) = self.current {
            let t_s = now_ns.saturating_sub(m.start_ns) as f64 * 1e-9;
            if t_s >= m.profile.along().duration_s() {
                self.current = None;
                if self.next_waypoint < self.waypoint_count {
                    let target = self.waypoints_m[self.next_waypoint];
                    self.next_waypoint += 1;
                    let count = self.waypoint_count;
                    let next = self.next_waypoint;
                    // Planned before (`trajectory` checked every leg).
                    if self.goto(now_ns, target).is_ok() {
                        self.waypoint_count = count;
                        self.next_waypoint = next;
                    }
                }
            }
        }
        self.sample_current(now_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ReferenceLimits {
        ReferenceLimits::new(1.0, 0.8, 50.0, 1000.0).unwrap()
    }

    #[test]
    fn a_goto_arrives_and_holds() {
        let mut p = ReferencePlan::new(limits());
        p.hold([0.5, 0.0], 0.3);
        p.goto(1_000_000_000, [1.5, 1.0]).unwrap();
        let start = p.sample(1_000_000_000);
        assert!((start.state[0] - 0.5).abs() < 1e-12);
        assert_eq!(start.state[4], 0.3, "the heading is kept");
        assert!(p.is_moving(2_000_000_000));
        let end = p.sample(20_000_000_000);
        assert_eq!([end.state[0], end.state[1]], [1.5, 1.0]);
        assert_eq!(end.state[5], 0.0);
        assert!(!p.is_moving(20_000_000_000));
    }

    #[test]
    fn a_trajectory_visits_every_waypoint() {
        let mut p = ReferencePlan::new(limits());
        let pts = [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        p.trajectory(0, &pts).unwrap();
        let mut visited = 0;
        let mut t = 0;
        while t < 60_000_000_000 {
            let r = p.sample(t);
            let at = [r.state[0], r.state[1]];
            if visited < 3 && (at[0] - pts[visited][0]).hypot(at[1] - pts[visited][1]) < 1e-9 {
                visited += 1;
            }
            t += 5_000_000;
        }
        assert_eq!(visited, 3);
        assert!(!p.is_moving(t));
    }

    #[test]
    fn a_bad_target_is_refused_and_changes_nothing() {
        let mut p = ReferencePlan::new(limits());
        p.hold([0.2, 0.1], 0.0);
        assert!(p.goto(0, [f64::NAN, 0.0]).is_err());
        assert!(
            p.trajectory(0, &[[1.0, 0.0], [f64::INFINITY, 0.0]])
                .is_err()
        );
        assert_eq!(p.position_m(10), [0.2, 0.1]);
    }
}
