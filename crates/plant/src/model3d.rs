//! The full nonlinear 3D model of chapter 3: q = [x_S, y_S, ψx, ψy, ψz],
//! inputs the three wheel torques τ1..τ3 \[N m\].
//!
//! # How the equations are formed
//!
//! The wheel rates φ̇ = J_φ(q) q̇ (Eq. 3.24) are a non-integrable constraint:
//! there is no φ(q) whose derivative they are. Substituting them into the
//! kinetic energy and applying Lagrange's equations, as Sec. 3.6 does, adds
//! the spurious gyroscopic term I_w (J̇_φᵀ − (∂(J_φ q̇)/∂q)ᵀ) φ̇. bbr instead
//! uses projected Newton-Euler (Kane's method): each body's velocities are
//! linear in q̇, v_k = J_k(q) q̇, and
//!
//! M(q) = Σ_k J_kᵀ M_k J_k,
//! M(q) q̈ = J_φᵀ τ − Σ_k J_kᵀ (M_k J̇_k q̇ + [ω_k × I_k ω_k; 0]) − ∂V/∂q,
//!
//! with the ball (rolling, not spinning about the vertical), the body, and the
//! three wheels' spin (I_w = I_OW + k² I_M each, Eq. 3.40). This is what the
//! Lagrange-d'Alembert equations give when the wheel angles are kept as
//! coordinates and the constraint enters with multipliers; the integration
//! test `tests/plant_3d.rs` checks it that way, against Lagrange's equations of
//! the ball and body (where Lagrange is valid) plus the wheels' constraint
//! forces, and shows that the Sec. 3.6 substitution differs from it.
//!
//! With [`Kinematics::Thesis`] the model is the thesis's, formed as the
//! thesis forms it: Lagrange's equations of the kinetic energy built from
//! the printed kinematics (Eq. 3.17-3.18) with the wheel rates substituted
//! (Sec. 3.6). That is the Kane form above plus the velocity-product terms
//! of the maps that are not derivatives of a position
//! ([`crate::thesis_lagrange`]); `tests/thesis_lagrange.rs` of this crate
//! checks it against an independent Lagrangian derivation at random states
//! (erratum E24).
//!
//! The wheel geometry is Eq. 3.21-3.23 with the azimuths β_i = β + (0, +2π/3,
//! −2π/3): contact points r_Wi = r_S [sin α cos β_i, sin α sin β_i, cos α],
//! rim directions u_Wi = [−sin β_i, cos β_i, 0], and
//! φ̇_i = ((ω_S − ω_B)_body × r_Wi)·u_Wi / r_W. The ball's angular velocity
//! in the world is ω_S = [−ẏ_S, ẋ_S, 0]/r_S (rolling without slip; the
//! printed Eq. 3.14 has the opposite sign).

use crate::kinematics::{Frames, Kinematics, body_bias, body_jacobians};
use crate::params::ModelParams;
use crate::rk4::Dynamics;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Generalized coordinates q = [x_S, y_S, ψx, ψy, ψz] (m, m, rad, rad, rad).
pub type Coords = SVector<f64, 5>;
/// The state x = [q, q̇].
pub type State = SVector<f64, 10>;
/// The wheel torques τ1..τ3 \[N m\].
pub type Torques = SVector<f64, 3>;

/// Names of the state's components, in order, as in CSV headers.
pub const STATE_NAMES: [&str; 10] = [
    "x_s", "y_s", "psi_x", "psi_y", "psi_z", "dx_s", "dy_s", "dpsi_x", "dpsi_y", "dpsi_z",
];

/// A force on the body from outside (a push), at a height on the body's
/// axis above the ball's centre.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalForce {
    /// The force in the world frame \[N\].
    pub force_world_n: Vector3<f64>,
    /// Where it acts: this far along the body's axis from the ball's centre \[m\].
    pub height_m: f64,
}

/// The nonlinear 3D ball-balancing robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallBot {
    params: ModelParams,
    kinematics: Kinematics,
    /// r_Wi × u_Wi in the body frame, one per wheel \[m\].
    wheel_axes_body: [Vector3<f64>; 3],
    external: ExternalForce,
}

/// Everything the equations need at one configuration.
struct Terms {
    frames: Frames,
    body_angular: SMatrix<f64, 3, 5>,
    body_linear: SMatrix<f64, 3, 5>,
    wheel: SMatrix<f64, 3, 5>,
    inertia_world: Matrix3<f64>,
}

impl BallBot {
    /// The model with the given parameters and kinematics.
    pub fn new(params: ModelParams, kinematics: Kinematics) -> Self {
        let axes = crate::torque::wheel_axes_body(params.r_s, params.alpha_rad, params.beta_rad);
        Self {
            params,
            kinematics,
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

    /// The kinematics in use.
    pub fn kinematics(&self) -> Kinematics {
        self.kinematics
    }

    /// The ball's angular velocity map: ω_S = J q̇, constant (rolling
    /// without slip, no spin about the vertical).
    fn ball_angular(&self) -> SMatrix<f64, 3, 5> {
        let mut j = SMatrix::<f64, 3, 5>::zeros();
        j[(1, 0)] = 1.0 / self.params.r_s;
        j[(0, 1)] = -1.0 / self.params.r_s;
        j
    }

    fn terms(&self, q: &Coords) -> Terms {
        let p = &self.params;
        let frames = Frames::new(q[2], q[3], q[4]);
        let body = body_jacobians(self.kinematics, &frames, p.l);
        let rel = self.ball_angular() - body.angular;
        let mut wheel = SMatrix::<f64, 3, 5>::zeros();
        for (i, d) in self.wheel_axes_body.iter().enumerate() {
            let axis = frames.world_from_body * d / p.r_w;
            wheel.set_row(i, &(axis.transpose() * rel));
        }
        let r = frames.world_from_body;
        let inertia_world =
            r * Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z)) * r.transpose();
        Terms {
            frames,
            body_angular: body.angular,
            body_linear: body.linear,
            wheel,
            inertia_world,
        }
    }

    fn mass_from_terms(&self, t: &Terms) -> SMatrix<f64, 5, 5> {
        let p = &self.params;
        let mut m = t.body_linear.transpose() * t.body_linear * p.m_b
            + t.body_angular.transpose() * t.inertia_world * t.body_angular
            + t.wheel.transpose() * t.wheel * p.i_w;
        let ball = p.m_s + p.i_s / (p.r_s * p.r_s);
        m[(0, 0)] += ball;
        m[(1, 1)] += ball;
        m
    }

    /// The mass matrix M(q) (5×5, symmetric positive definite for physical parameters).
    pub fn mass_matrix(&self, q: &Coords) -> SMatrix<f64, 5, 5> {
        self.mass_from_terms(&self.terms(q))
    }

    /// The wheel Jacobian: φ̇ = J(q) q̇ \[rad/s per unit q̇\] (Eq. 3.24, 3.41).
    pub fn wheel_jacobian(&self, q: &Coords) -> SMatrix<f64, 3, 5> {
        self.terms(q).wheel
    }

    /// The wheel rates φ̇1..φ̇3 \[rad/s\] relative to the body.
    pub fn wheel_rates(&self, x: &State) -> Vector3<f64> {
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        self.terms(&q).wheel * qd
    }

    /// ∂V/∂q, V = m_B g l n_z (Eq. 3.39).
    fn gravity_gradient(&self, q: &Coords) -> Coords {
        let p = &self.params;
        let mgl = p.m_b * p.g * p.l;
        let (sx, cx) = q[2].sin_cos();
        let (sy, cy) = q[3].sin_cos();
        Coords::new(0.0, 0.0, -mgl * cy * sx, -mgl * sy * cx, 0.0)
    }

    /// q̈ for state `x` and wheel torques `tau_nm`. Returns NaNs (never
    /// panics) if the mass matrix is not positive definite, which happens only
    /// for unphysical parameters.
    pub fn accelerations(&self, x: &State, tau_nm: &Torques) -> Coords {
        let p = &self.params;
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let t = self.terms(&q);
        let m = self.mass_from_terms(&t);
        let omega = t.body_angular * qd;
        let (alpha0, a0) = body_bias(self.kinematics, &t.frames, p.l, &qd);
        // The wheels' rate derivative with q̈ = 0.
        let rel = self.ball_angular() * qd - omega;
        let mut wheel_bias = Vector3::zeros();
        for (i, d) in self.wheel_axes_body.iter().enumerate() {
            let axis = t.frames.world_from_body * d / p.r_w;
            wheel_bias[i] = omega.cross(&axis).dot(&rel) - axis.dot(&alpha0);
        }
        let iw = t.inertia_world;
        let h = t.body_linear.transpose() * a0 * p.m_b
            + t.body_angular.transpose() * (iw * alpha0 + omega.cross(&(iw * omega)))
            + t.wheel.transpose() * wheel_bias * p.i_w
            + self.gravity_gradient(&q);
        let mut rhs = t.wheel.transpose() * tau_nm - h;
        if self.kinematics == Kinematics::Thesis {
            // Lagrange's equations of the substituted kinetic energy, as
            // Sec. 3.6 forms them: the velocity-product terms of the maps
            // that are not derivatives of a position (see `thesis_lagrange`).
            let extra = crate::thesis_lagrange::lagrange_minus_kane(
                &t.frames,
                p.l,
                &qd,
                &(t.body_linear * qd),
                p.m_b,
                &self.wheel_axes_body,
                &self.ball_angular(),
                p.r_w,
                p.i_w,
            );
            rhs -= extra;
        }
        if self.external.force_world_n != Vector3::zeros() {
            // Generalized force of a push: J_pointᵀ F with the point's
            // physical velocity map (whatever the kinematics).
            let point = body_jacobians(Kinematics::Physical, &t.frames, self.external.height_m);
            rhs += point.linear.transpose() * self.external.force_world_n;
        }
        crate::spd_solve::solve_spd5(&m, &rhs).unwrap_or(Coords::from_element(f64::NAN))
    }

    /// The body's centre of mass in the world \[m\].
    pub fn body_com(&self, q: &Coords) -> Vector3<f64> {
        let f = Frames::new(q[2], q[3], q[4]);
        Vector3::new(q[0], q[1], 0.0) + f.n * self.params.l
    }

    /// Kinetic energy \[J\], from each body's velocities: the ball's
    /// translation and rolling, the body's translation and rotation, the
    /// wheels' spin.
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        let p = &self.params;
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let t = self.terms(&q);
        let v_ball = Vector3::new(qd[0], qd[1], 0.0);
        let w_ball = self.ball_angular() * qd;
        let v_body = t.body_linear * qd;
        let w_body = t.body_angular * qd;
        let phid = t.wheel * qd;
        0.5 * (p.m_s * v_ball.norm_squared()
            + p.i_s * w_ball.norm_squared()
            + p.m_b * v_body.norm_squared()
            + w_body.dot(&(t.inertia_world * w_body))
            + p.i_w * phid.norm_squared())
    }

    /// Potential energy m_B g z_B \[J\] (Eq. 3.39).
    pub fn potential_energy(&self, q: &Coords) -> f64 {
        self.params.m_b * self.params.g * self.body_com(q)[2]
    }

    /// Total energy \[J\].
    pub fn energy(&self, x: &State) -> f64 {
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        self.kinetic_energy(x) + self.potential_energy(&q)
    }
}

impl Dynamics<10, 3> for BallBot {
    fn derivative(&self, x: &State, u: &Torques) -> State {
        let qdd = self.accelerations(x, u);
        let mut xd = State::zeros();
        xd.fixed_rows_mut::<5>(0).copy_from(&x.fixed_rows::<5>(5));
        xd.fixed_rows_mut::<5>(5).copy_from(&qdd);
        xd
    }
}
