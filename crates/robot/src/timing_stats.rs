//! The loop's timing statistics: histograms of the wake latency and of the
//! compute time with 1 µs bins, allocated at start, so that adding a tick
//! allocates nothing.

use serde::Serialize;

/// Bins of 1 µs; the last holds everything from `BINS - 1` µs on.
const BINS: usize = 5001;

/// A histogram of durations with 1 µs bins.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u32]>,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram (the one allocation).
    pub fn new() -> Self {
        Self {
            bins: vec![0; BINS].into_boxed_slice(),
            count: 0,
            sum_ns: 0,
            max_ns: 0,
        }
    }

    /// Adds one duration \[ns\].
    pub fn add(&mut self, ns: u64) {
        let bin = ((ns / 1000) as usize).min(BINS - 1);
        self.bins[bin] = self.bins[bin].saturating_add(1);
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// How many durations were added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q` quantile \[µs\]: the upper edge of the bin that holds it (so
    /// at most 1 µs above the true value), or the maximum if that is less.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let want = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                if i == BINS - 1 {
                    return self.max_us();
                }
                let edge_us = (i + 1) as f64;
                return edge_us.min(self.max_us());
            }
        }
        self.max_us()
    }

    /// The largest \[µs\].
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 * 1e-3
    }

    /// The mean \[µs\].
    pub fn mean_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64 * 1e-3
        }
    }
}

/// The loop's timing over a run.
#[derive(Debug, Clone, Default)]
pub struct TimingStats {
    /// From each deadline to the loop's waking.
    pub wake_latency: Histogram,
    /// From waking to the command sent and the record handed on.
    pub compute: Histogram,
    /// Ticks whose work ran past the next deadline.
    pub overruns: u64,
    /// Deadlines skipped because the loop was more than a period behind.
    pub missed_ticks: u64,
}

/// The figures of [`TimingStats`] for a summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingSummary {
    /// Median wake latency \[µs\].
    pub wake_latency_p50_us: f64,
    /// 99th percentile \[µs\].
    pub wake_latency_p99_us: f64,
    /// 99.9th percentile \[µs\].
    pub wake_latency_p999_us: f64,
    /// The largest \[µs\].
    pub wake_latency_max_us: f64,
    /// Median compute time \[µs\].
    pub compute_p50_us: f64,
    /// 99th percentile \[µs\].
    pub compute_p99_us: f64,
    /// The largest \[µs\].
    pub compute_max_us: f64,
    /// Deadlines skipped.
    pub missed_ticks: u64,
    /// Ticks that ran past the next deadline.
    pub overruns: u64,
}

impl TimingStats {
    /// The summary figures.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            wake_latency_p50_us: self.wake_latency.quantile_us(0.5),
            wake_latency_p99_us: self.wake_latency.quantile_us(0.99),
            wake_latency_p999_us: self.wake_latency.quantile_us(0.999),
            wake_latency_max_us: self.wake_latency.max_us(),
            compute_p50_us: self.compute.quantile_us(0.5),
            compute_p99_us: self.compute.quantile_us(0.99),
            compute_max_us: self.compute.max_us(),
            missed_ticks: self.missed_ticks,
            overruns: self.overruns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_upper_bin_edges() {
        let mut h = Histogram::new();
        for us in 0..100u64 {
            h.add(us * 1000 + 500);
        }
        h.add(20_000_000);
        assert_eq!(h.count(), 101);
        assert_eq!(h.quantile_us(0.5), 51.0);
        assert_eq!(h.quantile_us(0.99), 100.0);
        assert!((h.max_us() - 20_000.0).abs() < 1e-9);
        assert_eq!(
            h.quantile_us(1.0),
            20_000.0,
            "the overflow bin gives the max"
        );
        let one = {
            let mut h = Histogram::new();
            h.add(300);
            h
        };
        assert_eq!(one.quantile_us(0.5), 0.3, "never above the max");
    }
}
