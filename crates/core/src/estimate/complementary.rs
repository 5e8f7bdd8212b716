//! The thesis's complementary filter (Eq. 5.1) for pitch and roll, and the
//! yaw angle from the integrated yaw rate.
//!
//! Each tilt angle i = x, y follows
//!
//! ψ_i\[k\] = γ·(ψ_i\[k−1\] + ψ̇_i\[k\]·T) + (1 − γ)·ψ_i,acc\[k\],   T = 1/f_s,
//!
//! with ψ̇ = E(ψ\[k−1\])·ω_gyro the angle rates from the body rates (exact
//! Euler kinematics, [`super::euler_rates_from_body_rates`]; ≈ (−ω_x, ω_y,
//! ω_z) near upright, which is what the thesis uses) and ψ_acc the
//! accelerometer's tilt ([`super::tilt_from_specific_force`]). The thesis
//! uses γ = 0.99 at f_s = 200 Hz ([`ComplementaryFilter::thesis`]).
//!
//! # Closed forms
//!
//! In the z domain (one axis, about upright):
//!
//! Ψ(z) = H_g(z)·Ψ̇(z) + H_a(z)·Ψ_acc(z),
//! H_g(z) = γT / (1 − γz⁻¹) = \[T/(1 − z⁻¹)\]·\[γ(1 − z⁻¹)/(1 − γz⁻¹)\]
//! (backward-Euler integrator × first-order high-pass),
//! H_a(z) = (1 − γ) / (1 − γz⁻¹) (first-order low-pass, unit DC gain),
//!
//! and H_g·(1 − z⁻¹)/T + H_a = 1: consistent signals pass unchanged. The
//! corner is at −f_s ln γ / 2π = 0.320 Hz for the thesis's values.
//!
//! A constant gyro bias b (on ψ̇) from a zero error gives the error
//! e\[k\] = γbT(1 − γᵏ)/(1 − γ), which settles at bγ/((1 − γ)f_s):
//! 0.495 s·b, i.e. 0.495° for b = 1°/s at γ = 0.99, 200 Hz
//! ([`ComplementaryFilter::bias_error_rad`]). Yaw has no accelerometer
//! correction: its error grows as b·t.
//!
//! The thesis calls ψ_i,gyro "the current value of the integrated angular
//! rate measured by the gyroscope". Read literally (a separate, pure gyro
//! integral) the filter would have no drift correction at all: its output
//! would be γ·(gyro integral) + (1 − γ)·ψ_acc, and a bias would grow as γbt
//! without bound (test `the_literal_reading_of_eq_5_1_drifts`). ψ_i,gyro
//! must be the filter's own previous output, as implemented here.

use super::{
    AttitudeEstimate, EstimatorError, euler_rates_from_body_rates, positive,
    tilt_from_specific_force,
};
use nalgebra::{Complex, Vector2, Vector3};
use std::f64::consts::PI;

/// The complementary filter of Eq. 5.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplementaryFilter {
    gamma: f64,
    dt_s: f64,
    psi_rad: Vector3<f64>,
    initialized: bool,
}

impl ComplementaryFilter {
    /// A filter with coefficient `gamma` ∈ (0, 1) and sample time `dt_s` > 0.
    /// The first step starts from the accelerometer's tilt and zero yaw
    /// (or call [`reset`](Self::reset)).
    pub fn new(gamma: f64, dt_s: f64) -> Result<Self, EstimatorError> {
        if !(gamma.is_finite() && gamma > 0.0 && gamma < 1.0) {
            return Err(EstimatorError::OutOfRange {
                name: "gamma",
                value: gamma,
                min: 0.0,
                max: 1.0,
            });
        }
        positive("dt_s", dt_s)?;
        Ok(Self {
            gamma,
            dt_s,
            psi_rad: Vector3::zeros(),
            initialized: false,
        })
    }

    /// The thesis's filter: γ = 0.99 at 200 Hz.
    pub fn thesis() -> Self {
        Self {
            gamma: 0.99,
            dt_s: 1.0 / 200.0,
            psi_rad: Vector3::zeros(),
            initialized: false,
        }
    }

    /// γ.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The sample time \[s\].
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Sets the estimate to `psi_rad` (ψx, ψy, ψz) \[rad\].
    pub fn reset(&mut self, psi_rad: &Vector3<f64>) {
        self.psi_rad = *psi_rad;
        self.initialized = true;
    }

    /// The current angles (ψx, ψy, ψz) \[rad\].
    pub fn psi_rad(&self) -> Vector3<f64> {
        self.psi_rad
    }

    /// One tick from the gyro's body rates `gyro_rad_s` and the
    /// accelerometer's specific force `accel_m_s2` (body frame).
    #[inline]
    pub fn step(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        accel_m_s2: &Vector3<f64>,
    ) -> AttitudeEstimate {
        let tilt = tilt_from_specific_force(accel_m_s2);
        self.step_tilt(gyro_rad_s, &tilt)
    }

    /// One tick as [`step`](Self::step), with the accelerometer compensated
    /// for the IMU's own acceleration: `imu_accel_body_m_s2` is the estimated
    /// acceleration of the IMU's point, in body axes \[m/s²\], subtracted from
    /// the specific force so that what is left is the gravity direction,
    /// f − Rᵀa = Rᵀ(0, 0, g). Zero gives [`step`](Self::step). Eq. 5.1 takes
    /// the specific force for gravity: a horizontal acceleration a then reads
    /// as a tilt of atan(a/g) (4.7° at 0.8 m/s²). O(1), no allocation.
    #[inline]
    pub fn step_compensated(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        accel_m_s2: &Vector3<f64>,
        imu_accel_body_m_s2: &Vector3<f64>,
    ) -> AttitudeEstimate {
        self.step(gyro_rad_s, &(accel_m_s2 - imu_accel_body_m_s2))
    }

    /// One tick from the body rates `gyro_rad_s` and an accelerometer tilt
    /// `tilt_acc_rad` = (ψx,acc, ψy,acc) \[rad\] (Eq. 5.1). O(1), no allocation.
    #[inline]
    pub fn step_tilt(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        tilt_acc_rad: &Vector2<f64>,
    ) -> AttitudeEstimate {
        if !self.initialized {
            self.psi_rad = Vector3::new(tilt_acc_rad[0], tilt_acc_rad[1], 0.0);
            self.initialized = true;
        }
        let rates = euler_rates_from_body_rates(&self.psi_rad, gyro_rad_s);
        let g = self.gamma;
        for i in 0..2 {
            self.psi_rad[i] =
                g * (self.psi_rad[i] + rates[i] * self.dt_s) + (1.0 - g) * tilt_acc_rad[i];
        }
        self.psi_rad[2] += rates[2] * self.dt_s;
        AttitudeEstimate {
            psi_rad: self.psi_rad,
            psi_dot_rad_s: rates,
        }
    }

    /// The tilt error after `k` ticks of a constant rate bias `bias_rad_s`
    /// from a zero error: γbT(1 − γᵏ)/(1 − γ) \[rad\]. `k = u32::MAX` is
    /// practically the steady state; see [`steady_bias_error_rad`](Self::steady_bias_error_rad).
    pub fn bias_error_rad(&self, bias_rad_s: f64, k: u32) -> f64 {
        let g = self.gamma;
        g * bias_rad_s * self.dt_s * (1.0 - g.powf(f64::from(k))) / (1.0 - g)
    }

    /// The steady tilt error of a constant rate bias: bγ/((1 − γ) f_s) \[rad\].
    pub fn steady_bias_error_rad(&self, bias_rad_s: f64) -> f64 {
        bias_rad_s * self.gamma * self.dt_s / (1.0 - self.gamma)
    }

    /// The corner frequency of the two complementary parts,
    /// −f_s ln γ / 2π \[Hz\] (where the pole γ = e^{−2π f_c T}).
    pub fn corner_hz(&self) -> f64 {
        -self.gamma.ln() / (2.0 * PI * self.dt_s)
    }

    fn z_inv(&self, f_hz: f64) -> Complex<f64> {
        Complex::from_polar(1.0, -2.0 * PI * f_hz * self.dt_s)
    }

    /// H_g(e^{jωT}) = γT / (1 − γz⁻¹), from the angle rate \[rad/s\] to the
    /// angle \[rad\], at `f_hz`.
    pub fn gyro_response(&self, f_hz: f64) -> Complex<f64> {
        let zi = self.z_inv(f_hz);
        Complex::new(self.gamma * self.dt_s, 0.0) / (Complex::new(1.0, 0.0) - zi * self.gamma)
    }

    /// H_a(e^{jωT}) = (1 − γ) / (1 − γz⁻¹), from the accelerometer's angle
    /// to the angle, at `f_hz`.
    pub fn accel_response(&self, f_hz: f64) -> Complex<f64> {
        let zi = self.z_inv(f_hz);
        Complex::new(1.0 - self.gamma, 0.0) / (Complex::new(1.0, 0.0) - zi * self.gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Least-squares fit y ≈ a cos(wk) + b sin(wk) over the given samples:
    /// the response to cos(wk) is H = a − jb.
    fn fit(ys: &[(f64, f64)], w: f64) -> Complex<f64> {
        let (mut cc, mut cs, mut ss, mut yc, mut ys_) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(k, y) in ys {
            let (s, c) = (w * k).sin_cos();
            cc += c * c;
            cs += c * s;
            ss += s * s;
            yc += y * c;
            ys_ += y * s;
        }
        let det = cc * ss - cs * cs;
        let a = (yc * ss - ys_ * cs) / det;
        let b = (ys_ * cc - yc * cs) / det;
        Complex::new(a, -b)
    }

    #[test]
    fn bias_error_follows_the_closed_form() {
        let b = 1.0_f64.to_radians();
        // Pitch: ψ̇x = −ω_x, so a bias −b on ω_x is a bias +b on ψ̇x; roll
        // and yaw take +b. One axis at a time: then E(ψ) is exact.
        for axis in 0..3 {
            let mut f = ComplementaryFilter::thesis();
            f.reset(&Vector3::zeros());
            let mut gyro = Vector3::zeros();
            gyro[axis] = if axis == 0 { -b } else { b };
            for k in 1..=3000_u32 {
                let e = f.step_tilt(&gyro, &Vector2::zeros());
                let want = if axis == 2 {
                    b * f.dt_s() * f64::from(k)
                } else {
                    f.bias_error_rad(b, k)
                };
                assert!(
                    (e.psi_rad[axis] - want).abs() < 1e-13,
                    "axis {axis}, k = {k}"
                );
                for other in (0..3).filter(|&o| o != axis) {
                    assert_eq!(e.psi_rad[other], 0.0);
                }
            }
            if axis < 2 {
                // 0.99^3000 ≈ 8e-14: settled.
                let steady = f.steady_bias_error_rad(b);
                assert!((f.psi_rad()[axis] - steady).abs() < 1e-14);
                assert!((steady.to_degrees() - 0.495).abs() < 1e-12);
            }
        }
        let f = ComplementaryFilter::thesis();
        assert!((f.corner_hz() - 0.31990).abs() < 1e-4);
    }

    #[test]
    fn transfer_functions_match_the_z_domain_closed_forms() {
        let fs = 200.0;
        for f_hz in [0.05, 0.32, 1.0, 5.0, 20.0, 70.0] {
            let w = 2.0 * PI * f_hz / fs;
            // From the gyro: ψ̇x = cos(wk), i.e. ω_x = −cos(wk).
            let mut cf = ComplementaryFilter::thesis();
            cf.reset(&Vector3::zeros());
            let mut gy = Vec::new();
            // From the accelerometer angle: ψx,acc = cos(wk).
            let mut ca = ComplementaryFilter::thesis();
            ca.reset(&Vector3::zeros());
            let mut ac = Vec::new();
            for k in 0..8000 {
                let u = (w * k as f64).cos();
                let e = cf.step_tilt(&Vector3::new(-u, 0.0, 0.0), &Vector2::zeros());
                let a = ca.step_tilt(&Vector3::zeros(), &Vector2::new(u, 0.0));
                // 0.99^4000 ≈ 4e-18: the transient is gone.
                if k >= 4000 {
                    gy.push((k as f64, e.psi_rad[0]));
                    ac.push((k as f64, a.psi_rad[0]));
                }
            }
            let hg = fit(&gy, w);
            let ha = fit(&ac, w);
            let (hg0, ha0) = (cf.gyro_response(f_hz), cf.accel_response(f_hz));
            assert!(
                (hg - hg0).norm() < 1e-9 * hg0.norm().max(1e-3),
                "{f_hz} Hz gyro"
            );
            assert!((ha - ha0).norm() < 1e-9, "{f_hz} Hz accel");
            // Integrator × high-pass and low-pass; they are complementary.
            let zi = Complex::from_polar(1.0, -w);
            let one = Complex::new(1.0, 0.0);
            let integ = Complex::new(1.0 / fs, 0.0) / (one - zi);
            let hp = (one - zi) * 0.99 / (one - zi * 0.99);
            assert!((hg0 - integ * hp).norm() < 1e-12 * hg0.norm());
            assert!((hg0 * (one - zi) * fs + ha0 - one).norm() < 1e-12);
        }
        // The low-pass is −3 dB at its corner (to first order in 1 − γ).
        let cf = ComplementaryFilter::thesis();
        assert!((cf.accel_response(cf.corner_hz()).norm() - 0.5_f64.sqrt()).abs() < 0.01);
    }

    #[test]
    fn the_literal_reading_of_eq_5_1_drifts() {
        // ψ_gyro as a separate pure integral of the rate: the error grows as
        // γ b t, against the settled 0.495 s·b of the feedback form.
        let (g, t, b) = (0.99, 0.005, 1.0_f64.to_radians());
        let mut cf = ComplementaryFilter::thesis();
        cf.reset(&Vector3::zeros());
        let mut integral = 0.0;
        let mut literal = 0.0;
        for _ in 0..12_000 {
            literal = g * (integral + b * t) + (1.0 - g) * 0.0;
            integral += b * t;
            cf.step_tilt(&Vector3::new(0.0, b, 0.0), &Vector2::zeros());
        }
        assert!((literal - g * b * 60.0).abs() < 1e-9, "60 s: {literal}");
        assert!((cf.psi_rad()[1] - cf.steady_bias_error_rad(b)).abs() < 1e-12);
        assert!(literal > 100.0 * cf.psi_rad()[1]);
    }

    #[test]
    fn consistent_signals_pass_unchanged() {
        // ψ̇ from a backward difference of ψ and ψ_acc = ψ: ψ is reproduced.
        let mut cf = ComplementaryFilter::thesis();
        cf.reset(&Vector3::zeros());
        let fs = 200.0;
        let psi = |k: f64| 0.1 * (2.0 * PI * 0.7 * k / fs).sin();
        for k in 1..2000 {
            let kf = k as f64;
            let rate = (psi(kf) - psi(kf - 1.0)) * fs;
            let e = cf.step_tilt(&Vector3::new(-rate, 0.0, 0.0), &Vector2::new(psi(kf), 0.0));
            assert!((e.psi_rad[0] - psi(kf)).abs() < 1e-12);
        }
    }

    #[test]
    fn first_step_starts_from_the_accelerometer() {
        let mut cf = ComplementaryFilter::thesis();
        let g = 9.81;
        let psi = Vector3::new(0.05, -0.03, 0.0);
        let f = super::super::world_from_body(&psi).transpose() * Vector3::new(0.0, 0.0, g);
        let e = cf.step(&Vector3::zeros(), &f);
        assert!((e.psi_rad - psi).norm() < 1e-12);
    }

    #[test]
    fn a_compensated_constant_acceleration_gives_the_true_tilt() {
        // A body held at a tilt while its IMU accelerates at 0.8 m/s² along
        // x and −0.5 m/s² along y (world): the specific force is
        // f = Rᵀ(a + g e_z) (as `bbr_plant::sensors::truth` makes it).
        let g = 9.81;
        let psi = Vector3::new(0.04, -0.03, 0.7);
        let r = super::super::world_from_body(&psi);
        let a_world = Vector3::new(0.8, -0.5, 0.0);
        let f = r.transpose() * (a_world + Vector3::new(0.0, 0.0, g));
        let a_body = r.transpose() * a_world;
        let mut plain = ComplementaryFilter::thesis();
        let mut comp = ComplementaryFilter::thesis();
        plain.reset(&psi);
        comp.reset(&psi);
        for _ in 0..3000 {
            plain.step(&Vector3::zeros(), &f);
            comp.step_compensated(&Vector3::zeros(), &f, &a_body);
        }
        let e = comp.psi_rad() - psi;
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-12, "{e}");
        // Without the correction the filter settles on the accelerometer's
        // apparent tilt, degrees off.
        let apparent = tilt_from_specific_force(&f);
        let ep = plain.psi_rad().fixed_rows::<2>(0) - apparent;
        assert!(ep.norm() < 1e-12);
        let off = (apparent - psi.fixed_rows::<2>(0)).norm().to_degrees();
        assert!(off > 5.0, "{off} deg");
        // A zero correction is the plain step.
        let mut a = ComplementaryFilter::thesis();
        let mut b = ComplementaryFilter::thesis();
        let gyro = Vector3::new(0.01, -0.02, 0.03);
        assert_eq!(
            a.step(&gyro, &f),
            b.step_compensated(&gyro, &f, &Vector3::zeros())
        );
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(ComplementaryFilter::new(1.0, 0.005).is_err());
        assert!(ComplementaryFilter::new(0.0, 0.005).is_err());
        assert!(ComplementaryFilter::new(0.99, 0.0).is_err());
        assert!(ComplementaryFilter::new(0.99, f64::NAN).is_err());
        assert!(ComplementaryFilter::new(0.99, 0.005).is_ok());
    }
}
