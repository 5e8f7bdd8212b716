//! The motor board's encoder counts, unwrapped: the board sends each wheel's
//! count as an `i32` that wraps (`docs/protocol.md`), so a step from
//! `i32::MAX` to `i32::MIN` is one count of motion, not 2³² backwards. The
//! host keeps the running total in an `i64` from the differences between
//! frames (taken modulo 2³², as the protocol says).
//!
//! After the board restarts (its counts start again from 0) or the port is
//! reopened, the first count is a new origin, not motion: the total goes on
//! from where it was, so the wheel angles (the odometry) do not jump.

/// Running totals of the three wheels' counts.
#[derive(Debug, Clone, Default)]
pub struct CountUnwrapper {
    last: Option<[i32; 3]>,
    total: [i64; 3],
    /// The next count is a new origin (a restart): no motion from it.
    rebase: bool,
}

impl CountUnwrapper {
    /// Takes a frame's counts and returns the running totals. The first
    /// frame's counts are the totals (the board's own zero).
    pub fn update(&mut self, counts: [i32; 3]) -> [i64; 3] {
        match self.last {
            Some(last) if !self.rebase => {
                for ((t, n), l) in self.total.iter_mut().zip(counts).zip(last) {
                    *t = t.wrapping_add(i64::from(n.wrapping_sub(l)));
                }
            }
            Some(_) => {}
            None => self.total = counts.map(i64::from),
        }
        self.rebase = false;
        self.last = Some(counts);
        self.total
    }

    /// The sender restarted, or the link was reopened: the next counts are
    /// a new origin, and the totals go on from where they are.
    pub fn rebase(&mut self) {
        self.rebase = self.last.is_some();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wrap_is_one_count_and_a_restart_no_jump() {
        let mut u = CountUnwrapper::default();
        assert_eq!(
            u.update([i32::MAX - 1, 5, i32::MIN + 1]),
            [i64::from(i32::MAX) - 1, 5, i64::from(i32::MIN) + 1]
        );
        // Wheel 1 forward over the wrap, wheel 3 backward over it.
        let t = u.update([i32::MIN + 1, 6, i32::MAX]);
        assert_eq!(t, [i64::from(i32::MAX) + 2, 6, i64::from(i32::MIN) - 1]);
        u.rebase();
        // The board restarted: its counts from 0; the totals stay.
        assert_eq!(u.update([0, 0, 0]), t);
        assert_eq!(u.update([10, -3, 1]), [t[0] + 10, t[1] - 3, t[2] + 1]);
    }
}
