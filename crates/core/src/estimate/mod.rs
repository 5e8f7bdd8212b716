//! State estimation for the 200 Hz loop: the body's attitude from the IMU,
//! the ball's position and velocity from the wheel encoders.
//!
//! - [`complementary`]: the thesis's complementary filter (Eq. 5.1) for
//!   pitch and roll, yaw from the integrated rate.
//! - [`attitude_ekf`]: an extended Kalman filter with gyro-bias states (the
//!   thesis's Sec. 7.2 recommendation), the accelerometer's tilt as the
//!   measurement, de-weighted or rejected when |f| is not g.
//! - [`odometry`]: the ball's position from the wheel angles (Sec. 4.5,
//!   Eq. 4.37-4.42, corrected: see the module docs).
//! - [`ball_kf`]: a Kalman filter per horizontal axis fusing the odometry
//!   with the linear model ẍ = c·ψ + d·τ and the commanded torques.
//! - [`slip`]: a wheel's slip on the ball, from its encoder and the
//!   odometry's ball spin.
//!
//! # Conventions (those of the plant model)
//!
//! Body angles ψ = (ψx, ψy, ψz) \[rad\]: ψx pitch (+ψx tilts the body towards
//! +y), ψy roll (+ψy tilts it towards +x), ψz yaw;
//! world_from_body R = Rz(ψz)·Ry(ψy)·Rx(−ψx). The body's angular velocity is
//! ω_world = −ψ̇x·a_x + ψ̇y·a_y + ψ̇z·e_z with a_x = Rz Ry e_x, a_y = Rz e_y, so
//! the gyro measures ([`body_rates_from_euler_rates`])
//!
//! ω_b = (−ψ̇x − sin ψy ψ̇z, cos ψx ψ̇y − sin ψx cos ψy ψ̇z, sin ψx ψ̇y + cos ψx cos ψy ψ̇z),
//!
//! ≈ (−ψ̇x, ψ̇y, ψ̇z) near upright. At rest the accelerometer measures the
//! specific force f_b = Rᵀ·(0, 0, g) = g·(−sin ψy, −sin ψx cos ψy, cos ψx cos ψy),
//! so ([`tilt_from_specific_force`]) ψx = atan2(−f_y, f_z) and
//! ψy = atan2(−f_x, √(f_y² + f_z²)). Note the sign: a positive pitch gives a
//! *negative* f_y (the world's "up" leans towards −y in a body leaning
//! towards +y).
//!
//! Every `step`/`predict`/`update` is allocation-free and constant-time
//! (fixed-size nalgebra types; test `tests/estimation.rs`).

pub mod attitude_ekf;
pub mod ball_kf;
pub mod complementary;
pub mod odometry;
pub mod slip;

pub use attitude_ekf::{AttitudeEkf, AttitudeEkfSettings, AttitudeEkfSettingsBuilder};
pub use ball_kf::{BallAxisModel, BallEstimate, BallKf, BallKfSettings, BallKfSettingsBuilder};
pub use complementary::ComplementaryFilter;
pub use odometry::{Odometry, OdometryEstimate, OdometryGeometry};
pub use slip::{SlipCause, SlipDetector, SlipSettings, WheelSlip};

use nalgebra::{Matrix3, Vector2, Vector3};

/// Standard gravity \[m/s²\].
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Why an estimator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// A parameter that must be finite and positive is not.
    #[error("{name} must be finite and > 0, got {value}")]
    NotPositive {
        /// The parameter (with its unit).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be finite and ≥ 0 is not.
    #[error("{name} must be finite and >= 0, got {value}")]
    Negative {
        /// The parameter (with its unit).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter is outside its open interval.
    #[error("{name} = {value} is not inside ({min}, {max})")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Lower bound (exclusive).
        min: f64,
        /// Upper bound (exclusive).
        max: f64,
    },
    /// A parameter is not a finite number.
    #[error("{name} must be finite, got {value}")]
    NotFinite {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The wheel geometry's matrix cannot be inverted.
    #[error("the wheel geometry is singular: {0}")]
    SingularGeometry(&'static str),
}

pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, EstimatorError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EstimatorError::NotPositive { name, value })
    }
}

pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, EstimatorError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(EstimatorError::Negative { name, value })
    }
}

pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, EstimatorError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(EstimatorError::NotFinite { name, value })
    }
}

/// An attitude estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimate {
    /// (ψx, ψy, ψz) \[rad\].
    pub psi_rad: Vector3<f64>,
    /// (ψ̇x, ψ̇y, ψ̇z) \[rad/s\] (for the EKF: with the estimated bias removed).
    pub psi_dot_rad_s: Vector3<f64>,
}

/// The tilt (ψx, ψy) \[rad\] of a still body from its accelerometer's
/// specific force `f_body_m_s2`: ψx = atan2(−f_y, f_z),
/// ψy = atan2(−f_x, √(f_y² + f_z²)). Exact for any magnitude of f (only its
/// direction counts); valid for |ψx| < 90° (f_z > 0).
pub fn tilt_from_specific_force(f_body_m_s2: &Vector3<f64>) -> Vector2<f64> {
    let (fx, fy, fz) = (f_body_m_s2[0], f_body_m_s2[1], f_body_m_s2[2]);
    Vector2::new((-fy).atan2(fz), (-fx).atan2(fy.hypot(fz)))
}

/// The matrix E(ψ) with ψ̇ = E(ψ)·ω_b (body rates to angle rates, singular
/// at ψy = ±90°):
///
/// ψ̇x = −ω_x + tan ψy (sin ψx ω_y − cos ψx ω_z),
/// ψ̇y = cos ψx ω_y + sin ψx ω_z,
/// ψ̇z = (−sin ψx ω_y + cos ψx ω_z) / cos ψy.
pub fn euler_rate_matrix(psi_rad: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = psi_rad[0].sin_cos();
    let (sy, cy) = psi_rad[1].sin_cos();
    let ty = sy / cy;
    Matrix3::new(-1.0, ty * sx, -ty * cx, 0.0, cx, sx, 0.0, -sx / cy, cx / cy)
}

/// ψ̇ = E(ψ)·ω_b: the angle rates \[rad/s\] from the body rates `omega_b_rad_s`.
pub fn euler_rates_from_body_rates(
    psi_rad: &Vector3<f64>,
    omega_b_rad_s: &Vector3<f64>,
) -> Vector3<f64> {
    euler_rate_matrix(psi_rad) * omega_b_rad_s
}

/// ω_b \[rad/s\] from the angle rates `psi_dot_rad_s` at attitude `psi_rad` (the
/// inverse of [`euler_rates_from_body_rates`]).
pub fn body_rates_from_euler_rates(
    psi_rad: &Vector3<f64>,
    psi_dot_rad_s: &Vector3<f64>,
) -> Vector3<f64> {
    let (sx, cx) = psi_rad[0].sin_cos();
    let (sy, cy) = psi_rad[1].sin_cos();
    let (dx, dy, dz) = (psi_dot_rad_s[0], psi_dot_rad_s[1], psi_dot_rad_s[2]);
    Vector3::new(
        -dx - sy * dz,
        cx * dy - sx * cy * dz,
        sx * dy + cx * cy * dz,
    )
}

/// world_from_body R = Rz(ψz)·Ry(ψy)·Rx(−ψx).
pub fn world_from_body(psi_rad: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = psi_rad[0].sin_cos();
    let (sy, cy) = psi_rad[1].sin_cos();
    let (sz, cz) = psi_rad[2].sin_cos();
    let rz = Matrix3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
    // Rx(−ψx).
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
    rz * ry * rx
}

/// A small seeded PRNG for the tests (splitmix64 + Box-Muller).
#[cfg(test)]
pub(crate) mod test_rng {
    /// splitmix64 with a cached Box-Muller normal.
    pub struct Rng {
        state: u64,
        spare: Option<f64>,
    }

    impl Rng {
        pub fn new(seed: u64) -> Self {
            Self {
                state: seed,
                spare: None,
            }
        }

        pub fn next_u64(&mut self) -> u64 {
            self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in (0, 1).
        pub fn uniform(&mut self) -> f64 {
            ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }

        /// Standard normal.
        pub fn normal(&mut self) -> f64 {
            if let Some(s) = self.spare.take() {
                return s;
            }
            let (u1, u2) = (self.uniform(), self.uniform());
            let r = (-2.0 * u1.ln()).sqrt();
            let t = 2.0 * std::f64::consts::PI * u2;
            self.spare = Some(r * t.sin());
            r * t.cos()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn world_from_body_matches_the_stated_rotations() {
        let psi = Vector3::new(0.3, -0.2, 1.1);
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), psi[2])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), psi[1])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), -psi[0]);
        assert!((world_from_body(&psi) - r.matrix()).norm() < 1e-14);
        // +ψx tilts the body's z axis towards +y, +ψy towards +x.
        let ez = world_from_body(&Vector3::new(0.1, 0.0, 0.0)) * Vector3::z();
        assert!(ez[1] > 0.09);
        let ez = world_from_body(&Vector3::new(0.0, 0.1, 0.0)) * Vector3::z();
        assert!(ez[0] > 0.09);
    }

    #[test]
    fn accelerometer_tilt_signs_follow_from_r() {
        let g = STANDARD_GRAVITY_M_S2;
        for &(px, py, pz) in &[
            (0.2, 0.0, 0.0),
            (0.0, 0.2, 0.0),
            (-0.4, 0.3, 2.0),
            (0.7, -0.6, -1.0),
            (1.2, 1.0, 0.3),
        ] {
            let psi = Vector3::new(px, py, pz);
            let f = world_from_body(&psi).transpose() * Vector3::new(0.0, 0.0, g);
            let t = tilt_from_specific_force(&f);
            assert!((t[0] - px).abs() < 1e-12 && (t[1] - py).abs() < 1e-12);
            // The closed form.
            let want = g * Vector3::new(-py.sin(), -px.sin() * py.cos(), px.cos() * py.cos());
            assert!((f - want).norm() < 1e-12);
        }
        // Small positive pitch: f_y ≈ −g ψx (not +g ψx).
        let f = world_from_body(&Vector3::new(0.01, 0.0, 0.0)).transpose() * Vector3::z() * g;
        assert!((f[1] + g * 0.01).abs() < 1e-5);
    }

    #[test]
    fn body_rates_follow_from_the_rotation_derivative() {
        // ω_b^ = Rᵀ Ṙ, by central differences of R along a motion.
        let psi = Vector3::new(0.25, -0.4, 0.8);
        let dpsi = Vector3::new(0.7, -1.3, 2.1);
        let h = 1e-6;
        let rp = world_from_body(&(psi + dpsi * h));
        let rm = world_from_body(&(psi - dpsi * h));
        let rdot = (rp - rm) / (2.0 * h);
        let w = world_from_body(&psi).transpose() * rdot;
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        let got = body_rates_from_euler_rates(&psi, &dpsi);
        assert!((omega - got).norm() < 1e-8, "{omega} vs {got}");
        // ω_world = −ψ̇x a_x + ψ̇y a_y + ψ̇z e_z.
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), psi[2]);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), psi[1]);
        let ax = rz * ry * Vector3::x();
        let ay = rz * Vector3::y();
        let ww = -dpsi[0] * ax + dpsi[1] * ay + dpsi[2] * Vector3::z();
        assert!((world_from_body(&psi) * got - ww).norm() < 1e-12);
        // E(ψ) inverts it.
        let back = euler_rates_from_body_rates(&psi, &got);
        assert!((back - dpsi).norm() < 1e-12);
        // Near upright ω_b ≈ (−ψ̇x, ψ̇y, ψ̇z).
        let w0 = body_rates_from_euler_rates(&Vector3::zeros(), &dpsi);
        assert!((w0 - Vector3::new(-dpsi[0], dpsi[1], dpsi[2])).norm() < 1e-15);
    }

    #[test]
    fn rng_is_standard_normal() {
        let mut r = test_rng::Rng::new(1);
        let n = 100_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            s += x;
            s2 += x * x;
        }
        let m = s / n as f64;
        assert!(m.abs() < 0.02);
        assert!((s2 / n as f64 - m * m - 1.0).abs() < 0.02);
    }
}
