//! Time for the loop: simulated (driven by the simulator) or the monotonic
//! clock on the robot.

/// A source of time in nanoseconds since the loop started.
pub trait Clock {
    /// Now \[ns\].
    fn now_ns(&self) -> u64;
}

/// Simulated time: advanced explicitly by the simulator, so a run does not
/// depend on the machine's speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimClock {
    now_ns: u64,
}

impl SimClock {
    /// A clock at t = 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time forward by `dt_ns`.
    pub fn advance_ns(&mut self, dt_ns: u64) {
        self.now_ns += dt_ns;
    }
}

impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }
}
