//! The motors' drivers at the plant's rate: a transport delay of the torque
//! command, the current loop as a first-order lag of a configured bandwidth,
//! and optional torque ripple and cogging.
//!
//! Per plant step of length dt, [`Drive::step`] takes the command held over
//! the step, delays it by D = round(delay / dt) steps (a ring buffer of
//! D + 1 entries allocated at construction), lets the torque follow it with
//! the lag e^{−2π f_bw dt} (exact for a command held over the step; the mean
//! over the step is returned, as the plant holds its input over a step) and
//! modulates it with the wheel angle φ:
//!
//! τ_out = τ_lag (1 + r sin(n_r φ)) + c sin(n_c φ),
//!
//! r the ripple fraction with n_r periods per wheel turn and c the cogging
//! torque at the wheel with n_c periods per wheel turn.
//!
//! [`crate::sensors::motor::Motors`] models the driver at the control loop's
//! rate (lag and delay in loop samples); use one or the other for the lag
//! and the delay: with `[plant.motor]` on, set the sensor profile's
//! `current_lag_s` and `delay_samples` to zero.
//!
//! # `realistic` values
//! * bandwidth 300 Hz: a hobby brushed/brushless driver's current loop
//!   (datasheets of hobby drivers quote 0.5-2 kHz loop rates; a few hundred
//!   Hz of closed-loop bandwidth is typical), an assumption within that;
//! * delay 1 ms: a serial or CAN link to the drivers, an assumption;
//! * ripple 2% at 6 periods per motor turn (165.42 per wheel turn through the
//!   gear ratio 27.57 of `config/robot.toml`): a three-phase motor's
//!   commutation ripple, an assumption;
//! * cogging 0.02 N m at the wheel at 12 periods per motor turn (330.84 per
//!   wheel turn): about 1% of the 1.74 N m nominal torque, an assumption.

use super::check_range;
use crate::error::ConfigError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// `[plant.motor]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSettings {
    /// Whether the drive dynamics act (off: the torque command reaches the
    /// wheels at once and unchanged).
    #[serde(default)]
    pub enabled: bool,
    /// Current-loop bandwidth \[Hz\] (1..=1e5); the lag's time constant is
    /// 1/(2π f).
    #[serde(default = "default_bandwidth")]
    pub bandwidth_hz: f64,
    /// Transport delay of the torque command \[ms\] (0..=100).
    #[serde(default)]
    pub delay_ms: f64,
    /// Torque ripple as a fraction of the torque (0..=0.5).
    #[serde(default)]
    pub ripple_fraction: f64,
    /// Ripple periods per wheel turn (0..=1e4).
    #[serde(default)]
    pub ripple_periods_per_wheel_rev: f64,
    /// Cogging torque amplitude at the wheel \[N m\] (0..=5).
    #[serde(default)]
    pub cogging_nm: f64,
    /// Cogging periods per wheel turn (0..=1e4).
    #[serde(default)]
    pub cogging_periods_per_wheel_rev: f64,
    /// Torque reaching each wheel per torque commanded (each in
    /// \[0.5, 1.5\]): the motors' torque constants against the value the
    /// controller believes. It acts whether or not `enabled` is set (the
    /// simulated robot scales its motors' torque; 1 = as believed).
    #[serde(default = "unit_scale")]
    pub torque_scale: [f64; 3],
}

fn unit_scale() -> [f64; 3] {
    [1.0; 3]
}

fn default_bandwidth() -> f64 {
    300.0
}

impl Default for DriveSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            bandwidth_hz: default_bandwidth(),
            delay_ms: 0.0,
            ripple_fraction: 0.0,
            ripple_periods_per_wheel_rev: 0.0,
            cogging_nm: 0.0,
            cogging_periods_per_wheel_rev: 0.0,
            torque_scale: unit_scale(),
        }
    }
}

impl DriveSettings {
    /// A hobby driver (see the module's doc).
    pub fn realistic() -> Self {
        Self {
            enabled: true,
            bandwidth_hz: 300.0,
            delay_ms: 1.0,
            ripple_fraction: 0.02,
            ripple_periods_per_wheel_rev: 6.0 * 27.57,
            cogging_nm: 0.02,
            cogging_periods_per_wheel_rev: 12.0 * 27.57,
            torque_scale: unit_scale(),
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("motor.bandwidth_hz", self.bandwidth_hz, 1.0, 1e5)?;
        check_range("motor.delay_ms", self.delay_ms, 0.0, 100.0)?;
        check_range("motor.ripple_fraction", self.ripple_fraction, 0.0, 0.5)?;
        check_range(
            "motor.ripple_periods_per_wheel_rev",
            self.ripple_periods_per_wheel_rev,
            0.0,
            1e4,
        )?;
        check_range("motor.cogging_nm", self.cogging_nm, 0.0, 5.0)?;
        for (k, v) in self.torque_scale.iter().enumerate() {
            check_range(&format!("motor.torque_scale[{k}]"), *v, 0.5, 1.5)?;
        }
        check_range(
            "motor.cogging_periods_per_wheel_rev",
            self.cogging_periods_per_wheel_rev,
            0.0,
            1e4,
        )
    }
}

/// The three drivers' state.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    settings: DriveSettings,
    /// e^{−2π f dt}.
    decay: f64,
    /// (1 − decay)/(2π f dt) … the weight of (start − target) in the step's mean.
    mean_weight: f64,
    ring: Vec<Vector3<f64>>,
    head: usize,
    torque: Vector3<f64>,
}

impl Drive {
    /// The drivers for plant steps of `dt_s`. Fails if the settings are out
    /// of range or `dt_s` is not positive.
    pub fn new(settings: &DriveSettings, dt_s: f64) -> Result<Self, ConfigError> {
        settings.validate()?;
        check_range("motor.dt_s", dt_s, 1e-7, 1.0)?;
        let x = TAU * settings.bandwidth_hz * dt_s;
        let decay = (-x).exp();
        let delay_steps = (settings.delay_ms * 1e-3 / dt_s).round() as usize;
        Ok(Self {
            settings: *settings,
            decay,
            mean_weight: (1.0 - decay) / x,
            ring: vec![Vector3::zeros(); delay_steps + 1],
            head: 0,
            torque: Vector3::zeros(),
        })
    }

    /// The transport delay in plant steps.
    pub fn delay_steps(&self) -> usize {
        self.ring.len() - 1
    }

    /// The wheel torques to apply over one plant step \[N m\] for the
    /// command `command_nm` and the wheel angles `wheel_angle_rad` at the
    /// step's start. Unchanged when off.
    pub fn step(
        &mut self,
        command_nm: &Vector3<f64>,
        wheel_angle_rad: &Vector3<f64>,
    ) -> Vector3<f64> {
        if !self.settings.enabled {
            return *command_nm;
        }
        let len = self.ring.len();
        self.ring[self.head] = *command_nm;
        let delayed = self.ring[(self.head + 1) % len];
        self.head = (self.head + 1) % len;
        let start = self.torque;
        let mean = delayed + (start - delayed) * self.mean_weight;
        self.torque = delayed + (start - delayed) * self.decay;
        let s = &self.settings;
        let mut out = mean;
        for i in 0..3 {
            let phi = wheel_angle_rad[i];
            out[i] = mean[i]
                * (1.0 + s.ripple_fraction * (s.ripple_periods_per_wheel_rev * phi).sin())
                + s.cogging_nm * (s.cogging_periods_per_wheel_rev * phi).sin();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_and_lag_have_their_configured_sizes() {
        let settings = DriveSettings {
            enabled: true,
            bandwidth_hz: 50.0,
            delay_ms: 3.0,
            ..DriveSettings::default()
        };
        let mut d = Drive::new(&settings, 1e-3).expect("valid");
        assert_eq!(d.delay_steps(), 3);
        let step = Vector3::new(1.0, -2.0, 0.5);
        let zero = Vector3::zeros();
        let mut out = Vec::new();
        for _ in 0..200 {
            out.push(d.step(&step, &zero));
        }
        // Nothing for the three steps of the delay, then the lag's rise.
        for o in &out[..3] {
            assert_eq!(*o, Vector3::zeros());
        }
        assert!(out[3][0] > 0.0);
        // After one time constant (1/(2π 50 Hz) = 3.18 ms) past the delay, 63%.
        let tau_steps = 1.0 / (TAU * 50.0) / 1e-3;
        let k = 3 + tau_steps.round() as usize;
        assert!((d.torque[0] - 1.0).abs() < 1e-6);
        assert!((out[k][0] - 0.63).abs() < 0.08, "{}", out[k][0]);
        // Off: the command unchanged.
        let mut off = Drive::new(&DriveSettings::default(), 1e-3).expect("valid");
        assert_eq!(off.step(&step, &zero), step);
    }

    #[test]
    fn ripple_and_cogging_follow_the_wheel_angle() {
        let settings = DriveSettings {
            enabled: true,
            bandwidth_hz: 1e5,
            ripple_fraction: 0.1,
            ripple_periods_per_wheel_rev: 4.0,
            cogging_nm: 0.05,
            cogging_periods_per_wheel_rev: 8.0,
            ..DriveSettings::default()
        };
        let mut d = Drive::new(&settings, 1e-3).expect("valid");
        let angle = TAU / 16.0; // sin(4 φ) = 1, sin(8 φ) = 0
        let mut last = Vector3::zeros();
        for _ in 0..10 {
            last = d.step(
                &Vector3::new(1.0, 1.0, 1.0),
                &Vector3::new(angle, 0.0, -angle),
            );
        }
        assert!((last[0] - 1.1).abs() < 1e-9, "{last}");
        assert!((last[1] - 1.0).abs() < 1e-9);
        assert!((last[2] - 0.9).abs() < 1e-9);
    }
}
