//! The average of the samples that arrived during one control tick: the
//! gyro oversampling of the thesis's Sec. 5.1.2 (gyro read at 760 Hz, the
//! loop at 200 Hz: 3 or 4 raw samples per 5 ms tick, 19 per 5 ticks).
//!
//! Averaging N samples of white noise of variance σ² gives σ²/N (test
//! `variance_falls_as_one_over_n`). It is a boxcar (moving average) over the
//! tick, so its effect on a signal at f is the gain
//! |sin(Nπf/f_r) / (N sin(πf/f_r))| ([`boxcar_gain`]) and a delay of (N−1)/2
//! raw samples: at f_r = 760 Hz, N = 4, that is 0.942 (−0.52 dB) at 37 Hz
//! and a 1.97 ms delay. So the average cuts the gyro's own broadband noise
//! (by 3.8× in variance at 760 Hz/200 Hz) but leaves a 20-50 Hz vibration
//! (Fig. 5.9) that is really there almost untouched: that is what the torque
//! FIR is for. What it does remove is what a plain 200 Hz sample would alias
//! into the loop's band: vibration at 163 Hz or 237 Hz (seen at 37 Hz at
//! 200 Hz) is cut to 0.17 and 0.21 (N = 4; 0.48 and 0.08 for N = 3), and
//! 190 Hz (seen at 10 Hz) to 0 (N = 4) — a plausible reason why the thesis
//! saw the averaging reduce the noise (Fig. 5.12).

use super::Sample;
use nalgebra::Vector3;
use std::f64::consts::PI;

/// Accumulates raw samples and returns their mean once per tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oversampler<S: Sample> {
    sum: S,
    count: u32,
    last_mean: S,
}

/// The gyro oversampler: raw body rates \[rad/s\] in, tick means out.
pub type GyroOversampler = Oversampler<Vector3<f64>>;

impl<S: Sample> Default for Oversampler<S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<S: Sample> Oversampler<S> {
    /// An empty accumulator whose held mean is zero.
    pub fn new() -> Self {
        Self {
            sum: S::zero(),
            count: 0,
            last_mean: S::zero(),
        }
    }

    /// Adds one raw sample (e.g. a gyro reading \[rad/s\]). O(1).
    #[inline]
    pub fn push(&mut self, raw: S) {
        self.sum = self.sum.add(raw);
        self.count = self.count.saturating_add(1);
    }

    /// How many samples arrived since the last tick.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Ends the tick: the mean of the samples since the last tick, or `None`
    /// if none arrived (the accumulator is emptied either way). O(1).
    #[inline]
    pub fn take(&mut self) -> Option<S> {
        if self.count == 0 {
            return None;
        }
        let mean = self.sum.scale(1.0 / f64::from(self.count));
        self.sum = S::zero();
        self.count = 0;
        self.last_mean = mean;
        Some(mean)
    }

    /// Like [`take`](Self::take), but holds the previous tick's mean when no
    /// sample arrived.
    #[inline]
    pub fn take_or_hold(&mut self) -> S {
        match self.take() {
            Some(m) => m,
            None => self.last_mean,
        }
    }
}

/// The gain of averaging `n` consecutive samples taken at `raw_rate_hz`, at
/// frequency `f_hz`: |sin(nπf/f_r) / (n sin(πf/f_r))|.
pub fn boxcar_gain(n: u32, f_hz: f64, raw_rate_hz: f64) -> f64 {
    let x = PI * f_hz / raw_rate_hz;
    let n = f64::from(n.max(1));
    if x.sin().abs() < 1e-15 {
        1.0
    } else {
        ((n * x).sin() / (n * x.sin())).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::test_rng::Rng;

    #[test]
    fn mean_of_the_tick_and_hold() {
        let mut o = GyroOversampler::new();
        assert_eq!(o.take(), None);
        o.push(Vector3::new(1.0, 2.0, 3.0));
        o.push(Vector3::new(3.0, 2.0, 1.0));
        assert_eq!(o.count(), 2);
        assert_eq!(o.take(), Some(Vector3::new(2.0, 2.0, 2.0)));
        assert_eq!(o.count(), 0);
        assert_eq!(o.take_or_hold(), Vector3::new(2.0, 2.0, 2.0));
        o.push(Vector3::new(-1.0, 0.0, 0.0));
        assert_eq!(o.take_or_hold(), Vector3::new(-1.0, 0.0, 0.0));
    }

    #[test]
    fn variance_falls_as_one_over_n() {
        let sigma = 0.02;
        let ticks = 40_000;
        for n in [1_u32, 2, 4, 8] {
            let mut rng = Rng::new(7 + u64::from(n));
            let mut o: Oversampler<f64> = Oversampler::new();
            let mut s2 = 0.0;
            for _ in 0..ticks {
                for _ in 0..n {
                    o.push(sigma * rng.normal());
                }
                let m = o.take().unwrap();
                s2 += m * m;
            }
            let var = s2 / ticks as f64;
            let want = sigma * sigma / f64::from(n);
            // 40 000 samples: the variance estimate's relative sd is 0.7%.
            assert!((var / want - 1.0).abs() < 0.04, "N = {n}: {var} vs {want}");
        }
    }

    #[test]
    fn at_760_hz_into_200_hz_ticks_get_3_or_4_samples() {
        // Raw sample i at i/760 s, tick k ends at k/200 s: 19 samples per 5
        // ticks. Each tick's variance is σ²/N_k.
        let sigma = 0.01;
        let mut rng = Rng::new(42);
        let mut o = GyroOversampler::new();
        let mut i: u64 = 0;
        let (mut sum_var_ratio, mut counts) = (0.0, [0_u32; 6]);
        let ticks = 30_000_u64;
        let mut s2 = [0.0_f64; 6];
        for k in 1..=ticks {
            // Samples with i/760 < k/200, i.e. 200 i < 760 k.
            while 200 * i < 760 * k {
                o.push(Vector3::new(sigma * rng.normal(), 0.0, 0.0));
                i += 1;
            }
            let n = o.count() as usize;
            counts[n] += 1;
            let m = o.take().unwrap();
            s2[n] += m[0] * m[0];
            sum_var_ratio += 1.0 / n as f64;
        }
        assert_eq!(counts[3] + counts[4], ticks as u32);
        assert!((f64::from(counts[4]) / f64::from(counts[3]) - 4.0).abs() < 0.01);
        for n in [3, 4] {
            let var = s2[n] / f64::from(counts[n]);
            let want = sigma * sigma / n as f64;
            assert!((var / want - 1.0).abs() < 0.06, "N = {n}: {var} vs {want}");
        }
        let mean_ratio = sum_var_ratio / ticks as f64;
        assert!((mean_ratio - (4.0 / 5.0 / 4.0 + 1.0 / 5.0 / 3.0)).abs() < 1e-3);
    }

    #[test]
    fn boxcar_gain_figures() {
        assert!((boxcar_gain(4, 37.0, 760.0) - 0.94245).abs() < 1e-5);
        assert!((boxcar_gain(4, 163.0, 760.0) - 0.17299).abs() < 1e-5);
        assert!((boxcar_gain(4, 237.0, 760.0) - 0.21113).abs() < 1e-5);
        assert!((boxcar_gain(3, 163.0, 760.0) - 0.48091).abs() < 1e-5);
        assert!((boxcar_gain(3, 237.0, 760.0) - 0.08076).abs() < 1e-5);
        assert!(boxcar_gain(4, 190.0, 760.0) < 1e-12);
        assert_eq!(boxcar_gain(4, 0.0, 760.0), 1.0);
        assert_eq!(boxcar_gain(1, 100.0, 760.0), 1.0);
    }
}
