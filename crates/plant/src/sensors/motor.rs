//! The three motors with their current-controlled drivers (Sec. 5: "the three
//! input torques … are converted to currents and the control of the motors
//! consists of a current controller").
//!
//! Once per loop sample k (period Ts = 1/loop_rate), [`Motors::step`] takes
//! the torque command u_k issued at t_k and
//!
//! 1. limits it to ±max_torque (the driver's current limit, 3.75 N m at the
//!    wheel in the thesis, Eq. 4.6) and turns it into a current set-point
//!    i_set = u / k_t, k_t the torque constant at the wheel;
//! 2. delays the set-point by N whole samples (a fixed ring buffer);
//! 3. lets the current follow it with the first-order lag of time constant T,
//!    discretized exactly for a set-point held over the sample:
//!    i(t_k + t) = s + (i_k − s) e^{−t/T}, so i_{k+1} = a i_k + (1 − a) s with
//!    a = e^{−Ts/T} (a = 0 when T = 0).
//!
//! It returns the mean wheel torque over [t_k, t_{k+1}) (what a plant that
//! holds its input over the sample must be given to receive the same
//! impulse), the current at t_{k+1} and its measurement.

use super::SensorError;
use super::noise::{Gaussian, streams};
use super::profile::MotorConfig;
use nalgebra::Vector3;

/// The longest transport delay \[loop samples\].
pub const MAX_DELAY_SAMPLES: usize = 16;

/// What the motors do over one loop sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorOutput {
    /// The wheel torques averaged over the sample \[N m\]: hand these to the
    /// plant for the sample.
    pub torque_nm: Vector3<f64>,
    /// The wheel torques at the end of the sample, k_t · i_{k+1} \[N m\].
    pub torque_end_nm: Vector3<f64>,
    /// The motor currents at the end of the sample \[A\].
    pub current_a: Vector3<f64>,
    /// The currents as the drivers measure them (with noise) \[A\].
    pub current_measured_a: Vector3<f64>,
}

/// The three motors.
#[derive(Debug, Clone, PartialEq)]
pub struct Motors {
    k_t: f64,
    max_torque: f64,
    /// e^{−Ts/T}.
    decay: f64,
    /// (T/Ts)(1 − e^{−Ts/T}): the weight of i_k − s in the sample's mean.
    mean_weight: f64,
    delay: usize,
    /// Limited torque set-points \[N m\], written at `head`; the delayed one
    /// is `delay` behind.
    ring: [Vector3<f64>; MAX_DELAY_SAMPLES + 1],
    head: usize,
    /// The wheel torques now, k_t · i \[N m\].
    torque: Vector3<f64>,
    noise_std: f64,
    noise: Gaussian,
}

impl Motors {
    /// The motors of `config`, their current measurement noise drawn from
    /// `seed`. Fails if the configuration breaks a rule.
    pub fn new(config: &MotorConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        let ts = 1.0 / config.loop_rate_hz;
        let (decay, mean_weight) = if config.current_lag_s > 0.0 {
            let a = (-ts / config.current_lag_s).exp();
            (a, config.current_lag_s / ts * (1.0 - a))
        } else {
            (0.0, 0.0)
        };
        Ok(Self {
            k_t: config.wheel_torque_constant_nm_a,
            max_torque: config.max_torque_nm,
            decay,
            mean_weight,
            delay: config.delay_samples,
            ring: [Vector3::zeros(); MAX_DELAY_SAMPLES + 1],
            head: 0,
            torque: Vector3::zeros(),
            noise_std: config.current_noise_std_a,
            noise: Gaussian::new(seed, streams::MOTOR_CURRENT),
        })
    }

    /// The current limit \[A\].
    pub fn current_limit_a(&self) -> f64 {
        self.max_torque / self.k_t
    }

    /// The torque limit at the wheel \[N m\].
    pub fn max_torque_nm(&self) -> f64 {
        self.max_torque
    }

    /// The motor currents now \[A\].
    pub fn current_a(&self) -> Vector3<f64> {
        self.torque / self.k_t
    }

    /// Back to rest: no current, the delay line cleared.
    pub fn reset(&mut self) {
        self.ring = [Vector3::zeros(); MAX_DELAY_SAMPLES + 1];
        self.head = 0;
        self.torque = Vector3::zeros();
    }

    /// One loop sample with the wheel torque commands `command_nm` \[N m\]
    /// (a NaN command gives no current; ±∞ is limited like any other).
    pub fn step(&mut self, command_nm: &Vector3<f64>) -> MotorOutput {
        // The lag is linear, so it runs on the torque k_t · i directly: the
        // limit then holds exactly, without a round trip through the current.
        let limit = self.max_torque;
        let set = command_nm.map(|u| {
            if u.is_nan() {
                0.0
            } else {
                u.clamp(-limit, limit)
            }
        });
        let len = self.ring.len();
        self.ring[self.head] = set;
        let delayed = self.ring[(self.head + len - self.delay) % len];
        self.head = (self.head + 1) % len;
        let start = self.torque;
        let mean = delayed + (start - delayed) * self.mean_weight;
        let end = delayed + (start - delayed) * self.decay;
        self.torque = end;
        let current = end / self.k_t;
        MotorOutput {
            torque_nm: mean,
            torque_end_nm: end,
            current_a: current,
            current_measured_a: current + self.noise.draw3() * self.noise_std,
        }
    }
}
