//! The IMU: a gyroscope sampled at its raw rate (760 Hz in the thesis's
//! oversampling, Sec. 5.1.2) and an accelerometer, read at the IMU's output
//! rate (200 Hz).
//!
//! Tick n (n = 1, 2, …) is at t_n = n / rate_hz and holds the raw gyro
//! samples k with t_{n−1} < k / raw_rate_hz ≤ t_n: at 760/200 Hz, 3 or 4 of
//! them (3, 4, 4, 4, 4, then again). Each raw sample is
//!
//! gyro = ω_body + b + w_k + v_k + Σ_j c_j,k
//!
//! with b the constant bias, w_k the bias random walk, v_k white noise and
//! c_j the coloured vibration components (white noise through resonant
//! band-passes at the raw rate, [`super::noise::ResonantNoise3`]), then
//! quantized to the gyro's resolution. With oversampling the sample carries
//! all raw samples of the tick (the estimator averages them); without, only
//! the latest. The accelerometer reads the specific force at the tick plus
//! its bias and white noise.
//!
//! The truth at a raw sample's time is interpolated linearly between the
//! truths at the start and the end of the tick ([`Imu::sample_between`]), or
//! held ([`Imu::sample`]).

use super::SensorError;
use super::noise::{Gaussian, RandomWalk3, ResonantNoise3, streams};
use super::profile::ImuConfig;
use super::truth::SensorTruth;
use nalgebra::Vector3;

/// The most raw gyro samples one [`ImuSample`] can hold (the oversampling
/// ratio is at most 16, so a tick holds at most 17 even when rounding moves
/// a boundary).
pub const MAX_RAW_PER_TICK: usize = 32;

/// One IMU reading, at a tick of the output rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// The tick's number n (1 for the first sample); its time is n / rate.
    pub tick: u64,
    /// The gyro reading: the latest raw sample of the tick \[rad/s\].
    pub gyro_rad_s: Vector3<f64>,
    /// The raw gyro samples of the tick, oldest first; only the first
    /// `raw_count` are set (see [`ImuSample::gyro_raw`]) \[rad/s\].
    pub gyro_raw_rad_s: [Vector3<f64>; MAX_RAW_PER_TICK],
    /// How many raw samples the tick holds: all of the tick's with
    /// oversampling, 1 without.
    pub raw_count: usize,
    /// The accelerometer reading at the tick \[m/s²\].
    pub accel_m_s2: Vector3<f64>,
}

impl ImuSample {
    /// The raw gyro samples of the tick, oldest first \[rad/s\].
    pub fn gyro_raw(&self) -> &[Vector3<f64>] {
        &self.gyro_raw_rad_s[..self.raw_count.min(MAX_RAW_PER_TICK)]
    }

    /// The mean of the raw gyro samples of the tick \[rad/s\] (the averaging
    /// of Sec. 5.1.2).
    pub fn gyro_mean(&self) -> Vector3<f64> {
        let raw = self.gyro_raw();
        if raw.is_empty() {
            return self.gyro_rad_s;
        }
        raw.iter().sum::<Vector3<f64>>() / raw.len() as f64
    }
}

fn quantize(v: Vector3<f64>, lsb: f64) -> Vector3<f64> {
    if lsb > 0.0 {
        v.map(|x| (x / lsb).round() * lsb)
    } else {
        v
    }
}

/// The simulated IMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Imu {
    rate_hz: f64,
    raw_rate_hz: f64,
    oversampling: bool,
    gyro_bias: Vector3<f64>,
    gyro_white_std: f64,
    gyro_lsb: f64,
    accel_bias: Vector3<f64>,
    accel_white_std: f64,
    accel_lsb: f64,
    gyro_white: Gaussian,
    gyro_walk: RandomWalk3,
    vibration: Vec<ResonantNoise3>,
    accel_white: Gaussian,
    /// The last tick produced (0 before the first).
    tick: u64,
    /// The next raw sample's index (k ≥ 1).
    next_raw: u64,
}

impl Imu {
    /// The IMU of `config`, its noise drawn from `seed`. Fails if the
    /// configuration breaks a rule (the error names the field).
    pub fn new(config: &ImuConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        let mut vibration = Vec::with_capacity(config.gyro_vibration.len());
        for (i, v) in config.gyro_vibration.iter().enumerate() {
            vibration.push(ResonantNoise3::new(
                v,
                config.raw_rate_hz,
                Gaussian::new(seed, streams::GYRO_VIBRATION + i as u64),
                &format!("imu.gyro_vibration[{i}]"),
            )?);
        }
        Ok(Self {
            rate_hz: config.rate_hz,
            raw_rate_hz: config.raw_rate_hz,
            oversampling: config.oversampling,
            gyro_bias: Vector3::from(config.gyro_bias_rad_s),
            gyro_white_std: config.gyro_white_rad_s_sqrt_hz * (config.raw_rate_hz / 2.0).sqrt(),
            gyro_lsb: config.gyro_lsb_rad_s,
            accel_bias: Vector3::from(config.accel_bias_m_s2),
            accel_white_std: config.accel_white_std_m_s2,
            accel_lsb: config.accel_lsb_m_s2,
            gyro_white: Gaussian::new(seed, streams::GYRO_WHITE),
            gyro_walk: RandomWalk3::new(
                config.gyro_bias_walk_rad_s2_sqrt_hz,
                config.raw_rate_hz,
                Gaussian::new(seed, streams::GYRO_WALK),
            ),
            vibration,
            accel_white: Gaussian::new(seed, streams::ACCEL_WHITE),
            tick: 0,
            next_raw: 1,
        })
    }

    /// The output rate \[Hz\].
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// The raw gyro rate \[Hz\].
    pub fn raw_rate_hz(&self) -> f64 {
        self.raw_rate_hz
    }

    /// The standard deviation of the gyro's white noise per raw sample
    /// \[rad/s\].
    pub fn gyro_white_std_rad_s(&self) -> f64 {
        self.gyro_white_std
    }

    /// The current gyro bias: the constant bias plus the random walk's value
    /// \[rad/s\].
    pub fn gyro_bias_rad_s(&self) -> Vector3<f64> {
        self.gyro_bias + self.gyro_walk.value()
    }

    /// The ticks produced so far.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// The next tick's reading with the truth held over the tick.
    pub fn sample(&mut self, truth: &SensorTruth) -> ImuSample {
        self.sample_between(truth, truth)
    }

    /// The next tick's reading, with the truth at the start of the tick
    /// (`start`, the previous tick's time) and at its end (`end`, this tick's
    /// time); each raw gyro sample sees the truth interpolated at its time.
    pub fn sample_between(&mut self, start: &SensorTruth, end: &SensorTruth) -> ImuSample {
        self.tick += 1;
        let n = self.tick as f64;
        let mut out = ImuSample {
            tick: self.tick,
            gyro_rad_s: Vector3::zeros(),
            gyro_raw_rad_s: [Vector3::zeros(); MAX_RAW_PER_TICK],
            raw_count: 0,
            accel_m_s2: Vector3::zeros(),
        };
        let mut count = 0usize;
        // Raw sample k belongs to this tick while k / raw ≤ n / rate, i.e.
        // k · rate ≤ n · raw (exact for integer rates below 2^53).
        while (self.next_raw as f64) * self.rate_hz <= n * self.raw_rate_hz {
            let frac = ((self.next_raw as f64) * self.rate_hz / self.raw_rate_hz - (n - 1.0))
                .clamp(0.0, 1.0);
            let truth = start.gyro_rad_s + (end.gyro_rad_s - start.gyro_rad_s) * frac;
            let value = self.raw_gyro(&truth);
            out.gyro_rad_s = value;
            if self.oversampling {
                out.gyro_raw_rad_s[count.min(MAX_RAW_PER_TICK - 1)] = value;
                count += 1;
            }
            self.next_raw += 1;
        }
        if !self.oversampling {
            out.gyro_raw_rad_s[0] = out.gyro_rad_s;
            count = 1;
        }
        out.raw_count = count.min(MAX_RAW_PER_TICK);
        let accel = end.specific_force_m_s2
            + self.accel_bias
            + self.accel_white.draw3() * self.accel_white_std;
        out.accel_m_s2 = quantize(accel, self.accel_lsb);
        out
    }

    /// One raw gyro sample for the body rate `truth` \[rad/s\].
    fn raw_gyro(&mut self, truth: &Vector3<f64>) -> Vector3<f64> {
        let walk = self.gyro_walk.step();
        let white = self.gyro_white.draw3() * self.gyro_white_std;
        let mut value = truth + self.gyro_bias + walk + white;
        for v in &mut self.vibration {
            value += v.sample();
        }
        quantize(value, self.gyro_lsb)
    }
}
