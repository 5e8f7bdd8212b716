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

impl Move {
    fn elapsed_s(&self, now_ns: u64) -> f64 {
        now_ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }

    fn is_done(&self, now_ns: u64) -> bool {
        self.elapsed_s(now_ns) >= self.profile.along().duration_s()
    }
}

/// The reference over time.
///
/// A new target while a move is in progress never restarts the reference
/// from rest: the move in progress brakes on its own deceleration (at once
/// while it cruises; at the end of its acceleration if it is still
/// speeding up; a move already slowing down finishes), and the new move
/// starts from where it stopped. Position, velocity, acceleration and jerk
/// stay continuous and within the `[reference]` limits throughout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePlan {
    limits: ReferenceLimits,
    hold_m: [f64; 2],
    yaw_rad: f64,
    current: Option<Move>,
    /// The move in progress is to brake at the first tick it can.
    brake: bool,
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
            brake: false,
            waypoints_m: [[0.0; 2]; MAX_WAYPOINTS],
            waypoint_count: 0,
            next_waypoint: 0,
        }
    }

    /// The limits the moves are planned within.
    pub fn limits(&self) -> &ReferenceLimits {
        &self.limits
    }

    /// Station keeping at `at_m` with heading `yaw_rad`; any move is
    /// dropped.
    pub fn hold(&mut self, at_m: [f64; 2], yaw_rad: f64) {
        self.hold_m = at_m;
        self.yaw_rad = yaw_rad;
        self.current = None;
        self.brake = false;
        self.waypoint_count = 0;
        self.next_waypoint = 0;
    }

    /// Whether a move is in progress at `now_ns`.
    pub fn is_moving(&self, now_ns: u64) -> bool {
        self.current.is_some_and(|m| !m.is_done(now_ns)) || self.next_waypoint < self.waypoint_count
    }

    /// Where the reference is at `now_ns` \[m\].
    pub fn position_m(&self, now_ns: u64) -> [f64; 2] {
        let r = self.sample_current(now_ns);
        [r.state[0], r.state[1]]
    }

    /// A move to `target_m`: from where the reference is now, or, while a
    /// move is in progress, from where that move brakes to.
    pub fn goto(&mut self, now_ns: u64, target_m: [f64; 2]) -> Result<(), ReferenceError> {
        self.trajectory(now_ns, &[target_m])
    }

    /// Moves through `points_m` in turn (at most [`MAX_WAYPOINTS`]),
    /// stopping at each; the first leg starts as a [`goto`](Self::goto)
    /// does.
    pub fn trajectory(&mut self, now_ns: u64, points_m: &[[f64; 2]]) -> Result<(), ReferenceError> {
        let n = points_m.len().min(MAX_WAYPOINTS);
        // Every leg must plan: check them all before taking any.
        let mut from = self.position_m(now_ns);
        for p in &points_m[..n] {
            PlanarMotionProfile::plan(from, *p, &self.limits)?;
            from = *p;
        }
        if n == 0 {
            return Ok(());
        }
        self.waypoints_m[..n].copy_from_slice(&points_m[..n]);
        self.waypoint_count = n;
        self.next_waypoint = 0;
        match self.current {
            Some(m) if !m.is_done(now_ns) => self.brake = true,
            _ => self.current = None,
        }
        self.advance(now_ns);
        Ok(())
    }

    /// Brakes the move in progress if it is to and can, and starts the next
    /// leg once it is over.
    fn advance(&mut self, now_ns: u64) {
        if let Some(m) = self.current {
            let t_s = m.elapsed_s(now_ns);
            if self.brake
                && let Some(braked) = m.profile.braked_at(t_s)
            {
                self.hold_m = braked.target_m();
                self.current = Some(Move {
                    profile: braked,
                    start_ns: m.start_ns,
                });
                self.brake = false;
            }
        }
        if self.current.is_some_and(|m| !m.is_done(now_ns)) {
            return;
        }
        self.current = None;
        self.brake = false;
        if self.next_waypoint < self.waypoint_count {
            let target = self.waypoints_m[self.next_waypoint];
            self.next_waypoint += 1;
            // Every leg was planned before (`trajectory`): only a
            // non-finite point fails, and none is taken.
            if let Ok(profile) = PlanarMotionProfile::plan(self.hold_m, target, &self.limits) {
                self.hold_m = target;
                self.current = Some(Move {
                    profile,
                    start_ns: now_ns,
                });
            }
        }
    }

    fn sample_current(&self, now_ns: u64) -> Reference {
        let mut r = Reference::default();
        r.state[0] = self.hold_m[0];
        r.state[1] = self.hold_m[1];
        r.state[4] = self.yaw_rad;
        if let Some(m) = &self.current {
            let s = m.profile.sample(m.elapsed_s(now_ns));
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
        self.advance(now_ns);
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
    fn a_new_target_while_moving_brakes_within_the_limits_then_goes() {
        let mut p = ReferencePlan::new(limits());
        p.goto(0, [5.0, 0.0]).unwrap();
        let dt_ns = 5_000_000;
        let dt_s = dt_ns as f64 * 1e-9;
        let mut prev = p.sample(0);
        let mut reached = false;
        for k in 1..4000u64 {
            let t = k * dt_ns;
            if t == 3_600_000_000 {
                p.goto(t, [0.0, 0.0]).unwrap();
            }
            let r = p.sample(t);
            let (v, a) = (r.state[5], r.accel_m_s2[0]);
            assert!(v.abs() <= 1.0 + 1e-9, "tick {k}: {v} m/s");
            assert!(a.abs() <= 0.8 + 1e-9, "tick {k}: {a} m/s^2");
            assert!((v - prev.state[5]).abs() <= 0.8 * dt_s + 1e-9, "tick {k}");
            assert!(
                (r.state[0] - prev.state[0]).abs() <= 1.0 * dt_s + 1e-9,
                "tick {k}"
            );
            reached |= r.state[0] == 0.0 && !p.is_moving(t);
            prev = r;
        }
        assert!(reached, "back at the origin: {:?}", prev.state);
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
