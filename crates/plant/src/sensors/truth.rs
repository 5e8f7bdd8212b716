//! What the sensors see: the physical truth at one instant, extracted from
//! the state of either form of the 3D model and its time derivative.
//!
//! * the body-frame angular rate ω_body = Rᵀ ω \[rad/s\], R = world_from_body
//!   and ω the body's angular velocity in the world;
//! * the body-frame specific force at the IMU, f = Rᵀ (a_imu − g_vec) with
//!   g_vec = \[0, 0, −g\] and a_imu = a_ball + α × p + ω × (ω × p), p = R r_imu,
//!   the acceleration of the IMU's point (the ball's centre, the body's origin,
//!   moves with a_ball = \[ẍ_S, ÿ_S, 0\]) \[m/s²\]: at rest upright an
//!   accelerometer reads \[0, 0, +g\];
//! * the wheel rates relative to the body, φ̇_i = (1/r_W) (R d_i)·(ω_S − ω),
//!   ω_S = \[−ẏ_S, ẋ_S, 0\]/r_S, d_i = r_Wi × u_Wi (the formula of
//!   [`crate::BallBot::wheel_rates`]) \[rad/s\].
//!
//! The wheel angles are not functions of the state (the wheel constraint is
//! not integrable): [`WheelOdometry`] integrates the rates for the encoders.

use super::SensorError;
use crate::kinematics::{Frames, Kinematics, body_bias, body_jacobians};
use crate::model3d::{Coords, State};
use crate::params::ModelParams;
use crate::pose_model::PoseState;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The physical quantities the sensors measure at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorTruth {
    /// The body's angular velocity in the body frame \[rad/s\].
    pub gyro_rad_s: Vector3<f64>,
    /// The specific force at the IMU in the body frame \[m/s²\].
    pub specific_force_m_s2: Vector3<f64>,
    /// The wheel rates φ̇1..φ̇3 relative to the body \[rad/s\].
    pub wheel_rates_rad_s: Vector3<f64>,
}

impl SensorTruth {
    /// The truth of a robot at rest, upright: no rotation, the accelerometer
    /// reads \[0, 0, g\].
    pub fn at_rest(g_m_s2: f64) -> Self {
        Self {
            gyro_rad_s: Vector3::zeros(),
            specific_force_m_s2: Vector3::new(0.0, 0.0, g_m_s2),
            wheel_rates_rad_s: Vector3::zeros(),
        }
    }

    /// The truth `frac` of the way from `self` to `other` (linear
    /// interpolation of every quantity; `frac` in \[0, 1\]).
    pub fn lerp(&self, other: &Self, frac: f64) -> Self {
        Self {
            gyro_rad_s: self.gyro_rad_s + (other.gyro_rad_s - self.gyro_rad_s) * frac,
            specific_force_m_s2: self.specific_force_m_s2
                + (other.specific_force_m_s2 - self.specific_force_m_s2) * frac,
            wheel_rates_rad_s: self.wheel_rates_rad_s
                + (other.wheel_rates_rad_s - self.wheel_rates_rad_s) * frac,
        }
    }
}

/// Extracts [`SensorTruth`] from the model's state: the geometry the sensors
/// need (ball and wheel radii, the wheels' axes, the IMU's position, g).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthModel {
    r_s: f64,
    r_w: f64,
    g: f64,
    /// d_i = r_Wi × u_Wi in the body frame \[m\].
    wheel_axes_body: [Vector3<f64>; 3],
    imu_position_body_m: Vector3<f64>,
}

impl TruthModel {
    /// The truth of the robot with `params`, its IMU at `imu_position_body_m`
    /// (body frame, from the ball's centre) \[m\]. Fails if the position or
    /// the radii are not finite, or a radius is not positive.
    pub fn new(params: &ModelParams, imu_position_body_m: [f64; 3]) -> Result<Self, SensorError> {
        if !imu_position_body_m.iter().all(|v| v.is_finite()) {
            return Err(SensorError::invalid(
                "imu.position_body_m",
                format!("{imu_position_body_m:?}"),
                "the IMU's position must be finite",
            ));
        }
        for (field, v) in [("r_s", params.r_s), ("r_w", params.r_w), ("g", params.g)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SensorError::invalid(
                    format!("params.{field}"),
                    v,
                    "must be positive and finite",
                ));
            }
        }
        let axes = crate::torque::wheel_axes_body(params.r_s, params.alpha_rad, params.beta_rad);
        Ok(Self {
            r_s: params.r_s,
            r_w: params.r_w,
            g: params.g,
            wheel_axes_body: axes,
            imu_position_body_m: Vector3::from(imu_position_body_m),
        })
    }

    /// The IMU's position on the body (body frame) \[m\].
    pub fn imu_position_body_m(&self) -> Vector3<f64> {
        self.imu_position_body_m
    }

    /// The truth from the rotation `r` (world_from_body), the body's angular
    /// velocity `omega` and acceleration `alpha` in the world, the ball's
    /// velocity (ẋ_S, ẏ_S) and acceleration (ẍ_S, ÿ_S).
    pub fn from_motion(
        &self,
        r: &Matrix3<f64>,
        omega: &Vector3<f64>,
        alpha: &Vector3<f64>,
        ball_velocity_m_s: [f64; 2],
        ball_acceleration_m_s2: [f64; 2],
    ) -> SensorTruth {
        let rt = r.transpose();
        let p = r * self.imu_position_body_m;
        let a_ball = Vector3::new(ball_acceleration_m_s2[0], ball_acceleration_m_s2[1], 0.0);
        let a_imu = a_ball + alpha.cross(&p) + omega.cross(&omega.cross(&p));
        let g_vec = Vector3::new(0.0, 0.0, -self.g);
        let [vx, vy] = ball_velocity_m_s;
        let omega_s = Vector3::new(-vy, vx, 0.0) / self.r_s;
        let rel = omega_s - omega;
        let mut rates = Vector3::zeros();
        for (i, d) in self.wheel_axes_body.iter().enumerate() {
            rates[i] = (r * d).dot(&rel) / self.r_w;
        }
        SensorTruth {
            gyro_rad_s: rt * omega,
            specific_force_m_s2: rt * (a_imu - g_vec),
            wheel_rates_rad_s: rates,
        }
    }

    /// The truth of the Euler form ([`crate::BallBot`]): state `x` =
    /// \[q, q̇\] and its time derivative `xdot` = \[q̇, q̈\] (as
    /// `Dynamics::derivative` gives it). The body's angular velocity map is
    /// the same in both kinematics, so the result does not depend on it.
    pub fn from_euler(&self, x: &State, xdot: &State) -> SensorTruth {
        let frames = Frames::new(x[2], x[3], x[4]);
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let qdd: Coords = xdot.fixed_rows::<5>(5).into_owned();
        let jw = body_jacobians(Kinematics::Physical, &frames, 0.0).angular;
        let (alpha0, _) = body_bias(Kinematics::Physical, &frames, 0.0, &qd);
        let omega = jw * qd;
        let alpha = jw * qdd + alpha0;
        self.from_motion(
            &frames.world_from_body,
            &omega,
            &alpha,
            [qd[0], qd[1]],
            [qdd[0], qdd[1]],
        )
    }

    /// The truth of the pose form ([`crate::pose_model::PoseBallBot`]):
    /// state `x` = \[x_S, y_S, q, ẋ_S, ẏ_S, ω\] and its time derivative
    /// `xdot` (as `Dynamics::derivative` gives it: \[.., ẍ_S, ÿ_S, ω̇\]). The
    /// quaternion is normalized first.
    pub fn from_pose(&self, x: &PoseState, xdot: &PoseState) -> SensorTruth {
        let r = UnitQuaternion::from_quaternion(Quaternion::new(x[2], x[3], x[4], x[5]))
            .to_rotation_matrix()
            .into_inner();
        let omega = Vector3::new(x[8], x[9], x[10]);
        let alpha = Vector3::new(xdot[8], xdot[9], xdot[10]);
        self.from_motion(&r, &omega, &alpha, [x[6], x[7]], [xdot[6], xdot[7]])
    }
}

/// The wheel angles relative to the body, integrated from the wheel rates
/// (trapezoidal rule) \[rad\]; they start at zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelOdometry {
    angles_rad: Vector3<f64>,
}

impl WheelOdometry {
    /// Angles starting at zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// Advances by `dt_s` \[s\] with the rates at the start and the end of the
    /// step \[rad/s\]; returns the new angles \[rad\].
    pub fn advance(
        &mut self,
        rates_start_rad_s: &Vector3<f64>,
        rates_end_rad_s: &Vector3<f64>,
        dt_s: f64,
    ) -> Vector3<f64> {
        self.angles_rad += (rates_start_rad_s + rates_end_rad_s) * (0.5 * dt_s);
        self.angles_rad
    }

    /// The current angles \[rad\].
    pub fn angles_rad(&self) -> Vector3<f64> {
        self.angles_rad
    }
}
