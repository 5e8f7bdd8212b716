//! The physical 3D model in singularity-free coordinates, for simulation.
//!
//! The Tait-Bryan angles of chapter 3 are singular at ψy = ±90°, which every
//! fall that is not purely in ψx passes through when the body reaches the
//! horizontal. This form carries the body's orientation as a unit quaternion
//! and its angular velocity in the world, with the generalized speeds
//! s = [ẋ_S, ẏ_S, ω_B] (Kane's method with quasi-velocities). It is the same
//! physics as [`crate::model3d::BallBot`] with [`crate::Kinematics::Physical`]
//! (checked against it in `tests/plant_3d.rs`); the thesis's kinematics is
//! defined through the Euler rates and exists only in the Euler form.
//!
//! State (11): `[x_S, y_S, q_w, q_x, q_y, q_z, ẋ_S, ẏ_S, ω_x, ω_y, ω_z]` with
//! q = world_from_body; inputs τ1..τ3 \[N m\].

use crate::kinematics::Frames;
pub use crate::model3d::ExternalForce;
use crate::model3d::{BallBot, Coords, State, Torques};
use crate::params::ModelParams;
use crate::rk4::Dynamics;
use nalgebra::{Matrix3, Quaternion, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

/// The pose-form state.
pub type PoseState = SVector<f64, 11>;

/// The physical 3D model in pose form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseBallBot {
    params: ModelParams,
    wheel_axes_body: [Vector3<f64>; 3],
    external: ExternalForce,
}

impl PoseBallBot {
    /// The model with the given parameters (physical kinematics).
    pub fn new(params: ModelParams) -> Self {
        let axes = crate::torque::wheel_axes_body(params.r_s, params.alpha_rad, params.beta_rad);
        Self {
            params,
            wheel_axes_body: axes,
            external: ExternalForce::default(),
        }
    }

    /// The same model with an external force acting on the body (a push).
    pub fn with_external_force(mut self, external: ExternalForce) -> Self {
        self.external = external;
        self
    }

    /// The parameters.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    fn world_from_body(x: &PoseState) -> Matrix3<f64> {
        UnitQuaternion::from_quaternion(Quaternion::new(x[2], x[3], x[4], x[5]))
            .to_rotation_matrix()
            .into_inner()
    }

    /// Velocity maps in the speeds s: (body centre of mass, wheels).
    fn maps(&self, r: &Matrix3<f64>) -> (SMatrix<f64, 3, 5>, SMatrix<f64, 3, 5>) {
        let p = &self.params;
        let ln = r.column(2) * p.l;
        let mut jv = SMatrix::<f64, 3, 5>::zeros();
        jv[(0, 0)] = 1.0;
        jv[(1, 1)] = 1.0;
        // ω × (l n) = −[l n]× ω
        jv.fixed_view_mut::<3, 3>(0, 2)
            .copy_from(&(-ln.cross_matrix()));
        let mut jw = SMatrix::<f64, 3, 5>::zeros();
        for (i, d) in self.wheel_axes_body.iter().enumerate() {
            let w = r * d / p.r_w;
            // (ω_S − ω)·w with ω_S = [−ẏ, ẋ, 0]/r_S.
            jw[(i, 0)] = w[1] / p.r_s;
            jw[(i, 1)] = -w[0] / p.r_s;
            jw[(i, 2)] = -w[0];
            jw[(i, 3)] = -w[1];
            jw[(i, 4)] = -w[2];
        }
        (jv, jw)
    }

    /// The time derivative of the speeds s for state `x` and torques `tau_nm`.
    ///
    /// Written out on stack arrays (it is the simulator's hot spot): with
    /// J_v = [e_x, e_y, −[l n]×] the body's centre-of-mass map and the wheel
    /// rows j_i = [w_y/r_S, −w_x/r_S, −w] (w = R d_i / r_W),
    /// M = diag(m_S + I_S/r_S², m_S + I_S/r_S², I_world) + m_B J_vᵀJ_v + I_w Σ j_iᵀ j_i,
    /// rhs = Σ j_i τ_i + J_vᵀ(−m_B g e_z) + push − m_B J_vᵀ (ω × (ω × l n))
    ///       − [0; ω × I ω] − I_w Σ j_i (ω × w)·(ω_S − ω).
    pub fn speed_derivative(&self, x: &PoseState, tau_nm: &Torques) -> SVector<f64, 5> {
        let p = &self.params;
        let r = Self::world_from_body(x);
        let (vx, vy) = (x[6], x[7]);
        let omega = Vector3::new(x[8], x[9], x[10]);
        let ln = r.column(2) * p.l;
        // J_v rows (3 × 5).
        let jv = [
            [1.0, 0.0, 0.0, ln[2], -ln[1]],
            [0.0, 1.0, -ln[2], 0.0, ln[0]],
            [0.0, 0.0, ln[1], -ln[0], 0.0],
        ];
        let omega_s = Vector3::new(-vy, vx, 0.0) / p.r_s;
        let rel = omega_s - omega;
        let mut jw = [[0.0f64; 5]; 3];
        let mut wheel_bias = [0.0f64; 3];
        for (i, d) in self.wheel_axes_body.iter().enumerate() {
            let w = r * d / p.r_w;
            jw[i] = [w[1] / p.r_s, -w[0] / p.r_s, -w[0], -w[1], -w[2]];
            wheel_bias[i] = omega.cross(&w).dot(&rel);
        }
        let inertia =
            r * Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z)) * r.transpose();
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        for a in 0..5 {
            for b in a..5 {
                let mut v = 0.0;
                for row in &jv {
                    v += p.m_b * row[a] * row[b];
                }
                for row in &jw {
                    v += p.i_w * row[a] * row[b];
                }
                m[(a, b)] = v;
                m[(b, a)] = v;
            }
        }
        let ball = p.m_s + p.i_s / (p.r_s * p.r_s);
        m[(0, 0)] += ball;
        m[(1, 1)] += ball;
        for a in 0..3 {
            for b in 0..3 {
                m[(2 + a, 2 + b)] += inertia[(a, b)];
            }
        }
        let a0 = omega.cross(&omega.cross(&ln));
        let gyro = omega.cross(&(inertia * omega));
        // The force on the centre of mass: gravity minus the velocity-product inertia.
        let f = Vector3::new(0.0, 0.0, -p.m_b * p.g) - a0 * p.m_b;
        let mut rhs = SVector::<f64, 5>::zeros();
        for c in 0..5 {
            let mut v = jv[0][c] * f[0] + jv[1][c] * f[1] + jv[2][c] * f[2];
            for i in 0..3 {
                v += jw[i][c] * (tau_nm[i] - p.i_w * wheel_bias[i]);
            }
            rhs[c] = v;
        }
        for a in 0..3 {
            rhs[2 + a] -= gyro[a];
        }
        // A push at height h on the body's axis: v_point = [ẋ, ẏ, 0] + ω × (h n).
        if self.external.force_world_n != Vector3::zeros() {
            let arm = r.column(2) * self.external.height_m;
            let fe = self.external.force_world_n;
            rhs[0] += fe[0];
            rhs[1] += fe[1];
            let t = arm.cross(&fe);
            for a in 0..3 {
                rhs[2 + a] += t[a];
            }
        }
        crate::spd_solve::solve_spd5(&m, &rhs).unwrap_or(SVector::<f64, 5>::from_element(f64::NAN))
    }

    /// Total energy \[J\] from each body's velocities and the body's height.
    pub fn energy(&self, x: &PoseState) -> f64 {
        let p = &self.params;
        let r = Self::world_from_body(x);
        let s: SVector<f64, 5> = x.fixed_rows::<5>(6).into_owned();
        let omega: Vector3<f64> = s.fixed_rows::<3>(2).into_owned();
        let (jv, jw) = self.maps(&r);
        let inertia =
            r * Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z)) * r.transpose();
        let v_ball2 = s[0] * s[0] + s[1] * s[1];
        let kinetic = 0.5
            * ((p.m_s + p.i_s / (p.r_s * p.r_s)) * v_ball2
                + p.m_b * (jv * s).norm_squared()
                + omega.dot(&(inertia * omega))
                + p.i_w * (jw * s).norm_squared());
        kinetic + p.m_b * p.g * p.l * r[(2, 2)]
    }

    /// The pose-form state of an Euler-form state of [`BallBot`].
    pub fn from_euler(model: &BallBot, x: &State) -> PoseState {
        let f = Frames::new(x[2], x[3], x[4]);
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            f.world_from_body,
        ));
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let omega = crate::kinematics::body_jacobians(model.kinematics(), &f, model.params().l)
            .angular
            * qd;
        let mut out = PoseState::zeros();
        out[0] = x[0];
        out[1] = x[1];
        out[2] = q.w;
        out[3] = q.i;
        out[4] = q.j;
        out[5] = q.k;
        out[6] = x[5];
        out[7] = x[6];
        out.fixed_rows_mut::<3>(8).copy_from(&omega);
        out
    }

    /// The Euler-form state of a pose-form state. The angles are unwrapped to
    /// lie within π of those of `previous` (so a swinging body's angles stay
    /// continuous); at gimbal lock (ψy = ±90°) the rates are not finite.
    pub fn to_euler(x: &PoseState, previous: &State) -> State {
        let r = Self::world_from_body(x);
        let unwrap = |a: f64, near: f64| {
            let two_pi = 2.0 * std::f64::consts::PI;
            a + two_pi * ((near - a) / two_pi).round()
        };
        let psi_y = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
        let psi_x = unwrap((-r[(2, 1)]).atan2(r[(2, 2)]), previous[2]);
        let psi_z = unwrap(r[(1, 0)].atan2(r[(0, 0)]), previous[4]);
        let f = Frames::new(psi_x, psi_y, psi_z);
        let jw = crate::kinematics::body_jacobians(crate::Kinematics::Physical, &f, 0.0).angular;
        let omega = Vector3::new(x[8], x[9], x[10]);
        let rates = jw
            .fixed_view::<3, 3>(0, 2)
            .into_owned()
            .try_inverse()
            .map_or(Vector3::from_element(f64::NAN), |inv| inv * omega);
        let mut out = State::zeros();
        out[0] = x[0];
        out[1] = x[1];
        out[2] = psi_x;
        out[3] = psi_y;
        out[4] = psi_z;
        out[5] = x[6];
        out[6] = x[7];
        out.fixed_rows_mut::<3>(7).copy_from(&rates);
        out
    }

    /// The tilt of the body's axis from the vertical \[rad\].
    pub fn tilt_rad(x: &PoseState) -> f64 {
        Self::world_from_body(x)[(2, 2)].clamp(-1.0, 1.0).acos()
    }
}

impl Dynamics<11, 3> for PoseBallBot {
    fn derivative(&self, x: &PoseState, u: &Torques) -> PoseState {
        let sd = self.speed_derivative(x, u);
        let q = Quaternion::new(x[2], x[3], x[4], x[5]);
        let w = Quaternion::new(0.0, x[8], x[9], x[10]);
        // q̇ = ½ ω ⊗ q for ω in the world frame.
        let qd = w * q * 0.5;
        let mut out = PoseState::zeros();
        out[0] = x[6];
        out[1] = x[7];
        out[2] = qd.w;
        out[3] = qd.i;
        out[4] = qd.j;
        out[5] = qd.k;
        out.fixed_rows_mut::<5>(6).copy_from(&sd);
        out
    }
}
