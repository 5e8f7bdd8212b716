//! From the sensors to the controller's state vector: the true state (in
//! simulation), the thesis's complementary filter with odometry, or the
//! Kalman filters.

use super::frame::SensorFrame;
use bbr_core::control::StateVector;
use bbr_core::estimate::{
    AttitudeEkf, AttitudeEkfSettings, BallAxisModel, BallKf, BallKfSettings, ComplementaryFilter,
    EstimatorError, Odometry, OdometryGeometry,
};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Which estimator the loop uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    /// The simulator's true state (design validation only).
    Truth,
    /// The complementary filter of Eq. 5.1 (γ = 0.99), yaw from the
    /// integrated rate, ball from odometry differentiated (the thesis).
    #[default]
    Complementary,
    /// The attitude EKF with gyro-bias states and the ball Kalman filter
    /// fusing odometry with the linear model (Sec. 7.2).
    Kalman,
}

impl EstimatorKind {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Truth => "truth",
            EstimatorKind::Complementary => "complementary",
            EstimatorKind::Kalman => "kalman",
        }
    }
}

/// The accelerometer's noise as a measurement of the gravity direction, for
/// the attitude EKF \[m/s²\]: not the sensor's white noise (0.04 m/s²) but the
/// accelerations of its mounting point while the robot balances, which the
/// filter must not take for tilt. Chosen by measurement in station keeping
/// with the `thesis` profile (0.5 m/s²: RMS error 0.145°, 2 m/s²: 0.108°).
pub const ACCEL_TILT_NOISE_M_S2: f64 = 2.0;

/// What the estimators need to know of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSetup {
    /// The loop's sample time \[s\].
    pub dt_s: f64,
    /// Ball radius \[m\].
    pub r_s_m: f64,
    /// Wheel radius \[m\].
    pub r_w_m: f64,
    /// The decoupling matrix M (τ_wheels = M τ̃).
    pub decoupling: Matrix3<f64>,
    /// ẍ_S = c ψy + d τy (from the linear model).
    pub x_axis: BallAxisModel,
    /// ÿ_S = c ψx + d τx.
    pub y_axis: BallAxisModel,
    /// Gravity \[m/s²\].
    pub g_m_s2: f64,
    /// The gyro's noise density for the EKF, vibration included \[rad/s/√Hz\].
    pub gyro_noise_density_rad_s_sqrt_hz: f64,
    /// The accelerometer's noise \[m/s²\].
    pub accel_noise_m_s2: f64,
    /// Whether the tick's raw gyro samples are averaged (Sec. 5.1.2) or
    /// only the newest is used.
    pub average_gyro: bool,
}

#[allow(clippy::large_enum_variant)] // built once
#[derive(Clone, Copy)]
enum Attitude {
    Truth,
    Complementary(ComplementaryFilter),
    Kalman(AttitudeEkf),
}

/// The estimator (heap-free: copying it allocates nothing).
#[derive(Clone, Copy)]
pub struct Estimator {
    kind: EstimatorKind,
    attitude: Attitude,
    odometry: Odometry,
    ball: Option<BallKf>,
    average_gyro: bool,
}

impl Estimator {
    /// Builds the estimator of `kind`.
    pub fn new(kind: EstimatorKind, s: &EstimatorSetup) -> Result<Self, EstimatorError> {
        let odometry = Odometry::new(
            OdometryGeometry::new(s.r_s_m, s.r_w_m, s.decoupling)?,
            s.dt_s,
        )?;
        let (attitude, ball) = match kind {
            EstimatorKind::Truth => (Attitude::Truth, None),
            EstimatorKind::Complementary => (
                Attitude::Complementary(ComplementaryFilter::new(0.99, s.dt_s)?),
                None,
            ),
            EstimatorKind::Kalman => {
                let settings = AttitudeEkfSettings::builder()
                    .dt_s(s.dt_s)
                    .gravity_m_s2(s.g_m_s2)
                    .gyro_noise_density_rad_s_sqrt_hz(s.gyro_noise_density_rad_s_sqrt_hz)
                    .accel_noise_m_s2(s.accel_noise_m_s2.max(ACCEL_TILT_NOISE_M_S2))
                    .build()?;
                let ball = BallKfSettings::builder(s.x_axis, s.y_axis)
                    .dt_s(s.dt_s)
                    .tilt_offset_walk_rad_sqrt_s(1e-4)
                    .initial_tilt_offset_std_rad(1f64.to_radians())
                    .build()?;
                (
                    Attitude::Kalman(AttitudeEkf::new(settings)?),
                    Some(BallKf::new(ball)?),
                )
            }
        };
        Ok(Self {
            kind,
            attitude,
            odometry,
            ball,
            average_gyro: s.average_gyro,
        })
    }

    /// The kind.
    pub fn kind(&self) -> EstimatorKind {
        self.kind
    }

    /// The state estimate from this tick's readings; `tau_virtual_nm` is the
    /// virtual torque commanded at the previous tick (for the ball filter).
    pub fn update(&mut self, frame: &SensorFrame, tau_virtual_nm: &Vector3<f64>) -> StateVector {
        let gyro = if self.average_gyro {
            frame.gyro_mean()
        } else {
            frame.gyro_latest()
        };
        let (psi, psi_dot) = match &mut self.attitude {
            Attitude::Truth => match frame.truth {
                Some(t) => (
                    Vector3::new(t[2], t[3], t[4]),
                    Vector3::new(t[7], t[8], t[9]),
                ),
                None => (
                    Vector3::from_element(f64::NAN),
                    Vector3::from_element(f64::NAN),
                ),
            },
            Attitude::Complementary(cf) => {
                let e = cf.step(&gyro, &frame.accel_m_s2);
                (e.psi_rad, e.psi_dot_rad_s)
            }
            Attitude::Kalman(ekf) => {
                let e = ekf.step(&gyro, &frame.accel_m_s2);
                (e.psi_rad, e.psi_dot_rad_s)
            }
        };
        let odo = self.odometry.step(&frame.wheel_angle_rad, &psi);
        let mut psi = psi;
        let (pos, vel): (Vector2<f64>, Vector2<f64>) =
            match (&self.attitude, &mut self.ball, frame.truth) {
                (Attitude::Truth, _, Some(t)) => {
                    (Vector2::new(t[0], t[1]), Vector2::new(t[5], t[6]))
                }
                (_, Some(kf), _) => {
                    let b = kf.step(&psi, tau_virtual_nm, Some(&odo.position_m));
                    // The tilt offset the ball reveals (an accelerometer bias).
                    psi[0] -= b.tilt_offset_rad[0];
                    psi[1] -= b.tilt_offset_rad[1];
                    (b.position_m, b.velocity_m_s)
                }
                _ => (odo.position_m, odo.velocity_m_s),
            };
        StateVector::from_column_slice(&[
            pos[0], pos[1], psi[0], psi[1], psi[2], vel[0], vel[1], psi_dot[0], psi_dot[1],
            psi_dot[2],
        ])
    }
}
