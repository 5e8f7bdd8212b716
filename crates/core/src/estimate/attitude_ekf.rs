//! An extended Kalman filter for the body's attitude with gyro-bias states:
//! the "more advanced filter, for example a Kalman filter" that the thesis
//! recommends (Sec. 7.2) in place of the complementary filter of Eq. 5.1.
//!
//! # Model
//!
//! State x = (ψx, ψy, ψz, b_x, b_y, b_z): the plant's angles \[rad\] and the
//! gyro's bias \[rad/s\] in body axes. The gyro is the input:
//! ω_gyro = ω_b + b + n_g, n_g white with density N_g \[rad/s/√Hz\]; the bias
//! walks, ḃ = n_b with density K_b \[rad/s/√s\]. So
//!
//! ψ̇ = E(ψ)·(ω_gyro − b − n_g)   (E: [`super::euler_rate_matrix`], exact Euler kinematics),
//!
//! propagated by an Euler step per tick, with Φ = I + F·T,
//! F = \[\[∂(Eω)/∂ψ, −E\], \[0, 0\]\] and the process noise of the
//! continuous-time model to third order in T,
//! Q = Q_c T + (F Q_c + Q_c Fᵀ) T²/2 + F Q_c Fᵀ T³/3 with
//! Q_c = diag(N_g² E Eᵀ, K_b² I) (this gives the exact N_g² T + K_b² T³/3,
//! −K_b² T²/2, K_b² T blocks of a random-walk bias at upright).
//!
//! The measurement is the accelerometer's tilt (ψx, ψy) from the specific
//! force ([`super::tilt_from_specific_force`]), with variance (σ_a/g)² per
//! axis (σ_a the accelerometer's noise per sample \[m/s²\]). While the body
//! accelerates the accelerometer does not point along gravity, so the
//! variance is multiplied by 1 + (Δ/Δ_tol)², Δ = ||f| − g|, and the update is
//! skipped when Δ exceeds `accel_reject_m_s2` (or, optionally, when the
//! innovation's χ² exceeds a gate). The covariance update is Joseph's form.
//!
//! The magnitude test does not see every acceleration: a horizontal
//! acceleration a changes |f| only by ≈ a²/2g but tilts f by atan(a/g). A
//! caller that knows the IMU's linear acceleration (ball acceleration plus
//! the lever arm's l·ψ̈ and l·ψ̇² terms) passes it (in body axes) to
//! [`AttitudeEkf::step_compensated`], which subtracts it from the specific
//! force before the update.
//!
//! The accelerometer does not observe the yaw, nor the bias component about
//! the vertical (along Rᵀe_z in body axes, ≈ b_z near upright): it turns only
//! the yaw. While the tilt changes that component is seen weakly through
//! E(ψ); held still, not at all (test `still_and_level_with_a_bias_converges_to_it`).
//! Their variances grow as the model says. The update
//! and prediction use fixed-size matrices: no allocation, constant time.

use super::{
    AttitudeEstimate, EstimatorError, STANDARD_GRAVITY_M_S2, euler_rate_matrix, non_negative,
    positive, tilt_from_specific_force,
};
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

type Vector6 = SVector<f64, 6>;
type Matrix6 = SMatrix<f64, 6, 6>;

/// The EKF's tuning: the sensors' noise figures and the gating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEkfSettings {
    /// Sample time \[s\].
    pub dt_s: f64,
    /// Gravity \[m/s²\].
    pub gravity_m_s2: f64,
    /// Gyro white-noise density N_g \[rad/s/√Hz\] (datasheet "rate noise
    /// spectral density"; ×√f_s is the per-sample σ).
    pub gyro_noise_density_rad_s_sqrt_hz: f64,
    /// Gyro bias random walk K_b \[rad/s/√s = rad/s²/√Hz\].
    pub gyro_bias_walk_rad_s2_sqrt_hz: f64,
    /// Accelerometer noise per sample, each axis \[m/s²\] (density ×
    /// √bandwidth, plus the vibration seen at rest).
    pub accel_noise_m_s2: f64,
    /// Δ_tol: the tilt variance is multiplied by 1 + (Δ/Δ_tol)² where
    /// Δ = ||f| − g| \[m/s²\].
    pub accel_tolerance_m_s2: f64,
    /// The accelerometer update is skipped when Δ exceeds this \[m/s²\].
    pub accel_reject_m_s2: f64,
    /// Optional χ² gate (2 degrees of freedom) on the innovation: the update
    /// is skipped above it (e.g. 13.8 for 99.9 %).
    pub innovation_gate_chi2: Option<f64>,
    /// Initial tilt standard deviation \[rad\].
    pub initial_tilt_std_rad: f64,
    /// Initial yaw standard deviation \[rad\].
    pub initial_yaw_std_rad: f64,
    /// Initial gyro-bias standard deviation \[rad/s\].
    pub initial_bias_std_rad_s: f64,
}

impl AttitudeEkfSettings {
    /// A builder starting from the defaults (see
    /// [`AttitudeEkfSettingsBuilder`]).
    pub fn builder() -> AttitudeEkfSettingsBuilder {
        AttitudeEkfSettingsBuilder::default()
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), EstimatorError> {
        positive("dt_s", self.dt_s)?;
        positive("gravity_m_s2", self.gravity_m_s2)?;
        positive(
            "gyro_noise_density_rad_s_sqrt_hz",
            self.gyro_noise_density_rad_s_sqrt_hz,
        )?;
        positive(
            "gyro_bias_walk_rad_s2_sqrt_hz",
            self.gyro_bias_walk_rad_s2_sqrt_hz,
        )?;
        positive("accel_noise_m_s2", self.accel_noise_m_s2)?;
        positive("accel_tolerance_m_s2", self.accel_tolerance_m_s2)?;
        positive("accel_reject_m_s2", self.accel_reject_m_s2)?;
        if let Some(g) = self.innovation_gate_chi2 {
            positive("innovation_gate_chi2", g)?;
        }
        positive("initial_tilt_std_rad", self.initial_tilt_std_rad)?;
        non_negative("initial_yaw_std_rad", self.initial_yaw_std_rad)?;
        positive("initial_bias_std_rad_s", self.initial_bias_std_rad_s)?;
        Ok(())
    }
}

/// Builds [`AttitudeEkfSettings`]. The defaults are a consumer MEMS IMU of
/// the MPU-6000 class at 200 Hz: N_g = 0.005 °/s/√Hz, K_b = 2e-4 rad/s/√s,
/// σ_a = 0.05 m/s² per sample, Δ_tol = 0.3 m/s², rejection at 2 m/s², no χ²
/// gate, initial σ: tilt 0.1 rad, yaw 0, bias 0.02 rad/s. Replace them with
/// the datasheet's and the measured figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEkfSettingsBuilder {
    s: AttitudeEkfSettings,
}

impl Default for AttitudeEkfSettingsBuilder {
    fn default() -> Self {
        Self {
            s: AttitudeEkfSettings {
                dt_s: 1.0 / 200.0,
                gravity_m_s2: STANDARD_GRAVITY_M_S2,
                gyro_noise_density_rad_s_sqrt_hz: 0.005_f64.to_radians(),
                gyro_bias_walk_rad_s2_sqrt_hz: 2e-4,
                accel_noise_m_s2: 0.05,
                accel_tolerance_m_s2: 0.3,
                accel_reject_m_s2: 2.0,
                innovation_gate_chi2: None,
                initial_tilt_std_rad: 0.1,
                initial_yaw_std_rad: 0.0,
                initial_bias_std_rad_s: 0.02,
            },
        }
    }
}

impl AttitudeEkfSettingsBuilder {
    /// Sample time \[s\].
    pub fn dt_s(mut self, v: f64) -> Self {
        self.s.dt_s = v;
        self
    }
    /// Gravity \[m/s²\].
    pub fn gravity_m_s2(mut self, v: f64) -> Self {
        self.s.gravity_m_s2 = v;
        self
    }
    /// Gyro white-noise density \[rad/s/√Hz\].
    pub fn gyro_noise_density_rad_s_sqrt_hz(mut self, v: f64) -> Self {
        self.s.gyro_noise_density_rad_s_sqrt_hz = v;
        self
    }
    /// Gyro bias random walk \[rad/s/√s\].
    pub fn gyro_bias_walk_rad_s2_sqrt_hz(mut self, v: f64) -> Self {
        self.s.gyro_bias_walk_rad_s2_sqrt_hz = v;
        self
    }
    /// Accelerometer noise per sample \[m/s²\].
    pub fn accel_noise_m_s2(mut self, v: f64) -> Self {
        self.s.accel_noise_m_s2 = v;
        self
    }
    /// The |f| − g scale of the variance inflation \[m/s²\].
    pub fn accel_tolerance_m_s2(mut self, v: f64) -> Self {
        self.s.accel_tolerance_m_s2 = v;
        self
    }
    /// The ||f| − g| above which the update is skipped \[m/s²\].
    pub fn accel_reject_m_s2(mut self, v: f64) -> Self {
        self.s.accel_reject_m_s2 = v;
        self
    }
    /// The innovation χ² gate (None: off).
    pub fn innovation_gate_chi2(mut self, v: Option<f64>) -> Self {
        self.s.innovation_gate_chi2 = v;
        self
    }
    /// Initial tilt σ \[rad\].
    pub fn initial_tilt_std_rad(mut self, v: f64) -> Self {
        self.s.initial_tilt_std_rad = v;
        self
    }
    /// Initial yaw σ \[rad\].
    pub fn initial_yaw_std_rad(mut self, v: f64) -> Self {
        self.s.initial_yaw_std_rad = v;
        self
    }
    /// Initial bias σ \[rad/s\].
    pub fn initial_bias_std_rad_s(mut self, v: f64) -> Self {
        self.s.initial_bias_std_rad_s = v;
        self
    }
    /// The validated settings.
    pub fn build(self) -> Result<AttitudeEkfSettings, EstimatorError> {
        self.s.validate()?;
        Ok(self.s)
    }
}

/// What the last accelerometer update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AccelUpdate {
    /// Used, with the variance multiplied by this factor (≥ 1).
    Used {
        /// 1 + (Δ/Δ_tol)².
        variance_factor: f64,
    },
    /// Skipped: ||f| − g| was above the rejection threshold (or f was not
    /// finite).
    RejectedMagnitude,
    /// Skipped by the χ² gate.
    RejectedInnovation,
}

/// The attitude EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEkf {
    s: AttitudeEkfSettings,
    x: Vector6,
    p: Matrix6,
    /// (σ_a / g)².
    r0: f64,
    initialized: bool,
    last_update: AccelUpdate,
    last_rates: Vector3<f64>,
}

impl AttitudeEkf {
    /// A filter with the given settings (validated again). The first
    /// [`step`](Self::step) takes the tilt from the accelerometer and zero
    /// bias and yaw; or call [`reset`](Self::reset).
    pub fn new(settings: AttitudeEkfSettings) -> Result<Self, EstimatorError> {
        settings.validate()?;
        let mut f = Self {
            s: settings,
            x: Vector6::zeros(),
            p: Matrix6::zeros(),
            r0: (settings.accel_noise_m_s2 / settings.gravity_m_s2).powi(2),
            initialized: false,
            last_update: AccelUpdate::Used {
                variance_factor: 1.0,
            },
            last_rates: Vector3::zeros(),
        };
        f.reset_covariance();
        Ok(f)
    }

    fn reset_covariance(&mut self) {
        let s = &self.s;
        let t2 = s.initial_tilt_std_rad.powi(2);
        let b2 = s.initial_bias_std_rad_s.powi(2);
        self.p = Matrix6::from_diagonal(&Vector6::from([
            t2,
            t2,
            s.initial_yaw_std_rad.powi(2),
            b2,
            b2,
            b2,
        ]));
    }

    /// The settings.
    pub fn settings(&self) -> &AttitudeEkfSettings {
        &self.s
    }

    /// Sets the state to attitude `psi_rad` and bias `bias_rad_s` with the
    /// initial covariance.
    pub fn reset(&mut self, psi_rad: &Vector3<f64>, bias_rad_s: &Vector3<f64>) {
        self.x.fixed_rows_mut::<3>(0).copy_from(psi_rad);
        self.x.fixed_rows_mut::<3>(3).copy_from(bias_rad_s);
        self.reset_covariance();
        self.initialized = true;
    }

    /// The angles (ψx, ψy, ψz) \[rad\].
    pub fn psi_rad(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(0).into_owned()
    }

    /// The estimated gyro bias \[rad/s\] (body axes).
    pub fn bias_rad_s(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(3).into_owned()
    }

    /// The state covariance (order ψx, ψy, ψz, b_x, b_y, b_z).
    pub fn covariance(&self) -> &Matrix6 {
        &self.p
    }

    /// What the last accelerometer update did.
    pub fn last_accel_update(&self) -> AccelUpdate {
        self.last_update
    }

    /// One tick: predict with the gyro's body rates `gyro_rad_s`, then
    /// update with the accelerometer's specific force `accel_m_s2` (body
    /// axes). Returns the angles and the bias-corrected angle rates.
    #[inline]
    pub fn step(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        accel_m_s2: &Vector3<f64>,
    ) -> AttitudeEstimate {
        if !self.initialized {
            let tilt = tilt_from_specific_force(accel_m_s2);
            if tilt.iter().all(|v| v.is_finite()) {
                self.x[0] = tilt[0];
                self.x[1] = tilt[1];
            }
            self.initialized = true;
        }
        self.predict(gyro_rad_s);
        self.update_accel(accel_m_s2);
        AttitudeEstimate {
            psi_rad: self.psi_rad(),
            psi_dot_rad_s: euler_rate_matrix(&self.psi_rad()) * (gyro_rad_s - self.bias_rad_s()),
        }
    }

    /// One tick as [`step`](Self::step), with the accelerometer compensated
    /// for the IMU's own acceleration: `imu_accel_body_m_s2` is the estimated
    /// acceleration of the IMU's point, in body axes \[m/s²\], subtracted from
    /// the specific force before the update (and before the magnitude test),
    /// so that what is left is the gravity direction f − Rᵀa = Rᵀ(0, 0, g).
    /// Zero gives [`step`](Self::step). O(1), no allocation.
    #[inline]
    pub fn step_compensated(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        accel_m_s2: &Vector3<f64>,
        imu_accel_body_m_s2: &Vector3<f64>,
    ) -> AttitudeEstimate {
        self.step(gyro_rad_s, &(accel_m_s2 - imu_accel_body_m_s2))
    }

    /// The angle rates of the last prediction \[rad/s\].
    pub fn last_rates_rad_s(&self) -> Vector3<f64> {
        self.last_rates
    }

    /// The prediction over one tick with the body rates `gyro_rad_s`.
    #[inline]
    pub fn predict(&mut self, gyro_rad_s: &Vector3<f64>) {
        let t = self.s.dt_s;
        let psi = self.psi_rad();
        let w = gyro_rad_s - self.bias_rad_s();
        let e = euler_rate_matrix(&psi);
        let rates = e * w;
        let j = rate_jacobian(&psi, &w);
        let mut f = Matrix6::zeros();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&j);
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-e));
        let ng2 = self.s.gyro_noise_density_rad_s_sqrt_hz.powi(2);
        let kb2 = self.s.gyro_bias_walk_rad_s2_sqrt_hz.powi(2);
        let mut qc = Matrix6::zeros();
        qc.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(e * e.transpose() * ng2));
        qc.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * kb2));
        let fq = f * qc;
        let q =
            qc * t + (fq + fq.transpose()) * (t * t / 2.0) + fq * f.transpose() * (t * t * t / 3.0);
        let phi = Matrix6::identity() + f * t;
        for i in 0..3 {
            self.x[i] += rates[i] * t;
        }
        let p = phi * self.p * phi.transpose() + q;
        self.p = (p + p.transpose()) * 0.5;
        self.last_rates = rates;
    }

    /// The accelerometer update with specific force `accel_m_s2`.
    #[inline]
    pub fn update_accel(&mut self, accel_m_s2: &Vector3<f64>) -> AccelUpdate {
        let norm = accel_m_s2.norm();
        let dev = (norm - self.s.gravity_m_s2).abs();
        if !norm.is_finite() || norm == 0.0 || dev > self.s.accel_reject_m_s2 {
            self.last_update = AccelUpdate::RejectedMagnitude;
            return self.last_update;
        }
        let factor = 1.0 + (dev / self.s.accel_tolerance_m_s2).powi(2);
        let z = tilt_from_specific_force(accel_m_s2);
        let innov = z - Vector2::new(self.x[0], self.x[1]);
        let r = Matrix2::identity() * (self.r0 * factor);
        let pht = self.p.fixed_view::<6, 2>(0, 0).into_owned();
        let sm = self.p.fixed_view::<2, 2>(0, 0).into_owned() + r;
        let Some(s_inv) = sm.try_inverse() else {
            self.last_update = AccelUpdate::RejectedInnovation;
            return self.last_update;
        };
        if let Some(gate) = self.s.innovation_gate_chi2
            && (innov.transpose() * s_inv * innov)[0] > gate
        {
            self.last_update = AccelUpdate::RejectedInnovation;
            return self.last_update;
        }
        let mut k = pht * s_inv;
        // The accelerometer cannot see the heading: tilt innovations must not
        // move the yaw or its gyro bias (a Schmidt update of those states).
        // Through the tilt-dependent Euler rates they would otherwise pick
        // up cross-covariance during turns and drift; the Joseph form below
        // keeps P consistent for this gain.
        k.row_mut(2).fill(0.0);
        k.row_mut(5).fill(0.0);
        self.x += k * innov;
        // Joseph form: (I − K H) P (I − K H)ᵀ + K R Kᵀ, H = [I₂ 0].
        let mut ikh = Matrix6::identity();
        {
            let mut left = ikh.fixed_view_mut::<6, 2>(0, 0);
            left -= &k;
        }
        let p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        self.p = (p + p.transpose()) * 0.5;
        self.last_update = AccelUpdate::Used {
            variance_factor: factor,
        };
        self.last_update
    }
}

/// ∂(E(ψ)ω)/∂ψ.
fn rate_jacobian(psi: &Vector3<f64>, w: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = psi[0].sin_cos();
    let (sy, cy) = psi[1].sin_cos();
    let ty = sy / cy;
    let p = -sx * w[1] + cx * w[2];
    let q = cx * w[1] + sx * w[2];
    Matrix3::new(
        ty * q,
        -p / (cy * cy),
        0.0,
        p,
        0.0,
        0.0,
        -q / cy,
        p * sy / (cy * cy),
        0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::world_from_body;

    #[test]
    fn jacobian_matches_central_differences() {
        let psi = Vector3::new(0.3, -0.5, 1.2);
        let w = Vector3::new(0.4, -1.1, 0.7);
        let j = rate_jacobian(&psi, &w);
        let h = 1e-6;
        for c in 0..3 {
            let mut d = Vector3::zeros();
            d[c] = h;
            let num =
                (euler_rate_matrix(&(psi + d)) * w - euler_rate_matrix(&(psi - d)) * w) / (2.0 * h);
            for r in 0..3 {
                assert!((j[(r, c)] - num[r]).abs() < 1e-8, "({r}, {c})");
            }
        }
    }

    #[test]
    fn process_noise_at_upright_has_the_random_walk_blocks() {
        let s = AttitudeEkfSettings::builder().build().unwrap();
        let mut f = AttitudeEkf::new(s).unwrap();
        f.reset(&Vector3::zeros(), &Vector3::zeros());
        f.p = Matrix6::zeros();
        f.predict(&Vector3::zeros());
        let t = s.dt_s;
        let (ng2, kb2) = (
            s.gyro_noise_density_rad_s_sqrt_hz.powi(2),
            s.gyro_bias_walk_rad_s2_sqrt_hz.powi(2),
        );
        let q = f.covariance();
        assert!((q[(0, 0)] - (ng2 * t + kb2 * t.powi(3) / 3.0)).abs() < 1e-20);
        // ψ̇x = −ω_x: the pitch correlates positively with b_x (+T²/2);
        // ψy, ψz negatively.
        assert!((q[(0, 3)] - kb2 * t * t / 2.0).abs() < 1e-20);
        assert!((q[(1, 4)] + kb2 * t * t / 2.0).abs() < 1e-20);
        assert!((q[(3, 3)] - kb2 * t).abs() < 1e-20);
    }

    #[test]
    fn still_and_level_with_a_bias_converges_to_it() {
        let s = AttitudeEkfSettings::builder().build().unwrap();
        let mut f = AttitudeEkf::new(s).unwrap();
        let b = Vector3::new(0.02, -0.015, 0.0);
        let psi = Vector3::new(0.05, -0.02, 0.0);
        let acc = world_from_body(&psi).transpose() * Vector3::new(0.0, 0.0, s.gravity_m_s2);
        for _ in 0..4000 {
            f.step(&b, &acc);
        }
        assert!((f.psi_rad().fixed_rows::<2>(0) - psi.fixed_rows::<2>(0)).norm() < 1e-5);
        // Held still, the accelerometer sees the bias's component across the
        // vertical only: a bias about the vertical (in body axes, along
        // Rᵀe_z) turns the yaw alone, which nothing measures.
        let up = acc.normalize();
        let err = f.bias_rad_s() - b;
        assert!((err - up * up.dot(&err)).norm() < 1e-6, "{err}");
    }

    #[test]
    fn far_from_g_the_update_is_rejected_or_deweighted() {
        let s = AttitudeEkfSettings::builder().build().unwrap();
        let mut f = AttitudeEkf::new(s).unwrap();
        f.reset(&Vector3::zeros(), &Vector3::zeros());
        let u = f.update_accel(&Vector3::new(0.0, 0.0, 13.0));
        assert_eq!(u, AccelUpdate::RejectedMagnitude);
        assert_eq!(f.psi_rad(), Vector3::zeros());
        let u = f.update_accel(&Vector3::new(0.0, 0.0, s.gravity_m_s2 + 0.3));
        match u {
            AccelUpdate::Used { variance_factor } => assert!((variance_factor - 2.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            f.update_accel(&Vector3::new(f64::NAN, 0.0, 9.8)),
            AccelUpdate::RejectedMagnitude
        );
        // The χ² gate.
        let s = AttitudeEkfSettings::builder()
            .innovation_gate_chi2(Some(13.8))
            .initial_tilt_std_rad(0.001)
            .build()
            .unwrap();
        let mut f = AttitudeEkf::new(s).unwrap();
        f.reset(&Vector3::zeros(), &Vector3::zeros());
        let psi = Vector3::new(0.3, 0.0, 0.0);
        let acc = world_from_body(&psi).transpose() * Vector3::new(0.0, 0.0, s.gravity_m_s2);
        assert_eq!(f.update_accel(&acc), AccelUpdate::RejectedInnovation);
    }

    #[test]
    fn a_compensated_constant_acceleration_gives_the_true_tilt() {
        // The IMU accelerates at 1.2 m/s² (world x) with the body tilted:
        // f = Rᵀ(a + g e_z). Its magnitude is within the rejection threshold,
        // so the uncompensated filter uses it and leans by about atan(a/g).
        let s = AttitudeEkfSettings::builder().build().unwrap();
        let g = s.gravity_m_s2;
        let psi = Vector3::new(-0.03, 0.05, -0.4);
        let r = world_from_body(&psi);
        let a_world = Vector3::new(1.2, 0.3, 0.0);
        let f = r.transpose() * (a_world + Vector3::new(0.0, 0.0, g));
        let a_body = r.transpose() * a_world;
        let mut plain = AttitudeEkf::new(s).unwrap();
        let mut comp = AttitudeEkf::new(s).unwrap();
        plain.reset(&psi, &Vector3::zeros());
        comp.reset(&psi, &Vector3::zeros());
        for _ in 0..4000 {
            plain.step(&Vector3::zeros(), &f);
            comp.step_compensated(&Vector3::zeros(), &f, &a_body);
        }
        let e = (comp.psi_rad() - psi).fixed_rows::<2>(0).norm();
        assert!(e < 1e-9, "{e}");
        assert_eq!(
            comp.last_accel_update(),
            AccelUpdate::Used {
                variance_factor: 1.0 + (((f - a_body).norm() - g) / 0.3).powi(2)
            }
        );
        let off = (plain.psi_rad() - psi)
            .fixed_rows::<2>(0)
            .norm()
            .to_degrees();
        assert!(off > 5.0, "{off} deg");
        // A zero correction is the plain step.
        let mut a = AttitudeEkf::new(s).unwrap();
        let mut b = AttitudeEkf::new(s).unwrap();
        let gyro = Vector3::new(0.01, -0.02, 0.03);
        assert_eq!(
            a.step(&gyro, &f),
            b.step_compensated(&gyro, &f, &Vector3::zeros())
        );
    }

    #[test]
    fn bad_tuning_is_refused() {
        let b = AttitudeEkfSettings::builder;
        assert!(matches!(
            b().dt_s(0.0).build(),
            Err(EstimatorError::NotPositive { name: "dt_s", .. })
        ));
        assert!(b().gyro_noise_density_rad_s_sqrt_hz(-1.0).build().is_err());
        assert!(b().gyro_bias_walk_rad_s2_sqrt_hz(0.0).build().is_err());
        assert!(b().accel_noise_m_s2(f64::NAN).build().is_err());
        assert!(b().accel_tolerance_m_s2(0.0).build().is_err());
        assert!(b().innovation_gate_chi2(Some(0.0)).build().is_err());
        assert!(b().initial_yaw_std_rad(-0.1).build().is_err());
        let mut s = b().build().unwrap();
        s.dt_s = -1.0;
        assert!(AttitudeEkf::new(s).is_err());
    }
}
