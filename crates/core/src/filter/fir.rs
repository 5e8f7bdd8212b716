//! A finite impulse response filter with `N` taps (a const generic), over
//! scalars or fixed-size vectors of channels, and the frequency response of a
//! tap set.
//!
//! y\[k\] = Σ_{j=0}^{N−1} h\[j\] · x\[k−j\]. The state is a ring buffer of the
//! last `N` inputs (stack-allocated); [`Fir::step`] is allocation-free and
//! runs in O(N).

use super::Sample;
use nalgebra::Complex;
use std::f64::consts::PI;

/// A FIR filter with `N` taps over samples of type `S` (`f64`, or an
/// `SVector<f64, D>` whose channels are filtered independently).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fir<S: Sample, const N: usize> {
    taps: [f64; N],
    buffer: [S; N],
    /// Where the next input goes.
    head: usize,
}

impl<S: Sample, const N: usize> Fir<S, N> {
    /// A filter with taps `h[0..N]` (h\[0\] multiplies the newest input),
    /// starting from an all-zero history.
    ///
    /// `N = 0` is a compile-time error.
    pub fn new(taps: [f64; N]) -> Self {
        const { assert!(N > 0, "a FIR filter needs at least one tap") };
        Self {
            taps,
            buffer: [S::zero(); N],
            head: 0,
        }
    }

    /// The taps.
    pub fn taps(&self) -> &[f64; N] {
        &self.taps
    }

    /// Fills the history with `x` (so that a constant input `x` produces
    /// `x · Σh` from the first step on: no start-up transient).
    pub fn reset_to(&mut self, x: S) {
        self.buffer = [x; N];
        self.head = 0;
    }

    /// Clears the history.
    pub fn reset(&mut self) {
        self.reset_to(S::zero());
    }

    /// Feeds one input and returns the output. Allocation-free, O(N).
    #[inline]
    pub fn step(&mut self, x: S) -> S {
        self.buffer[self.head] = x;
        // Newest first: buffer[head], buffer[head-1], ..., wrapping around.
        let mut acc = S::zero();
        let mut j = 0;
        for i in (0..=self.head).rev() {
            acc = acc.add(self.buffer[i].scale(self.taps[j]));
            j += 1;
        }
        for i in (self.head + 1..N).rev() {
            acc = acc.add(self.buffer[i].scale(self.taps[j]));
            j += 1;
        }
        self.head = if self.head + 1 == N { 0 } else { self.head + 1 };
        acc
    }
}

/// The response of a filter at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrequencyPoint {
    /// Frequency \[Hz\].
    pub f_hz: f64,
    /// H(e^{jω}), ω = 2π f / f_s.
    pub h: Complex<f64>,
    /// |H| (linear gain).
    pub magnitude: f64,
    /// 20 log10 |H| \[dB\].
    pub magnitude_db: f64,
    /// arg H in (−π, π] \[rad\].
    pub phase_rad: f64,
    /// Group delay −dφ/dω \[samples\] (NaN where |H| = 0).
    pub group_delay_samples: f64,
}

impl FrequencyPoint {
    /// The point from H and its derivative-based group delay.
    pub(crate) fn new(f_hz: f64, h: Complex<f64>, group_delay_samples: f64) -> Self {
        let magnitude = h.norm();
        Self {
            f_hz,
            h,
            magnitude,
            magnitude_db: 20.0 * magnitude.log10(),
            phase_rad: h.arg(),
            group_delay_samples,
        }
    }

    /// The group delay in seconds at sample rate `fs_hz`.
    pub fn group_delay_s(&self, fs_hz: f64) -> f64 {
        self.group_delay_samples / fs_hz
    }
}

/// The frequency response of the tap set `taps` at `f_hz` for sample rate
/// `fs_hz`: H = Σ h\[n\] e^{−jωn}, and the group delay
/// τ = Re(Σ n h\[n\] e^{−jωn} / H) \[samples\].
pub fn response(taps: &[f64], f_hz: f64, fs_hz: f64) -> FrequencyPoint {
    let w = 2.0 * PI * f_hz / fs_hz;
    let mut h = Complex::new(0.0, 0.0);
    let mut nh = Complex::new(0.0, 0.0);
    for (n, &t) in taps.iter().enumerate() {
        let e = Complex::from_polar(1.0, -w * n as f64);
        h += e * t;
        nh += e * (t * n as f64);
    }
    let gd = if h.norm() > 0.0 {
        (nh / h).re
    } else {
        f64::NAN
    };
    FrequencyPoint::new(f_hz, h, gd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn impulse_response_is_the_taps() {
        let taps = [0.1, 0.2, 0.3, 0.25, 0.15];
        let mut f: Fir<f64, 5> = Fir::new(taps);
        let out: Vec<f64> = (0..8)
            .map(|k| f.step(if k == 0 { 1.0 } else { 0.0 }))
            .collect();
        assert_eq!(&out[..5], &taps);
        assert_eq!(&out[5..], &[0.0; 3]);
    }

    #[test]
    fn matches_direct_convolution_on_vectors() {
        let taps = [0.5, -0.25, 0.125, 1.0];
        let xs: Vec<Vector3<f64>> = (0..20)
            .map(|k| Vector3::new(k as f64, (k as f64).sin(), (k * k) as f64 * 0.01))
            .collect();
        let mut f: Fir<Vector3<f64>, 4> = Fir::new(taps);
        for k in 0..xs.len() {
            let y = f.step(xs[k]);
            let mut want = Vector3::zeros();
            for (j, t) in taps.iter().enumerate() {
                if k >= j {
                    want += xs[k - j] * *t;
                }
            }
            assert!((y - want).norm() < 1e-12, "k = {k}");
        }
    }

    #[test]
    fn reset_to_removes_the_start_up_transient() {
        let taps = [0.2; 5];
        let mut f: Fir<f64, 5> = Fir::new(taps);
        f.reset_to(3.0);
        assert!((f.step(3.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn one_tap_filter_is_a_gain() {
        let mut f: Fir<f64, 1> = Fir::new([2.0]);
        assert_eq!(f.step(1.5), 3.0);
        assert_eq!(f.step(-1.0), -2.0);
    }

    #[test]
    fn response_of_a_symmetric_filter_has_constant_group_delay() {
        let taps = [0.1, 0.2, 0.4, 0.2, 0.1];
        for f_hz in [1.0, 10.0, 30.0, 60.0] {
            let p = response(&taps, f_hz, 200.0);
            assert!((p.group_delay_samples - 2.0).abs() < 1e-12);
            assert!((p.group_delay_s(200.0) - 0.01).abs() < 1e-14);
        }
        let dc = response(&taps, 0.0, 200.0);
        assert!((dc.magnitude - 1.0).abs() < 1e-12);
    }

    #[test]
    fn response_matches_a_measured_sinusoid() {
        let taps = [0.3, -0.1, 0.5, 0.05];
        let fs = 200.0;
        let f_hz = 23.0;
        let p = response(&taps, f_hz, fs);
        let mut f: Fir<f64, 4> = Fir::new(taps);
        let w = 2.0 * PI * f_hz / fs;
        for k in 0..100 {
            let y = f.step((w * k as f64).cos());
            if k >= 4 {
                let want = p.magnitude * (w * k as f64 + p.phase_rad).cos();
                assert!((y - want).abs() < 1e-12);
            }
        }
    }
}
