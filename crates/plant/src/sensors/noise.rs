//! Seeded noise sources and the shaping filters of the coloured noise.
//!
//! Every source draws from its own ChaCha8 stream: the generator is seeded
//! from the caller's seed (`seed_from_u64`, value-stable across platforms and
//! releases of `rand_chacha` 0.9) and moved to a fixed stream per source (see
//! [`streams`]). So the realization of one source does not depend on which
//! other sources are switched on, and two devices built from the same seed
//! never share numbers.
//!
//! The coloured noise is white Gaussian noise through a cascade of identical
//! second-order band-pass sections ([`Resonator`]), scaled so that its output
//! has a configured standard deviation.

use super::SensorError;
use super::profile::VibrationConfig;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// The most second-order sections one [`Resonator`] may cascade.
pub const MAX_SECTIONS: usize = 4;

/// The smallest −3 dB width of a resonator \[Hz\]: narrower peaks cannot be
/// resolved in any record the simulator makes, and their noise gain would
/// take very long to compute.
pub const MIN_WIDTH_HZ: f64 = 0.01;

/// The ChaCha stream of each noise source (the generator's seed is the
/// caller's; the stream separates the sources).
pub mod streams {
    /// Gyro white noise.
    pub const GYRO_WHITE: u64 = 0x100;
    /// Gyro bias random walk.
    pub const GYRO_WALK: u64 = 0x101;
    /// Accelerometer white noise.
    pub const ACCEL_WHITE: u64 = 0x102;
    /// Gyro vibration component `i` uses `GYRO_VIBRATION + i`.
    pub const GYRO_VIBRATION: u64 = 0x200;
    /// Motor current measurement noise.
    pub const MOTOR_CURRENT: u64 = 0x300;
}

/// A source of independent standard normal numbers (zero mean, unit
/// variance) from a seeded ChaCha8 stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    rng: ChaCha8Rng,
}

impl Gaussian {
    /// The source of `stream` for `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// One standard normal number.
    pub fn draw(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// Three independent standard normal numbers (x, y, z in that order).
    pub fn draw3(&mut self) -> Vector3<f64> {
        let x = self.draw();
        let y = self.draw();
        let z = self.draw();
        Vector3::new(x, y, z)
    }
}

/// A random walk on three axes: b_k = b_{k−1} + σ_step n_k, starting at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomWalk3 {
    value: Vector3<f64>,
    step_std: f64,
    gauss: Gaussian,
}

impl RandomWalk3 {
    /// A walk with the density `density_per_sqrt_hz` (units of the walked
    /// quantity per second per √Hz, e.g. rad/s²/√Hz for a gyro bias) sampled
    /// at `sample_rate_hz`: each step has σ = density / √(sample rate).
    pub fn new(density_per_sqrt_hz: f64, sample_rate_hz: f64, gauss: Gaussian) -> Self {
        Self {
            value: Vector3::zeros(),
            step_std: density_per_sqrt_hz / sample_rate_hz.sqrt(),
            gauss,
        }
    }

    /// Takes one step and returns the new value.
    pub fn step(&mut self) -> Vector3<f64> {
        self.value += self.gauss.draw3() * self.step_std;
        self.value
    }

    /// The current value.
    pub fn value(&self) -> Vector3<f64> {
        self.value
    }
}

/// A second-order IIR section (transposed direct form II),
/// H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl Biquad {
    /// The band-pass with unit gain at `centre_hz` and quality factor `q`
    /// at `sample_rate_hz`: the bilinear transform, prewarped at the centre,
    /// of (ω0/Q) s / (s² + (ω0/Q) s + ω0²). Needs 0 < centre < Nyquist, q > 0.
    pub fn band_pass(centre_hz: f64, q: f64, sample_rate_hz: f64) -> Self {
        let k = (PI * centre_hz / sample_rate_hz).tan();
        let norm = 1.0 + k / q + k * k;
        let b0 = k / q / norm;
        Self {
            b0,
            b1: 0.0,
            b2: -b0,
            a1: 2.0 * (k * k - 1.0) / norm,
            a2: (1.0 - k / q + k * k) / norm,
            s1: 0.0,
            s2: 0.0,
        }
    }

    /// Filters one sample.
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.s1;
        self.s1 = self.b1 * x - self.a1 * y + self.s2;
        self.s2 = self.b2 * x - self.a2 * y;
        y
    }

    /// Clears the state.
    pub fn reset(&mut self) {
        self.s1 = 0.0;
        self.s2 = 0.0;
    }

    /// |H| at `freq_hz` for `sample_rate_hz`.
    pub fn gain_at(&self, freq_hz: f64, sample_rate_hz: f64) -> f64 {
        let w = 2.0 * PI * freq_hz / sample_rate_hz;
        // Evaluate at z⁻¹ = e^{−jw}.
        let (s1, c1) = w.sin_cos();
        let (s2, c2) = (2.0 * w).sin_cos();
        let num_re = self.b0 + self.b1 * c1 + self.b2 * c2;
        let num_im = -(self.b1 * s1 + self.b2 * s2);
        let den_re = 1.0 + self.a1 * c1 + self.a2 * c2;
        let den_im = -(self.a1 * s1 + self.a2 * s2);
        (num_re.hypot(num_im)) / (den_re.hypot(den_im))
    }
}

/// A cascade of 1 to [`MAX_SECTIONS`] identical band-pass sections whose
/// cascade has unit gain at its centre and the given −3 dB width, followed
/// by a constant scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resonator {
    sections: [Biquad; MAX_SECTIONS],
    count: usize,
    scale: f64,
}

impl Resonator {
    /// The cascade of `sections` sections at `centre_hz` with the cascade's
    /// −3 dB width `width_hz` (approximately: exact in the analog prototype,
    /// whose edges the bilinear transform moves by a fraction of a percent
    /// for centres well below Nyquist), at `sample_rate_hz`, unscaled.
    ///
    /// For n identical sections |H|² = (1 + Q² u²)^−n with u = f/f0 − f0/f;
    /// the −3 dB points are at Q u = ±√(2^{1/n} − 1) and u spans width/f0
    /// between them, so Q = f0 √(2^{1/n} − 1) / width.
    fn design(centre_hz: f64, width_hz: f64, sections: usize, sample_rate_hz: f64) -> Self {
        let n = sections.clamp(1, MAX_SECTIONS);
        let q = centre_hz * ((2f64).powf(1.0 / n as f64) - 1.0).sqrt() / width_hz;
        let one = Biquad::band_pass(centre_hz, q, sample_rate_hz);
        Self {
            sections: [one; MAX_SECTIONS],
            count: n,
            scale: 1.0,
        }
    }

    /// The standard deviation of the unscaled cascade's output for unit
    /// white input, √(Σ h_k²), from its impulse response.
    fn noise_gain(&self) -> f64 {
        let mut probe = *self;
        probe.reset();
        probe.scale = 1.0;
        let mut sum = 0.0;
        let mut recent = 0.0;
        let mut x = 1.0;
        // The slowest decay allowed by the validation (width ≥ MIN_WIDTH_HZ)
        // needs a few million samples at most; the cap is a guard.
        for k in 0..50_000_000usize {
            let y = probe.process(x);
            x = 0.0;
            sum += y * y;
            recent += y * y;
            if k % 256 == 255 {
                if k > 1024 && recent <= 1e-17 * sum {
                    break;
                }
                recent = 0.0;
            }
        }
        sum.sqrt()
    }

    /// Filters one sample.
    pub fn process(&mut self, x: f64) -> f64 {
        let mut y = x;
        for s in self.sections.iter_mut().take(self.count) {
            y = s.process(y);
        }
        y * self.scale
    }

    /// Clears the state.
    pub fn reset(&mut self) {
        for s in &mut self.sections {
            s.reset();
        }
    }

    /// |H| of the cascade, scale included, at `freq_hz`.
    pub fn gain_at(&self, freq_hz: f64, sample_rate_hz: f64) -> f64 {
        self.sections[0]
            .gain_at(freq_hz, sample_rate_hz)
            .powi(self.count as i32)
            * self.scale.abs()
    }
}

/// Coloured noise on three axes: independent white noise per axis through a
/// [`Resonator`] each, scaled to a configured standard deviation per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ResonantNoise3 {
    axes: [Resonator; 3],
    gauss: Gaussian,
}

impl ResonantNoise3 {
    /// The noise of one vibration component at `sample_rate_hz`, drawing
    /// from `gauss`. `field` is the component's path in the profile, used in
    /// errors (e.g. `imu.gyro_vibration[0]`).
    pub fn new(
        config: &VibrationConfig,
        sample_rate_hz: f64,
        gauss: Gaussian,
        field: &str,
    ) -> Result<Self, SensorError> {
        config.validate(field, sample_rate_hz)?;
        let mut r = Resonator::design(
            config.centre_hz,
            config.width_hz,
            config.sections,
            sample_rate_hz,
        );
        let gain = r.noise_gain();
        if !(gain.is_finite() && gain > 0.0) {
            return Err(SensorError::invalid(
                format!("{field}.width_hz"),
                config.width_hz,
                "the resonator's noise gain is not finite and positive",
            ));
        }
        r.scale = config.std_rad_s / gain;
        Ok(Self {
            axes: [r; 3],
            gauss,
        })
    }

    /// One sample on each axis.
    pub fn sample(&mut self) -> Vector3<f64> {
        let w = self.gauss.draw3();
        Vector3::new(
            self.axes[0].process(w[0]),
            self.axes[1].process(w[1]),
            self.axes[2].process(w[2]),
        )
    }

    /// |H| of one axis's shaping filter at `freq_hz` (output per unit-variance
    /// white input sample).
    pub fn gain_at(&self, freq_hz: f64, sample_rate_hz: f64) -> f64 {
        self.axes[0].gain_at(freq_hz, sample_rate_hz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_pass_has_unit_gain_at_its_centre() {
        let b = Biquad::band_pass(37.0, 3.0, 760.0);
        assert!((b.gain_at(37.0, 760.0) - 1.0).abs() < 1e-12);
        assert!(b.gain_at(10.0, 760.0) < 0.2);
        assert!(b.gain_at(100.0, 760.0) < 0.2);
    }

    #[test]
    fn cascade_width_is_the_configured_one() {
        for n in 1..=MAX_SECTIONS {
            let r = Resonator::design(37.0, 8.0, n, 760.0);
            assert!((r.gain_at(37.0, 760.0) - 1.0).abs() < 1e-12);
            // Analog −3 dB edges f1 f2 = f0², f2 − f1 = width; the bilinear
            // transform moves them slightly (|H|² within 0.02 of ½ there).
            let f1 = -4.0 + (16.0f64 + 37.0 * 37.0).sqrt();
            let f2 = f1 + 8.0;
            for f in [f1, f2] {
                let g2 = r.gain_at(f, 760.0).powi(2);
                assert!((g2 - 0.5).abs() < 0.02, "n {n}, f {f}: |H|² = {g2}");
            }
        }
    }

    #[test]
    fn noise_gain_matches_the_analog_noise_bandwidth() {
        let r = Resonator::design(10.0, 2.0, 1, 760.0);
        let g = r.noise_gain();
        // The analog band-pass's noise bandwidth is (π/2) × width, so with
        // unit peak gain Σh² ≈ 2 (π/2) width / fs.
        let expected = (2.0 * PI / 2.0 * 2.0 / 760.0f64).sqrt();
        assert!((g / expected - 1.0).abs() < 0.01, "{g} vs {expected}");
    }

    #[test]
    fn gaussian_streams_are_reproducible_and_distinct() {
        let mut a = Gaussian::new(7, 1);
        let mut b = Gaussian::new(7, 1);
        let mut c = Gaussian::new(7, 2);
        let mut d = Gaussian::new(8, 1);
        let va: Vec<f64> = (0..16).map(|_| a.draw()).collect();
        let vb: Vec<f64> = (0..16).map(|_| b.draw()).collect();
        let vc: Vec<f64> = (0..16).map(|_| c.draw()).collect();
        let vd: Vec<f64> = (0..16).map(|_| d.draw()).collect();
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        assert_ne!(va, vd);
    }
}
