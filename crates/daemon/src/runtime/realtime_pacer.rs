//! The daemon's pacer: the machine's monotonic clock. Each wait sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` until a little before
//! the deadline and spins the rest, so that deadlines do not drift as
//! relative sleeps would.

use bbr_robot::clock::Clock;
use bbr_robot::pacer::Pacer;

/// `CLOCK_MONOTONIC` now.
fn monotonic_now() -> libc::timespec {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given; CLOCK_MONOTONIC
    // exists on every Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts
}

fn timespec_ns(ts: &libc::timespec) -> u64 {
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// `CLOCK_MONOTONIC` now \[ns\] (what `std::time::Instant` reads on Linux).
pub fn monotonic_now_ns() -> u64 {
    timespec_ns(&monotonic_now())
}

/// The machine's monotonic clock, paced with absolute sleeps.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicPacer {
    start_ns: u64,
    spin_ns: u64,
}

impl MonotonicPacer {
    /// A clock that starts now; each wait sleeps until `spin_us` before the
    /// deadline and spins from there.
    pub fn start(spin_us: u32) -> Self {
        Self {
            start_ns: timespec_ns(&monotonic_now()),
            spin_ns: u64::from(spin_us) * 1000,
        }
    }

    /// The clock's start on `CLOCK_MONOTONIC` \[ns\] (what
    /// `std::time::Instant` also reads on Linux).
    pub fn start_monotonic_ns(&self) -> u64 {
        self.start_ns
    }
}

impl Clock for MonotonicPacer {
    fn now_ns(&self) -> u64 {
        timespec_ns(&monotonic_now()).saturating_sub(self.start_ns)
    }
}

impl Pacer for MonotonicPacer {
    fn start_monotonic_ns(&self) -> Option<u64> {
        Some(self.start_ns)
    }

    fn wait_until(&mut self, deadline_ns: u64) -> u64 {
        let sleep_to = (self.start_ns + deadline_ns).saturating_sub(self.spin_ns);
        let ts = libc::timespec {
            tv_sec: (sleep_to / 1_000_000_000) as libc::time_t,
            tv_nsec: (sleep_to % 1_000_000_000) as libc::c_long,
        };
        if self.now_ns() + self.spin_ns < deadline_ns {
            // An absolute sleep: a signal (EINTR) only makes it return
            // early, and then it is simply asked again.
            loop {
                // SAFETY: clock_nanosleep reads the timespec it is given;
                // with TIMER_ABSTIME the remainder pointer may be null.
                let rc = unsafe {
                    libc::clock_nanosleep(
                        libc::CLOCK_MONOTONIC,
                        libc::TIMER_ABSTIME,
                        &ts,
                        std::ptr::null_mut(),
                    )
                };
                if rc != libc::EINTR {
                    break;
                }
            }
        }
        loop {
            let now = self.now_ns();
            if now >= deadline_ns {
                return now;
            }
            std::hint::spin_loop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_deadlines_do_not_drift() {
        let mut p = MonotonicPacer::start(20);
        let period = 2_000_000;
        let mut last = 0;
        for k in 1..=50u64 {
            let woke = p.wait_until(k * period);
            assert!(woke >= k * period, "woke before its deadline");
            last = woke;
        }
        // 50 absolute deadlines: the end is at 100 ms however long each
        // tick took (a relative sleep would add up the lateness). A loaded
        // machine may be late on the last one; it cannot be early.
        assert!(last >= 100_000_000);
        assert!(last < 100_000_000 + 50_000_000, "{last} ns");
    }

    #[test]
    fn a_past_deadline_returns_at_once() {
        let mut p = MonotonicPacer::start(0);
        let now = p.wait_until(1_000_000);
        let t = std::time::Instant::now();
        let woke = p.wait_until(0);
        assert!(woke >= now);
        assert!(t.elapsed() < std::time::Duration::from_millis(5));
    }
}
