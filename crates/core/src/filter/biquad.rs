//! A second-order IIR section (biquad) in direct form II transposed, with
//! the RBJ "Audio EQ Cookbook" designs (bilinear transform prewarped at the
//! centre/corner frequency f0).
//!
//! H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²). Direct form II
//! transposed: y = b0 x + s1; s1 ← b1 x − a1 y + s2; s2 ← b2 x − a2 y. Two
//! state values per channel; [`Biquad::step`] is allocation-free, O(1).

use super::{FilterError, Sample, check_positive, fir};
use crate::filter::fir::FrequencyPoint;
use std::f64::consts::PI;

/// Normalised biquad coefficients (a0 = 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiquadCoefficients {
    /// Numerator b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator a1, a2 (a0 = 1).
    pub a: [f64; 2],
}

impl BiquadCoefficients {
    fn rbj(fs_hz: f64, f0_hz: f64, q: f64) -> Result<(f64, f64), FilterError> {
        let fs = check_positive("fs_hz", fs_hz)?;
        check_positive("q", q)?;
        let nyq = fs / 2.0;
        if !(f0_hz.is_finite() && f0_hz > 0.0 && f0_hz < nyq) {
            return Err(FilterError::FrequencyOutOfRange {
                name: "f0_hz",
                value_hz: f0_hz,
                nyquist_hz: nyq,
            });
        }
        let w0 = 2.0 * PI * f0_hz / fs;
        Ok((w0.cos(), w0.sin() / (2.0 * q)))
    }

    fn normalised(b: [f64; 3], a0: f64, a1: f64, a2: f64) -> Self {
        Self {
            b: [b[0] / a0, b[1] / a0, b[2] / a0],
            a: [a1 / a0, a2 / a0],
        }
    }

    /// Low-pass, corner `f0_hz`, quality `q` (1/√2: Butterworth); unit DC gain.
    pub fn lowpass(fs_hz: f64, f0_hz: f64, q: f64) -> Result<Self, FilterError> {
        let (c, al) = Self::rbj(fs_hz, f0_hz, q)?;
        let b = [(1.0 - c) / 2.0, 1.0 - c, (1.0 - c) / 2.0];
        Ok(Self::normalised(b, 1.0 + al, -2.0 * c, 1.0 - al))
    }

    /// High-pass, corner `f0_hz`, quality `q`; unit gain at Nyquist.
    pub fn highpass(fs_hz: f64, f0_hz: f64, q: f64) -> Result<Self, FilterError> {
        let (c, al) = Self::rbj(fs_hz, f0_hz, q)?;
        let b = [(1.0 + c) / 2.0, -(1.0 + c), (1.0 + c) / 2.0];
        Ok(Self::normalised(b, 1.0 + al, -2.0 * c, 1.0 - al))
    }

    /// Band-pass with unit peak gain at `f0_hz`, bandwidth ≈ f0/q.
    pub fn bandpass(fs_hz: f64, f0_hz: f64, q: f64) -> Result<Self, FilterError> {
        let (c, al) = Self::rbj(fs_hz, f0_hz, q)?;
        Ok(Self::normalised(
            [al, 0.0, -al],
            1.0 + al,
            -2.0 * c,
            1.0 - al,
        ))
    }

    /// Notch at `f0_hz` (zero gain there), bandwidth ≈ f0/q; unit gain at DC.
    pub fn notch(fs_hz: f64, f0_hz: f64, q: f64) -> Result<Self, FilterError> {
        let (c, al) = Self::rbj(fs_hz, f0_hz, q)?;
        Ok(Self::normalised(
            [1.0, -2.0 * c, 1.0],
            1.0 + al,
            -2.0 * c,
            1.0 - al,
        ))
    }

    /// The response at `f_hz` for sample rate `fs_hz`.
    pub fn response(&self, f_hz: f64, fs_hz: f64) -> FrequencyPoint {
        let num = fir::response(&self.b, f_hz, fs_hz);
        let den = fir::response(&[1.0, self.a[0], self.a[1]], f_hz, fs_hz);
        FrequencyPoint::new(
            f_hz,
            num.h / den.h,
            num.group_delay_samples - den.group_delay_samples,
        )
    }

    /// Whether both poles are strictly inside the unit circle.
    pub fn is_stable(&self) -> bool {
        // Jury's conditions for z² + a1 z + a2.
        let [a1, a2] = self.a;
        a2.abs() < 1.0 && a1.abs() < 1.0 + a2
    }
}

/// A biquad over samples of type `S` (scalar or fixed-size vector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad<S: Sample> {
    c: BiquadCoefficients,
    s1: S,
    s2: S,
}

impl<S: Sample> Biquad<S> {
    /// A biquad with coefficients `c`, zero state.
    pub fn new(c: BiquadCoefficients) -> Self {
        Self {
            c,
            s1: S::zero(),
            s2: S::zero(),
        }
    }

    /// The coefficients.
    pub fn coefficients(&self) -> &BiquadCoefficients {
        &self.c
    }

    /// Clears the state.
    pub fn reset(&mut self) {
        self.s1 = S::zero();
        self.s2 = S::zero();
    }

    /// Sets the state to the steady state of the constant input `x` (no
    /// start-up transient for a constant signal; needs 1 + a1 + a2 ≠ 0).
    pub fn reset_to(&mut self, x: S) {
        let [b0, b1, b2] = self.c.b;
        let [a1, a2] = self.c.a;
        let den = 1.0 + a1 + a2;
        let g = if den != 0.0 {
            (b0 + b1 + b2) / den
        } else {
            0.0
        };
        let y = x.scale(g);
        // s2 = b2 x − a2 y; s1 = b1 x − a1 y + s2.
        self.s2 = x.scale(b2).add(y.scale(-a2));
        self.s1 = x.scale(b1).add(y.scale(-a1)).add(self.s2);
    }

    /// Feeds one input and returns the output. Allocation-free, O(1).
    #[inline]
    pub fn step(&mut self, x: S) -> S {
        let [b0, b1, b2] = self.c.b;
        let [a1, a2] = self.c.a;
        let y = x.scale(b0).add(self.s1);
        self.s1 = x.scale(b1).add(y.scale(-a1)).add(self.s2);
        self.s2 = x.scale(b2).add(y.scale(-a2));
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn measured_gain(c: BiquadCoefficients, f_hz: f64, fs: f64) -> (f64, f64) {
        // Run long enough for the transient to die, then fit amplitude and
        // phase by correlation over whole periods.
        let mut bq: Biquad<f64> = Biquad::new(c);
        let w = 2.0 * PI * f_hz / fs;
        let n = 20_000;
        let (mut sc, mut ss) = (0.0, 0.0);
        let mut count = 0;
        for k in 0..n {
            let y = bq.step((w * k as f64).cos());
            if k >= n / 2 {
                sc += y * (w * k as f64).cos();
                ss += y * (w * k as f64).sin();
                count += 1;
            }
        }
        let (a, b) = (2.0 * sc / count as f64, 2.0 * ss / count as f64);
        ((a * a + b * b).sqrt(), (-b).atan2(a))
    }

    #[test]
    fn rbj_designs_have_their_defining_gains() {
        let fs = 200.0;
        let lp = BiquadCoefficients::lowpass(fs, 20.0, 0.5_f64.sqrt()).unwrap();
        assert!((lp.response(0.0, fs).magnitude - 1.0).abs() < 1e-12);
        assert!((lp.response(20.0, fs).magnitude_db - -3.0103).abs() < 1e-3);
        assert!(lp.response(100.0, fs).magnitude < 1e-12);
        let hp = BiquadCoefficients::highpass(fs, 20.0, 0.5_f64.sqrt()).unwrap();
        assert!(hp.response(0.0, fs).magnitude < 1e-12);
        assert!((hp.response(100.0, fs).magnitude - 1.0).abs() < 1e-12);
        let bp = BiquadCoefficients::bandpass(fs, 37.0, 3.0).unwrap();
        assert!((bp.response(37.0, fs).magnitude - 1.0).abs() < 1e-12);
        let n = BiquadCoefficients::notch(fs, 37.0, 2.0).unwrap();
        assert!(n.response(37.0, fs).magnitude < 1e-12);
        assert!((n.response(0.0, fs).magnitude - 1.0).abs() < 1e-12);
        for c in [lp, hp, bp, n] {
            assert!(c.is_stable());
        }
    }

    #[test]
    fn measured_sinusoid_response_matches_the_analytic_one() {
        let fs = 200.0;
        let c = BiquadCoefficients::lowpass(fs, 15.0, 0.9).unwrap();
        for f in [2.0, 10.0, 15.0, 30.0, 70.0] {
            let (g, ph) = measured_gain(c, f, fs);
            let p = c.response(f, fs);
            assert!(
                (g - p.magnitude).abs() < 1e-6,
                "{f} Hz: {g} vs {}",
                p.magnitude
            );
            assert!((ph - p.phase_rad).abs() < 1e-6, "{f} Hz");
        }
    }

    #[test]
    fn group_delay_matches_the_phase_slope() {
        let fs = 200.0;
        let c = BiquadCoefficients::lowpass(fs, 15.0, 0.9).unwrap();
        for f in [1.0, 10.0, 25.0] {
            let h = 1e-4;
            let dphi = c.response(f + h, fs).phase_rad - c.response(f - h, fs).phase_rad;
            let dw = 2.0 * PI * 2.0 * h / fs;
            let gd = c.response(f, fs).group_delay_samples;
            assert!(
                (gd + dphi / dw).abs() < 1e-5,
                "{f} Hz: {gd} vs {}",
                -dphi / dw
            );
        }
    }

    #[test]
    fn vector_channels_are_independent_and_reset_to_is_steady() {
        let c = BiquadCoefficients::lowpass(200.0, 10.0, 0.7).unwrap();
        let mut v: Biquad<Vector3<f64>> = Biquad::new(c);
        let mut s: Biquad<f64> = Biquad::new(c);
        for k in 0..50 {
            let x = (k as f64 * 0.3).sin();
            let y = v.step(Vector3::new(x, 2.0 * x, 0.0));
            let ys = s.step(x);
            assert!((y[0] - ys).abs() < 1e-14 && (y[1] - 2.0 * ys).abs() < 1e-14 && y[2] == 0.0);
        }
        v.reset_to(Vector3::new(1.0, -2.0, 0.5));
        for _ in 0..5 {
            let y = v.step(Vector3::new(1.0, -2.0, 0.5));
            assert!((y - Vector3::new(1.0, -2.0, 0.5)).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(BiquadCoefficients::lowpass(200.0, 100.0, 0.7).is_err());
        assert!(BiquadCoefficients::lowpass(200.0, 0.0, 0.7).is_err());
        assert!(BiquadCoefficients::lowpass(200.0, 10.0, 0.0).is_err());
        assert!(BiquadCoefficients::notch(-1.0, 10.0, 1.0).is_err());
    }
}
