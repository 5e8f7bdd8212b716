//! A Kalman filter for the ball's position and velocity, per horizontal
//! axis, fusing the odometry ([`super::odometry`]) with the linear model and
//! the commanded torques.
//!
//! # Model (per axis)
//!
//! The linearised plant gives the ball's acceleration from the tilt and the
//! decoupled torque: ẍ_S = c_x·ψy + d_x·τy and ÿ_S = c_y·ψx + d_y·τx (the
//! coefficients are constructor inputs: bbr-core knows no plant; for the
//! physical model at upright c_x = c_y = −6.31 m/s²/rad, see
//! `bbr model linearize`). State (p, v); with the input held over a tick
//! (zero-order hold) the discrete model is exact:
//!
//! p⁺ = p + T v + T²/2·a,  v⁺ = v + T a,  a = c ψ + d τ.
//!
//! Process noise: the model's error as white acceleration of density q
//! \[m/s²/√Hz\] (Q = q²\[\[T³/3, T²/2\], \[T²/2, T\]\]) plus the inputs' errors,
//! held over the tick (σ_a² = c² σ_ψ² + d² σ_τ², Q += σ_a²\[\[T⁴/4, T³/2\],
//! \[T³/2, T²\]\]). Measurement: the odometry's position, variance σ_p².
//!
//! A third state per axis, the offset b of the tilt estimate (an
//! accelerometer bias or a mounting error: the attitude filters take "level"
//! from the accelerometer, so they cannot see it), enters as a = c (ψ − b) + d τ
//! and walks slowly (density `tilt_offset_walk_rad_sqrt_s`). It is observable
//! through the ball: a tilt the estimate does not show makes the ball
//! accelerate. The loop subtracts it from the attitude estimate.
//!
//! In the loop: at tick k, [`BallKf::step`] predicts over the last tick with
//! the tilt and torque that were held during it, then updates with the
//! odometry's position at k (or only predicts when there is none).
//! Fixed-size, no allocation, constant time.

use super::{EstimatorError, finite, non_negative, positive};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// One axis's linear model: a = c·ψ + d·τ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallAxisModel {
    /// c: ball acceleration per tilt \[m/s² per rad\].
    pub accel_per_tilt_m_s2_rad: f64,
    /// d: ball acceleration per decoupled torque \[m/s² per N m\].
    pub accel_per_torque_m_s2_nm: f64,
}

/// The ball filter's model and tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallKfSettings {
    /// Sample time \[s\].
    pub dt_s: f64,
    /// ẍ_S = c·ψy + d·τy.
    pub x_axis: BallAxisModel,
    /// ÿ_S = c·ψx + d·τx.
    pub y_axis: BallAxisModel,
    /// Model error as white acceleration, density q \[m/s²/√Hz\].
    pub accel_noise_density_m_s2_sqrt_hz: f64,
    /// σ of the tilt estimate fed in \[rad\].
    pub tilt_std_rad: f64,
    /// σ of the torque actually applied about the command \[N m\].
    pub torque_std_nm: f64,
    /// σ of the odometry's position \[m\].
    pub position_std_m: f64,
    /// Initial position σ \[m\].
    pub initial_position_std_m: f64,
    /// Initial velocity σ \[m/s\].
    pub initial_velocity_std_m_s: f64,
    /// Random-walk density of the tilt estimate's offset \[rad/√s\] (0: the
    /// offset is a constant to be found).
    pub tilt_offset_walk_rad_sqrt_s: f64,
    /// Initial σ of the tilt estimate's offset \[rad\] (0: no offset state).
    pub initial_tilt_offset_std_rad: f64,
}

impl BallKfSettings {
    /// A builder with the two axes' models and default tuning (see
    /// [`BallKfSettingsBuilder`]).
    pub fn builder(x_axis: BallAxisModel, y_axis: BallAxisModel) -> BallKfSettingsBuilder {
        BallKfSettingsBuilder {
            s: BallKfSettings {
                dt_s: 1.0 / 200.0,
                x_axis,
                y_axis,
                accel_noise_density_m_s2_sqrt_hz: 0.3,
                tilt_std_rad: 0.2_f64.to_radians(),
                torque_std_nm: 0.05,
                position_std_m: 1e-3,
                initial_position_std_m: 0.01,
                initial_velocity_std_m_s: 0.1,
                tilt_offset_walk_rad_sqrt_s: 1e-4,
                initial_tilt_offset_std_rad: 1f64.to_radians(),
            },
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), EstimatorError> {
        positive("dt_s", self.dt_s)?;
        for (name, v) in [
            (
                "x_axis.accel_per_tilt_m_s2_rad",
                self.x_axis.accel_per_tilt_m_s2_rad,
            ),
            (
                "x_axis.accel_per_torque_m_s2_nm",
                self.x_axis.accel_per_torque_m_s2_nm,
            ),
            (
                "y_axis.accel_per_tilt_m_s2_rad",
                self.y_axis.accel_per_tilt_m_s2_rad,
            ),
            (
                "y_axis.accel_per_torque_m_s2_nm",
                self.y_axis.accel_per_torque_m_s2_nm,
            ),
        ] {
            finite(name, v)?;
        }
        positive(
            "accel_noise_density_m_s2_sqrt_hz",
            self.accel_noise_density_m_s2_sqrt_hz,
        )?;
        non_negative("tilt_std_rad", self.tilt_std_rad)?;
        non_negative("torque_std_nm", self.torque_std_nm)?;
        positive("position_std_m", self.position_std_m)?;
        positive("initial_position_std_m", self.initial_position_std_m)?;
        positive("initial_velocity_std_m_s", self.initial_velocity_std_m_s)?;
        non_negative(
            "tilt_offset_walk_rad_sqrt_s",
            self.tilt_offset_walk_rad_sqrt_s,
        )?;
        non_negative(
            "initial_tilt_offset_std_rad",
            self.initial_tilt_offset_std_rad,
        )?;
        Ok(())
    }
}

/// Builds [`BallKfSettings`]. Defaults: 200 Hz, q = 0.3 m/s²/√Hz, tilt σ
/// 0.2°, torque σ 0.05 N m, odometry σ 1 mm, initial σ 1 cm and 0.1 m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallKfSettingsBuilder {
    s: BallKfSettings,
}

impl BallKfSettingsBuilder {
    /// Sample time \[s\].
    pub fn dt_s(mut self, v: f64) -> Self {
        self.s.dt_s = v;
        self
    }
    /// Model error density \[m/s²/√Hz\].
    pub fn accel_noise_density_m_s2_sqrt_hz(mut self, v: f64) -> Self {
        self.s.accel_noise_density_m_s2_sqrt_hz = v;
        self
    }
    /// Tilt σ \[rad\].
    pub fn tilt_std_rad(mut self, v: f64) -> Self {
        self.s.tilt_std_rad = v;
        self
    }
    /// Torque σ \[N m\].
    pub fn torque_std_nm(mut self, v: f64) -> Self {
        self.s.torque_std_nm = v;
        self
    }
    /// Odometry position σ \[m\].
    pub fn position_std_m(mut self, v: f64) -> Self {
        self.s.position_std_m = v;
        self
    }
    /// Initial position σ \[m\].
    pub fn initial_position_std_m(mut self, v: f64) -> Self {
        self.s.initial_position_std_m = v;
        self
    }
    /// Initial velocity σ \[m/s\].
    pub fn tilt_offset_walk_rad_sqrt_s(mut self, v: f64) -> Self {
        self.s.tilt_offset_walk_rad_sqrt_s = v;
        self
    }

    /// Initial σ of the tilt estimate's offset \[rad\] (0 disables the offset state).
    pub fn initial_tilt_offset_std_rad(mut self, v: f64) -> Self {
        self.s.initial_tilt_offset_std_rad = v;
        self
    }

    /// Initial velocity σ \[m/s\].
    pub fn initial_velocity_std_m_s(mut self, v: f64) -> Self {
        self.s.initial_velocity_std_m_s = v;
        self
    }
    /// The validated settings.
    pub fn build(self) -> Result<BallKfSettings, EstimatorError> {
        self.s.validate()?;
        Ok(self.s)
    }
}

/// One axis: state (p, v, b), b the offset of the tilt estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisKf {
    model: BallAxisModel,
    x: Vector3<f64>,
    p: Matrix3<f64>,
    phi: Matrix3<f64>,
    gamma: Vector3<f64>,
    q: Matrix3<f64>,
    r: f64,
}

impl AxisKf {
    fn new(s: &BallKfSettings, model: BallAxisModel) -> Self {
        let t = s.dt_s;
        let c = model.accel_per_tilt_m_s2_rad;
        let q2 = s.accel_noise_density_m_s2_sqrt_hz.powi(2);
        let sa2 = (c * s.tilt_std_rad).powi(2)
            + (model.accel_per_torque_m_s2_nm * s.torque_std_nm).powi(2);
        let gamma = Vector3::new(t * t / 2.0, t, 0.0);
        let mut q = Matrix3::zeros();
        q.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&(Matrix2::new(t.powi(3) / 3.0, t * t / 2.0, t * t / 2.0, t) * q2));
        q += gamma * gamma.transpose() * sa2;
        q[(2, 2)] = s.tilt_offset_walk_rad_sqrt_s.powi(2) * t;
        // a = c (ψ − b) + d τ: the offset enters like a tilt, with the opposite sign.
        let phi = Matrix3::new(1.0, t, -c * t * t / 2.0, 0.0, 1.0, -c * t, 0.0, 0.0, 1.0);
        Self {
            model,
            x: Vector3::zeros(),
            p: Matrix3::from_diagonal(&Vector3::new(
                s.initial_position_std_m.powi(2),
                s.initial_velocity_std_m_s.powi(2),
                s.initial_tilt_offset_std_rad.powi(2),
            )),
            phi,
            gamma,
            q,
            r: s.position_std_m.powi(2),
        }
    }

    #[inline]
    fn predict(&mut self, tilt_rad: f64, tau_nm: f64) {
        let a = self.model.accel_per_tilt_m_s2_rad * tilt_rad
            + self.model.accel_per_torque_m_s2_nm * tau_nm;
        self.x = self.phi * self.x + self.gamma * a;
        let p = self.phi * self.p * self.phi.transpose() + self.q;
        self.p = (p + p.transpose()) * 0.5;
    }

    #[inline]
    fn update(&mut self, z: f64) {
        let s = self.p[(0, 0)] + self.r;
        if s.is_nan() || s <= 0.0 || !z.is_finite() {
            return;
        }
        let k: Vector3<f64> = self.p.column(0) / s;
        self.x += k * (z - self.x[0]);
        let mut ikh = Matrix3::<f64>::identity();
        for i in 0..3 {
            ikh[(i, 0)] -= k[i];
        }
        let p: Matrix3<f64> = ikh * self.p * ikh.transpose() + k * k.transpose() * self.r;
        self.p = (p + p.transpose()) * 0.5;
    }
}

/// The ball filter's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallEstimate {
    /// (x_S, y_S) \[m\].
    pub position_m: Vector2<f64>,
    /// (ẋ_S, ẏ_S) \[m/s\].
    pub velocity_m_s: Vector2<f64>,
    /// σ of the position estimates \[m\].
    pub position_std_m: Vector2<f64>,
    /// σ of the velocity estimates \[m/s\].
    pub velocity_std_m_s: Vector2<f64>,
    /// The offsets of the tilt estimate (ψx, ψy) found through the ball
    /// \[rad\]: subtract them from the attitude estimate.
    pub tilt_offset_rad: Vector2<f64>,
}

/// The ball's position/velocity Kalman filter (two independent axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallKf {
    s: BallKfSettings,
    x: AxisKf,
    y: AxisKf,
}

impl BallKf {
    /// A filter at the origin, at rest, with the given settings.
    pub fn new(settings: BallKfSettings) -> Result<Self, EstimatorError> {
        settings.validate()?;
        Ok(Self {
            s: settings,
            x: AxisKf::new(&settings, settings.x_axis),
            y: AxisKf::new(&settings, settings.y_axis),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &BallKfSettings {
        &self.s
    }

    /// Sets the state (initial covariance).
    pub fn reset(&mut self, position_m: &Vector2<f64>, velocity_m_s: &Vector2<f64>) {
        self.x = AxisKf::new(&self.s, self.s.x_axis);
        self.y = AxisKf::new(&self.s, self.s.y_axis);
        self.x.x = Vector3::new(position_m[0], velocity_m_s[0], 0.0);
        self.y.x = Vector3::new(position_m[1], velocity_m_s[1], 0.0);
    }

    /// The prediction over one tick with the attitude `psi_rad` (ψx, ψy, ψz)
    /// and the decoupled torques `tau_nm` (τx, τy, τz) held during it.
    #[inline]
    pub fn predict(&mut self, psi_rad: &Vector3<f64>, tau_nm: &Vector3<f64>) {
        self.x.predict(psi_rad[1], tau_nm[1]);
        self.y.predict(psi_rad[0], tau_nm[0]);
    }

    /// The update with the odometry's position `position_m` \[m\].
    #[inline]
    pub fn update(&mut self, position_m: &Vector2<f64>) {
        self.x.update(position_m[0]);
        self.y.update(position_m[1]);
    }

    /// One tick: [`predict`](Self::predict), then [`update`](Self::update) if
    /// a position is given. O(1), no allocation.
    #[inline]
    pub fn step(
        &mut self,
        psi_rad: &Vector3<f64>,
        tau_nm: &Vector3<f64>,
        position_m: Option<&Vector2<f64>>,
    ) -> BallEstimate {
        self.predict(psi_rad, tau_nm);
        if let Some(p) = position_m {
            self.update(p);
        }
        self.estimate()
    }

    /// The current estimate.
    pub fn estimate(&self) -> BallEstimate {
        BallEstimate {
            position_m: Vector2::new(self.x.x[0], self.y.x[0]),
            velocity_m_s: Vector2::new(self.x.x[1], self.y.x[1]),
            position_std_m: Vector2::new(self.x.p[(0, 0)].sqrt(), self.y.p[(0, 0)].sqrt()),
            velocity_std_m_s: Vector2::new(self.x.p[(1, 1)].sqrt(), self.y.p[(1, 1)].sqrt()),
            // The x axis runs on ψy, the y axis on ψx.
            tilt_offset_rad: Vector2::new(self.y.x[2], self.x.x[2]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> (BallAxisModel, BallAxisModel) {
        (
            BallAxisModel {
                accel_per_tilt_m_s2_rad: -6.31,
                accel_per_torque_m_s2_nm: -2.39,
            },
            BallAxisModel {
                accel_per_tilt_m_s2_rad: -6.31,
                accel_per_torque_m_s2_nm: 2.39,
            },
        )
    }

    #[test]
    fn prediction_is_the_exact_zoh_model() {
        let (mx, my) = model();
        let s = BallKfSettings::builder(mx, my).build().unwrap();
        let mut kf = BallKf::new(s).unwrap();
        kf.reset(&Vector2::new(0.1, -0.2), &Vector2::new(0.3, 0.0));
        let psi = Vector3::new(0.02, -0.01, 0.0);
        let tau = Vector3::new(0.1, 0.2, 0.0);
        let ax = mx.accel_per_tilt_m_s2_rad * psi[1] + mx.accel_per_torque_m_s2_nm * tau[1];
        let ay = my.accel_per_tilt_m_s2_rad * psi[0] + my.accel_per_torque_m_s2_nm * tau[0];
        let n = 100;
        for _ in 0..n {
            kf.predict(&psi, &tau);
        }
        let t = n as f64 * s.dt_s;
        let e = kf.estimate();
        assert!((e.position_m[0] - (0.1 + 0.3 * t + ax * t * t / 2.0)).abs() < 1e-12);
        assert!((e.position_m[1] - (-0.2 + ay * t * t / 2.0)).abs() < 1e-12);
        assert!((e.velocity_m_s[0] - (0.3 + ax * t)).abs() < 1e-12);
        assert!(e.position_std_m[0] > s.initial_position_std_m);
    }

    #[test]
    fn steady_state_position_variance_is_below_the_measurement_variance() {
        let (mx, my) = model();
        let s = BallKfSettings::builder(mx, my).build().unwrap();
        let mut kf = BallKf::new(s).unwrap();
        for _ in 0..2000 {
            kf.step(
                &Vector3::zeros(),
                &Vector3::zeros(),
                Some(&Vector2::zeros()),
            );
        }
        let e = kf.estimate();
        assert!(e.position_std_m[0] < s.position_std_m);
        assert!(e.velocity_std_m_s[0] < 0.05, "{}", e.velocity_std_m_s[0]);
        assert!(e.position_m.norm() < 1e-12 && e.velocity_m_s.norm() < 1e-12);
    }

    #[test]
    fn bad_tuning_is_refused() {
        let (mx, my) = model();
        let b = || BallKfSettings::builder(mx, my);
        assert!(b().dt_s(0.0).build().is_err());
        assert!(b().position_std_m(0.0).build().is_err());
        assert!(b().accel_noise_density_m_s2_sqrt_hz(-1.0).build().is_err());
        assert!(b().tilt_std_rad(-1.0).build().is_err());
        assert!(b().initial_velocity_std_m_s(f64::INFINITY).build().is_err());
        let bad = BallAxisModel {
            accel_per_tilt_m_s2_rad: f64::NAN,
            accel_per_torque_m_s2_nm: 0.0,
        };
        assert!(BallKfSettings::builder(bad, my).build().is_err());
        assert!(b().tilt_std_rad(0.0).torque_std_nm(0.0).build().is_ok());
    }
}
