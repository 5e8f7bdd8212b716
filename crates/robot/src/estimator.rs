//! From the sensors to the controller's state vector: the true state (in
//! simulation), the thesis's complementary filter with odometry, or the
//! Kalman filters.

use super::frame::SensorFrame;
use bbr_core::control::StateVector;
use bbr_core::estimate::{
    AttitudeEkf, AttitudeEkfSettings, BallAxisModel, BallKf, BallKfSettings, ComplementaryFilter,
    EstimatorError, Odometry, OdometryGeometry, world_from_body,
};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Which estimator the loop uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

/// How the attitude filters' accelerometer is compensated for the IMU's own
/// acceleration before it is taken as the gravity direction. The
/// accelerometer measures the specific force f = Rᵀ(a_imu + g e_z) (see
/// `bbr_plant::sensors::truth`); Eq. 5.1 takes f for gravity, so a
/// horizontal a_imu reads as a tilt of atan(a_imu/g).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum AccelCompensation {
    /// None: the specific force is the gravity direction (the thesis).
    None,
    /// From the linear model at the last tick's estimate and torque: the
    /// ball's acceleration c ψ + d τ̃ per axis and the body's angular
    /// acceleration ψ̈ = a ψ + b τ̃ at the IMU's lever arm, with the gyro's
    /// rate for the centripetal term. The torque is the one acting on the
    /// wheels (after the motors' limit, sent the transport delay earlier).
    /// Exact in moves without noise,
    /// but its tilt term sees the estimate's own offset (an accelerometer
    /// bias b reads as a tilt b/g, which the model turns into an
    /// acceleration that is not there): the offset is amplified, station
    /// keeping with the `thesis` noise 0.416° RMS instead of 0.266°.
    Model,
    /// The IMU's velocity (the ball's estimated velocity plus ω × p at the
    /// IMU's position p) differenced over the last tick. Not usable alone:
    /// the ball's velocity carries r_S·ψ̇ of the tilt estimate (odometry) or
    /// the model's prediction (ball filter), so differencing feeds the
    /// estimate back at high frequency (move to (0.5, 0.2) without noise:
    /// 3.3° RMS error, worse than no compensation).
    Velocity,
    /// The model's acceleration, corrected below [`BLEND_CORNER_HZ`] by the
    /// differenced velocity: â = a_model + LP(a_velocity − a_model), a
    /// first-order low-pass. The model is right at high frequency; the
    /// velocity, which the accelerometer's bias does not reach, at low
    /// (the default: chosen by measurement, see the README).
    #[default]
    Blend,
}

/// The corner of [`AccelCompensation::Blend`]'s low-pass \[Hz\]. Measured
/// (RMS tilt estimation errors, complementary / Kalman): at 0.03 Hz
/// station keeping 0.279° / 0.116°; at 0.1 Hz 0.265° / 0.108°, the move to
/// (0.5, 0.2) without noise 0.035° / 0.039°; at 0.3 Hz the Kalman path's
/// move to (3, 1) with noise worsens (0.49°), at 1 Hz it falls (the ball
/// filter's velocity feeds its tilt back).
pub const BLEND_CORNER_HZ: f64 = 0.1;

/// The complementary filter's γ (Eq. 5.1; the thesis's 0.99 at 200 Hz).
pub const COMPLEMENTARY_GAMMA: f64 = 0.99;

impl AccelCompensation {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            AccelCompensation::None => "none",
            AccelCompensation::Model => "model",
            AccelCompensation::Velocity => "velocity",
            AccelCompensation::Blend => "blend",
        }
    }
}

/// One plane's body rotation in the linear model: ψ̈ = a·ψ + b·τ̃.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltAxisModel {
    /// a: angular acceleration per tilt \[rad/s² per rad\].
    pub angular_accel_per_tilt_s2: f64,
    /// b: angular acceleration per decoupled torque \[rad/s² per N m\].
    pub angular_accel_per_torque_rad_s2_nm: f64,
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
    /// ψ̈y = a ψy + b τy (from the linear model).
    pub x_tilt: TiltAxisModel,
    /// ψ̈x = a ψx + b τx.
    pub y_tilt: TiltAxisModel,
    /// The IMU's position on the body, from the ball's centre (body frame) \[m\].
    pub imu_position_body_m: Vector3<f64>,
    /// How the accelerometer is compensated for the IMU's acceleration.
    pub accel_compensation: AccelCompensation,
    /// Ticks from a torque's allocation to the wheels acting on it (the
    /// motors' transport delay: the serial link delivers it in the next
    /// loop; at most [`MAX_TORQUE_DELAY_TICKS`]). The accelerometer's
    /// compensation and the ball filter take the torque that acts now.
    pub torque_delay_ticks: usize,
}

/// The longest transport delay the estimator follows \[ticks\].
pub const MAX_TORQUE_DELAY_TICKS: usize = bbr_plant::sensors::MAX_DELAY_SAMPLES;

/// The wheel torques allocated in the last ticks, newest first: the one
/// acting now is `delay` ticks old. Fixed size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TorqueHistory {
    wheel_nm: [Vector3<f64>; MAX_TORQUE_DELAY_TICKS + 1],
    newest: usize,
    delay: usize,
}

impl TorqueHistory {
    fn new(delay: usize) -> Self {
        Self {
            wheel_nm: [Vector3::zeros(); MAX_TORQUE_DELAY_TICKS + 1],
            newest: 0,
            delay: delay.min(MAX_TORQUE_DELAY_TICKS),
        }
    }

    /// Records the last tick's allocation and returns the torques acting.
    fn push(&mut self, wheel_nm: &Vector3<f64>) -> Vector3<f64> {
        let n = self.wheel_nm.len();
        self.newest = (self.newest + 1) % n;
        self.wheel_nm[self.newest] = *wheel_nm;
        self.wheel_nm[(self.newest + n - self.delay) % n]
    }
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
    imu: ImuAccelEstimator,
    decoupling: Matrix3<f64>,
    decoupling_inv: Option<Matrix3<f64>>,
    /// Ticks since the last one that brought a fresh IMU sample (0: the
    /// last tick had one).
    imu_gap_ticks: u32,
    /// The attitude filter's last output (angles, angle rates), held over
    /// ticks without a fresh IMU sample.
    last_attitude: Option<(Vector3<f64>, Vector3<f64>)>,
    /// The torques allocated, for the one acting now.
    torques: TorqueHistory,
    /// The odometry's integrated ball spin about the vertical \[rad\].
    ball_spin_rad: f64,
}

/// The longest gap without IMU samples \[ticks\] that the next fresh sample
/// bridges: it is integrated over the ticks since the last one (a sample
/// that came late, the next tick's pair). A longer gap is not bridged: the
/// attitude was held over it, and the stale-data fault follows at the
/// link's timeout.
pub const MAX_BRIDGED_IMU_GAP_TICKS: u32 = 4;

/// The estimate of the IMU's own acceleration for the accelerometer's
/// compensation, from the last tick's state estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ImuAccelEstimator {
    mode: AccelCompensation,
    dt_s: f64,
    x_axis: BallAxisModel,
    y_axis: BallAxisModel,
    x_tilt: TiltAxisModel,
    y_tilt: TiltAxisModel,
    imu_position_body_m: Vector3<f64>,
    /// The last tick's attitude estimate (ψx, ψy, ψz) \[rad\], if any.
    last_psi_rad: Option<Vector3<f64>>,
    /// The IMU's velocity in the world at the last two ticks \[m/s\].
    last_imu_velocity_m_s: Option<Vector3<f64>>,
    prev_imu_velocity_m_s: Option<Vector3<f64>>,
    /// The blend's low-passed (differenced − model) acceleration (world) \[m/s²\].
    blend_low_m_s2: Vector3<f64>,
    /// The blend's low-pass coefficient per tick, 1 − exp(−2π f_c T).
    blend_beta: f64,
}

impl ImuAccelEstimator {
    fn new(s: &EstimatorSetup) -> Self {
        Self {
            mode: s.accel_compensation,
            dt_s: s.dt_s,
            x_axis: s.x_axis,
            y_axis: s.y_axis,
            x_tilt: s.x_tilt,
            y_tilt: s.y_tilt,
            imu_position_body_m: s.imu_position_body_m,
            last_psi_rad: None,
            last_imu_velocity_m_s: None,
            prev_imu_velocity_m_s: None,
            blend_low_m_s2: Vector3::zeros(),
            blend_beta: 1.0 - (-2.0 * std::f64::consts::PI * BLEND_CORNER_HZ * s.dt_s).exp(),
        }
    }

    /// The IMU's acceleration in the world predicted by the linear model
    /// at attitude `psi` (the last tick's estimate), with body rates
    /// `gyro_rad_s` and the decoupled torque `tau_nm` held over the tick
    /// \[m/s²\].
    fn model_accel_world_m_s2(
        &self,
        psi: &Vector3<f64>,
        gyro_rad_s: &Vector3<f64>,
        tau_nm: &Vector3<f64>,
    ) -> Vector3<f64> {
        // In the heading frame (yaw removed), where the linear model holds:
        // R_tilt = Ry(ψy)·Rx(−ψx); world_from_body = Rz(ψz)·R_tilt.
        let r_tilt = world_from_body(&Vector3::new(psi[0], psi[1], 0.0));
        let ball = Vector3::new(
            self.x_axis.accel_per_tilt_m_s2_rad * psi[1]
                + self.x_axis.accel_per_torque_m_s2_nm * tau_nm[1],
            self.y_axis.accel_per_tilt_m_s2_rad * psi[0]
                + self.y_axis.accel_per_torque_m_s2_nm * tau_nm[0],
            0.0,
        );
        let psi_ddot_x = self.y_tilt.angular_accel_per_tilt_s2 * psi[0]
            + self.y_tilt.angular_accel_per_torque_rad_s2_nm * tau_nm[0];
        let psi_ddot_y = self.x_tilt.angular_accel_per_tilt_s2 * psi[1]
            + self.x_tilt.angular_accel_per_torque_rad_s2_nm * tau_nm[1];
        // ω = −ψ̇x a_x + ψ̇y a_y + ψ̇z e_z: to first order the body's angular
        // acceleration is (−ψ̈x, ψ̈y, 0) in the heading frame.
        let alpha = Vector3::new(-psi_ddot_x, psi_ddot_y, 0.0);
        let omega = r_tilt * gyro_rad_s;
        let p = r_tilt * self.imu_position_body_m;
        let a_h = ball + alpha.cross(&p) + omega.cross(&omega.cross(&p));
        let (sz, cz) = psi[2].sin_cos();
        Vector3::new(cz * a_h[0] - sz * a_h[1], sz * a_h[0] + cz * a_h[1], a_h[2])
    }

    /// The IMU's acceleration in body axes \[m/s²\] for this tick, from the
    /// last tick's estimate, this tick's gyro `gyro_rad_s` and the last
    /// tick's decoupled torque `tau_nm`. Zero before the first estimate or
    /// when it is not finite.
    fn body_accel_m_s2(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        tau_nm: &Vector3<f64>,
    ) -> Vector3<f64> {
        let Some(psi) = self.last_psi_rad else {
            return Vector3::zeros();
        };
        let differenced = match (self.last_imu_velocity_m_s, self.prev_imu_velocity_m_s) {
            (Some(v1), Some(v0)) => Some((v1 - v0) / self.dt_s),
            _ => None,
        };
        let a_world = match self.mode {
            AccelCompensation::None => return Vector3::zeros(),
            AccelCompensation::Model => self.model_accel_world_m_s2(&psi, gyro_rad_s, tau_nm),
            AccelCompensation::Velocity => match differenced {
                Some(a) => a,
                None => return Vector3::zeros(),
            },
            AccelCompensation::Blend => {
                let model = self.model_accel_world_m_s2(&psi, gyro_rad_s, tau_nm);
                if let Some(a) = differenced {
                    self.blend_low_m_s2 += (a - model - self.blend_low_m_s2) * self.blend_beta;
                }
                model + self.blend_low_m_s2
            }
        };
        let body = world_from_body(&psi).transpose() * a_world;
        if body.iter().all(|v| v.is_finite()) {
            body
        } else {
            Vector3::zeros()
        }
    }

    /// Records this tick's output: attitude `psi_rad`, ball velocity
    /// `ball_velocity_m_s` (world) and body rates `gyro_rad_s`.
    fn record(
        &mut self,
        psi_rad: &Vector3<f64>,
        ball_velocity_m_s: &Vector2<f64>,
        gyro_rad_s: &Vector3<f64>,
    ) {
        if !(psi_rad.iter().all(|v| v.is_finite())
            && ball_velocity_m_s.iter().all(|v| v.is_finite()))
        {
            self.last_psi_rad = None;
            self.last_imu_velocity_m_s = None;
            self.prev_imu_velocity_m_s = None;
            self.blend_low_m_s2 = Vector3::zeros();
            return;
        }
        self.last_psi_rad = Some(*psi_rad);
        if matches!(
            self.mode,
            AccelCompensation::Velocity | AccelCompensation::Blend
        ) {
            let r = world_from_body(psi_rad);
            let v = Vector3::new(ball_velocity_m_s[0], ball_velocity_m_s[1], 0.0)
                + (r * gyro_rad_s).cross(&(r * self.imu_position_body_m));
            self.prev_imu_velocity_m_s = self.last_imu_velocity_m_s;
            self.last_imu_velocity_m_s = Some(v);
        }
    }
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
                Attitude::Complementary(ComplementaryFilter::new(COMPLEMENTARY_GAMMA, s.dt_s)?),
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
            imu: ImuAccelEstimator::new(s),
            decoupling: s.decoupling,
            decoupling_inv: s.decoupling.try_inverse(),
            imu_gap_ticks: 0,
            last_attitude: None,
            torques: TorqueHistory::new(s.torque_delay_ticks),
            ball_spin_rad: 0.0,
        })
    }

    /// The ball's spin about the vertical that the wheels imply, integrated
    /// \[rad\]: zero while every wheel rolls (the slip detector's witness).
    pub fn ball_spin_rad(&self) -> f64 {
        self.ball_spin_rad
    }

    /// The kind.
    pub fn kind(&self) -> EstimatorKind {
        self.kind
    }

    /// The state estimate from this tick's readings; `tau_virtual_nm` is the
    /// virtual torque commanded at the previous tick (for the ball filter).
    pub fn update(&mut self, frame: &SensorFrame, tau_virtual_nm: &Vector3<f64>) -> StateVector {
        let wheel_nm = self.decoupling * tau_virtual_nm;
        self.update_with_wheel_torques(frame, tau_virtual_nm, &wheel_nm)
    }

    /// As [`update`](Self::update), with the wheel torques `wheel_nm` that
    /// the last tick allocated (after the motors' limit) \[N m\]: the
    /// accelerometer's compensation takes the IMU's acceleration from the
    /// virtual torques acting on the wheels, M⁻¹ times the allocation of
    /// `torque_delay_ticks` ticks before (a saturated command, or one not
    /// yet arrived, would predict accelerations that do not happen), and so
    /// does the ball filter's prediction.
    pub fn update_with_wheel_torques(
        &mut self,
        frame: &SensorFrame,
        tau_virtual_nm: &Vector3<f64>,
        wheel_nm: &Vector3<f64>,
    ) -> StateVector {
        let acting_nm = self.torques.push(wheel_nm);
        let tau_applied_nm = match self.decoupling_inv {
            Some(m_inv) => m_inv * acting_nm,
            None => *tau_virtual_nm,
        };
        let gyro = if self.average_gyro {
            frame.gyro_mean()
        } else {
            frame.gyro_latest()
        };
        // A tick without a fresh IMU sample (`gyro_count` 0: slot 0 holds
        // the last sample again) integrates nothing: each sample is used
        // once, over the ticks since the one before it (at most
        // MAX_BRIDGED_IMU_GAP_TICKS + 1), and the attitude is held between.
        let fresh = frame.imu_is_fresh();
        let steps = if fresh {
            1 + self.imu_gap_ticks.min(MAX_BRIDGED_IMU_GAP_TICKS)
        } else {
            0
        };
        self.imu_gap_ticks = if fresh {
            0
        } else {
            self.imu_gap_ticks.saturating_add(1)
        };
        let (psi, psi_dot) = match &mut self.attitude {
            Attitude::Truth => match frame.truth.map(|t| t.state) {
                Some(t) => (
                    Vector3::new(t[2], t[3], t[4]),
                    Vector3::new(t[7], t[8], t[9]),
                ),
                None => (
                    Vector3::from_element(f64::NAN),
                    Vector3::from_element(f64::NAN),
                ),
            },
            Attitude::Complementary(cf) if !fresh => self
                .last_attitude
                .unwrap_or((cf.psi_rad(), Vector3::zeros())),
            Attitude::Kalman(ekf) if !fresh => self
                .last_attitude
                .unwrap_or((ekf.psi_rad(), Vector3::zeros())),
            Attitude::Complementary(cf) => {
                let a = self.imu.body_accel_m_s2(&gyro, &tau_applied_nm);
                let mut e = cf.step_compensated(&gyro, &frame.accel_m_s2, &a);
                for _ in 1..steps {
                    e = cf.step_compensated(&gyro, &frame.accel_m_s2, &a);
                }
                (e.psi_rad, e.psi_dot_rad_s)
            }
            Attitude::Kalman(ekf) => {
                let a = self.imu.body_accel_m_s2(&gyro, &tau_applied_nm);
                // The bridged ticks: the prediction only (one accelerometer
                // update, not one per tick of the same reading).
                for _ in 1..steps {
                    ekf.predict(&gyro);
                }
                let e = ekf.step_compensated(&gyro, &frame.accel_m_s2, &a);
                (e.psi_rad, e.psi_dot_rad_s)
            }
        };
        if !matches!(self.attitude, Attitude::Truth) {
            self.last_attitude = Some((psi, psi_dot));
        }
        let odo = self.odometry.step(&frame.wheel_angle_rad, &psi);
        self.ball_spin_rad = odo.ball_spin_rad;
        let mut psi = psi;
        let (pos, vel): (Vector2<f64>, Vector2<f64>) =
            match (&self.attitude, &mut self.ball, frame.truth.map(|t| t.state)) {
                (Attitude::Truth, _, Some(t)) => {
                    (Vector2::new(t[0], t[1]), Vector2::new(t[5], t[6]))
                }
                (_, Some(kf), _) => {
                    // The torque that reached the wheels: a saturated
                    // command predicts accelerations that do not happen,
                    // and the filter would put the difference into its
                    // tilt offset and drag the tilt away (issue 14: SISO
                    // with the Kalman filter fell in 0.3 s).
                    let b = kf.step(&psi, &tau_applied_nm, Some(&odo.position_m));
                    // The tilt offset the ball reveals (an accelerometer bias).
                    psi[0] -= b.tilt_offset_rad[0];
                    psi[1] -= b.tilt_offset_rad[1];
                    (b.position_m, b.velocity_m_s)
                }
                _ => (odo.position_m, odo.velocity_m_s),
            };
        self.imu.record(&psi, &vel, &gyro);
        StateVector::from_column_slice(&[
            pos[0], pos[1], psi[0], psi[1], psi[2], vel[0], vel[1], psi_dot[0], psi_dot[1],
            psi_dot[2],
        ])
    }
}
