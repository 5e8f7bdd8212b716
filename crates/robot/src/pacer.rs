//! Pacing the loop: waiting for each tick's absolute deadline.
//!
//! The loop asks the pacer to wake it at a deadline on the loop's clock
//! (nanoseconds since the loop started). The daemon's real-time pacer
//! sleeps on `CLOCK_MONOTONIC` (in `bbr-daemon`: this crate has no clock of
//! its own); [`SimPacer`] jumps simulated time to the deadline, so the same
//! loop runs deterministically and as fast as the machine goes.

use super::clock::Clock;

/// Wakes the loop at absolute deadlines.
pub trait Pacer: Clock {
    /// Returns at `deadline_ns` or, when that is past, at once; gives the
    /// time it returned \[ns on the loop's clock\].
    fn wait_until(&mut self, deadline_ns: u64) -> u64;
    /// The loop clock's zero on `CLOCK_MONOTONIC` \[ns\], for keeping the
    /// loop's phase to the IMU's sample times (none on a simulated clock).
    fn start_monotonic_ns(&self) -> Option<u64> {
        None
    }
}

/// Simulated time: each wait moves the clock to the deadline at once.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimPacer {
    now_ns: u64,
}

impl SimPacer {
    /// A simulated clock at 0.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Clock for SimPacer {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }
}

impl Pacer for SimPacer {
    fn wait_until(&mut self, deadline_ns: u64) -> u64 {
        self.now_ns = self.now_ns.max(deadline_ns);
        self.now_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_time_jumps_to_the_deadline() {
        let mut p = SimPacer::new();
        assert_eq!(p.wait_until(5_000_000), 5_000_000);
        assert_eq!(p.now_ns(), 5_000_000);
        assert_eq!(p.wait_until(1_000), 5_000_000, "time never goes back");
    }
}
