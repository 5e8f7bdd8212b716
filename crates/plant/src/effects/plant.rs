//! The physical 3D model in pose form with the effects of [`super`]: a
//! stateful plant stepped at a fixed step, for the simulator.
//!
//! State (17): the pose form's 11 ([`crate::pose_model`]: x_S, y_S, the
//! quaternion, ẋ_S, ẏ_S, ω) followed by the wheel angles φ1..φ3 and the
//! wheel rates φ̇1..φ̇3 relative to the body. A sticking wheel's rate is
//! j_i s (rewritten after every step); a slipping wheel's is its own.
//!
//! The equations: with S the sticking and P the slipping wheels, M0 and
//! rhs0 the ball's and body's terms of [`crate::pose_model::PoseBallBot`]
//! (ball rolling with the effective radius of [`super::deformation`], plus
//! the losses of [`super::losses`]), j_i the wheel rows and b_i = j̇_i s,
//!
//! (M0 + I_w Σ_S j_iᵀ j_i) ṡ = rhs0 + Σ_S j_iᵀ (τ_i − I_w b_i) + Σ_P j_iᵀ λ_i,
//! λ_i = τ_i − I_w (j_i ṡ + b_i) on S, λ_i = r_W μ_k N_i sgn(v_i) on P,
//! I_w φ̈_i = τ_i − λ_i.
//!
//! With every wheel sticking this is the pose form's equation exactly. The
//! normal forces N come from the body's equation (see [`super::contact`]);
//! while a wheel slips they and the kinetic friction depend on each other
//! linearly, and ṡ and N are solved together (an 8×8 system on the stack).
//!
//! A step ([`EffectPlant::step`]): the drive turns the command into the
//! applied torques ([`super::motor_lag`]); each sticking wheel whose demanded
//! tangential force exceeds μ_s N starts to slip (the worst first, then the
//! others re-checked); one RK4 step with the modes held; if a slip reverses
//! within it, the step is split at the reversal (located by linear
//! interpolation), the wheel is stuck again by a plastic impulse there, and
//! the rest of the step integrated.
//!
//! Nothing allocates in a step (the drive's ring buffer is allocated at
//! construction).

use super::PlantEffects;
use super::contact::{WheelMode, kinetic_torque_nm, sticks};
use super::motor_lag::Drive;
use crate::error::ConfigError;
use crate::model3d::{ExternalForce, Torques};
use crate::params::ModelParams;
use crate::pose_model::PoseState;
use crate::spd_solve::solve_spd5;
use nalgebra::{Matrix3, Quaternion, SMatrix, SVector, UnitQuaternion, Vector3};

/// The plant's state: pose form (11), wheel angles (3), wheel rates (3).
pub type EffectState = SVector<f64, 17>;

/// Index of φ1 in [`EffectState`].
pub const WHEEL_ANGLE: usize = 11;
/// Index of φ̇1 in [`EffectState`].
pub const WHEEL_RATE: usize = 14;

/// A slip speed at or below this (in the slip's direction) has ended
/// \[rad/s of the wheel\]: the reversal located by interpolation leaves a
/// residue of the order of the step squared.
const SLIP_ZERO_RAD_S: f64 = 1e-6;

/// The contact forces at the three wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForces {
    /// The force each wheel presses on the ball with, along the contact
    /// radius \[N\] (negative: the wheel would have to pull).
    pub normal_n: Vector3<f64>,
    /// The tangential force of each wheel on the ball along its rim
    /// direction \[N\] (demanded if sticking, kinetic if slipping).
    pub tangential_n: Vector3<f64>,
}

/// One evaluation of the equations.
struct Eval {
    speeds_dot: SVector<f64, 5>,
    wheel_rates: Vector3<f64>,
    wheel_acc: Vector3<f64>,
    forces: ContactForces,
}

/// The pose-form robot with unmodelled effects.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectPlant {
    params: ModelParams,
    effects: PlantEffects,
    wheel_axes_body: [Vector3<f64>; 3],
    rim_body: [Vector3<f64>; 3],
    /// Inverse of [r̂_1 r̂_2 r̂_3] (unit contact radii, body frame).
    contact_inv_body: Matrix3<f64>,
    r_roll: f64,
    floor_load_n: f64,
    dt_s: f64,
    modes: [WheelMode; 3],
    drive: Drive,
    x: EffectState,
    applied: Torques,
}

impl EffectPlant {
    /// The plant with `params` and `effects`, at the pose-form state `x0`
    /// (every wheel rolling, the wheel angles zero), stepped at `dt_s`.
    /// Fails if the effects are out of range, or if the wheels' spin inertia
    /// is zero with slip on.
    pub fn new(
        params: ModelParams,
        effects: &PlantEffects,
        x0: &PoseState,
        dt_s: f64,
    ) -> Result<Self, ConfigError> {
        effects.validate()?;
        super::check_range("dt_s", dt_s, 1e-7, 1.0)?;
        if effects.contact.enabled && !(params.i_w > 0.0 && params.i_w.is_finite()) {
            return Err(ConfigError::Invalid {
                field: "plant.contact.enabled".into(),
                value: "true".into(),
                rule: "a slipping wheel needs a positive spin inertia i_w".into(),
            });
        }
        let floor_load_n = (params.m_s + params.m_b) * params.g;
        let r_roll = effects
            .deformation
            .rolling_radius_m(params.r_s, floor_load_n)?;
        let (sa, ca) = params.alpha_rad.sin_cos();
        let az = crate::torque::wheel_azimuths_rad(params.beta_rad);
        let radial = az.map(|b| Vector3::new(sa * b.cos(), sa * b.sin(), ca));
        let rim_body = az.map(|b| Vector3::new(-b.sin(), b.cos(), 0.0));
        let contact_inv_body = Matrix3::from_columns(&radial)
            .try_inverse()
            .ok_or_else(|| ConfigError::Invalid {
                field: "robot.alpha_deg".into(),
                value: format!("{}", params.alpha_rad.to_degrees()),
                rule: "the contact radii must be independent".into(),
            })?;
        let drive = Drive::new(&effects.motor, dt_s)?;
        let mut plant = Self {
            params,
            effects: *effects,
            wheel_axes_body: crate::torque::wheel_axes_body(
                params.r_s,
                params.alpha_rad,
                params.beta_rad,
            ),
            rim_body,
            contact_inv_body,
            r_roll,
            floor_load_n,
            dt_s,
            modes: [WheelMode::Stick; 3],
            drive,
            x: EffectState::zeros(),
            applied: Torques::zeros(),
        };
        plant.x.fixed_rows_mut::<11>(0).copy_from(x0);
        let rolling = plant.rolling_rates(&plant.x);
        plant.x.fixed_rows_mut::<3>(WHEEL_RATE).copy_from(&rolling);
        Ok(plant)
    }

    /// The effects in use.
    pub fn effects(&self) -> &PlantEffects {
        &self.effects
    }

    /// The full state.
    pub fn state(&self) -> &EffectState {
        &self.x
    }

    /// The pose-form part of the state.
    pub fn pose(&self) -> PoseState {
        self.x.fixed_rows::<11>(0).into_owned()
    }

    /// The wheels' own angles relative to the body \[rad\]: what the encoders
    /// count (with slip, not the ball's rolling).
    pub fn wheel_angles_rad(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(WHEEL_ANGLE).into_owned()
    }

    /// The wheels' rates relative to the body \[rad/s\].
    pub fn wheel_rates_rad_s(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(WHEEL_RATE).into_owned()
    }

    /// Which wheels slip now.
    pub fn slipping(&self) -> [bool; 3] {
        self.modes.map(WheelMode::is_slipping)
    }

    /// The effective rolling radius of the ball \[m\].
    pub fn rolling_radius_m(&self) -> f64 {
        self.r_roll
    }

    /// The torques the drive applied over the last step \[N m\].
    pub fn applied_torque_nm(&self) -> Torques {
        self.applied
    }

    /// Sets the wheels' rates \[rad/s\]: a wheel whose rate differs from the
    /// rolling rate slips from now on (for starting from a slipping state;
    /// without slip on, only the rolling rates are accepted and the others
    /// are ignored).
    pub fn set_wheel_rates(&mut self, rates_rad_s: &Vector3<f64>) {
        let rolling = self.rolling_rates(&self.x);
        for i in 0..3 {
            let diff = rates_rad_s[i] - rolling[i];
            if self.effects.contact.enabled && diff != 0.0 {
                self.modes[i] = WheelMode::Slip {
                    sign: diff.signum(),
                };
                self.x[WHEEL_RATE + i] = rates_rad_s[i];
            }
        }
    }

    /// The contact forces now, were `tau_nm` applied (with the current
    /// modes: a sticking wheel's tangential force is the one it demands).
    pub fn contact_forces(&self, tau_nm: &Torques, push: &ExternalForce) -> ContactForces {
        self.evaluate(&self.x, tau_nm, push, &self.modes).forces
    }

    /// The time derivative of the pose-form part with `tau_nm` applied (for
    /// the sensors' truth: [`crate::sensors::truth::TruthModel::from_pose`]).
    pub fn pose_derivative(&self, tau_nm: &Torques, push: &ExternalForce) -> PoseState {
        self.derivative(&self.x, tau_nm, push, &self.modes)
            .fixed_rows::<11>(0)
            .into_owned()
    }

    /// Total energy \[J\]: the ball's and body's kinetic energy, the wheels'
    /// spin at their own rates, the body's height.
    pub fn energy(&self) -> f64 {
        let p = &self.params;
        let x = &self.x;
        let r = world_from_body(x);
        let omega = Vector3::new(x[8], x[9], x[10]);
        let v_ball = Vector3::new(x[6], x[7], 0.0);
        let ln = r.column(2) * p.l;
        let v_body = v_ball + omega.cross(&ln);
        let inertia =
            r * Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z)) * r.transpose();
        let rates = self.wheel_rates_rad_s();
        let kinetic = 0.5
            * ((p.m_s + p.i_s / (self.r_roll * self.r_roll)) * v_ball.norm_squared()
                + p.m_b * v_body.norm_squared()
                + omega.dot(&(inertia * omega))
                + p.i_w * rates.norm_squared());
        kinetic + p.m_b * p.g * p.l * r[(2, 2)]
    }

    /// Advances one step of `dt_s` with the torque command `command_nm` and
    /// the push `push` held over it.
    pub fn step(&mut self, command_nm: &Torques, push: &ExternalForce) {
        let angles = self.wheel_angles_rad();
        let tau = self.drive.step(command_nm, &angles);
        self.applied = tau;
        if self.effects.contact.enabled {
            self.start_slipping(&tau, push);
        }
        let h = self.dt_s;
        let x0 = self.x;
        let end = self.rk4(&x0, &tau, push, h);
        // A slip that reverses within the step ends there: integrate to the
        // reversal (located by linear interpolation of the slip speeds),
        // stick the wheels, and integrate the rest of the step.
        let rolling0 = self.rolling_rates(&x0);
        let rolling1 = self.rolling_rates(&end);
        let mut frac: f64 = 1.0;
        for i in 0..3 {
            if let WheelMode::Slip { sign } = self.modes[i] {
                let v0 = (x0[WHEEL_RATE + i] - rolling0[i]) * sign;
                let v1 = (end[WHEEL_RATE + i] - rolling1[i]) * sign;
                if v1 <= 0.0 {
                    let f = if v0 > v1 { v0 / (v0 - v1) } else { 0.0 };
                    frac = frac.min(f.clamp(0.0, 1.0));
                }
            }
        }
        if frac < 1.0 {
            self.x = if frac > 0.0 {
                self.rk4(&x0, &tau, push, frac * h)
            } else {
                x0
            };
            self.end_reversed_slips();
            if frac < 1.0 {
                self.x = self.rk4(&self.x, &tau, push, (1.0 - frac) * h);
            }
        } else {
            self.x = end;
        }
        self.end_reversed_slips();
        let rolling = self.rolling_rates(&self.x);
        for i in 0..3 {
            if self.modes[i] == WheelMode::Stick {
                self.x[WHEEL_RATE + i] = rolling[i];
            }
        }
    }

    /// One RK4 step of length `h` with the modes held.
    fn rk4(&self, x: &EffectState, tau: &Torques, push: &ExternalForce, h: f64) -> EffectState {
        let modes = self.modes;
        let k1 = self.derivative(x, tau, push, &modes);
        let k2 = self.derivative(&(x + k1 * (0.5 * h)), tau, push, &modes);
        let k3 = self.derivative(&(x + k2 * (0.5 * h)), tau, push, &modes);
        let k4 = self.derivative(&(x + k3 * h), tau, push, &modes);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }

    /// Sticks every slipping wheel whose slip has reached zero or reversed.
    fn end_reversed_slips(&mut self) {
        let rolling = self.rolling_rates(&self.x);
        for i in 0..3 {
            if let WheelMode::Slip { sign } = self.modes[i]
                && (self.x[WHEEL_RATE + i] - rolling[i]) * sign <= SLIP_ZERO_RAD_S
            {
                self.stick(i);
            }
        }
    }

    /// Sticking wheels that cannot hold start to slip: the one furthest
    /// beyond μ_s N first, then the others re-checked.
    fn start_slipping(&mut self, tau: &Torques, push: &ExternalForce) {
        let mu = self.effects.contact.mu_static;
        for _ in 0..3 {
            let f = self.evaluate(&self.x, tau, push, &self.modes).forces;
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..3 {
                if self.modes[i] != WheelMode::Stick || sticks(mu, f.normal_n[i], f.tangential_n[i])
                {
                    continue;
                }
                let excess = f.tangential_n[i].abs() - mu * f.normal_n[i].max(0.0);
                if worst.is_none_or(|(_, e)| excess > e) {
                    worst = Some((i, excess));
                }
            }
            match worst {
                Some((i, _)) => {
                    let sign = if f.tangential_n[i] >= 0.0 { 1.0 } else { -1.0 };
                    self.modes[i] = WheelMode::Slip { sign };
                }
                None => return,
            }
        }
    }

    /// Sticks wheel `i` to the ball by a perfectly plastic impulse: the
    /// generalized momentum is kept, the rim's slip is removed.
    fn stick(&mut self, i: usize) {
        let p = self.params;
        let r = world_from_body(&self.x);
        let s: SVector<f64, 5> = self.x.fixed_rows::<5>(6).into_owned();
        let (mut m, _) = self.body_terms(&self.x, &r);
        let rows = self.wheel_rows(&r);
        for (k, row) in rows.iter().enumerate() {
            if k != i && self.modes[k] == WheelMode::Stick {
                m += row.transpose() * row * p.i_w;
            }
        }
        let j = rows[i];
        let gap = self.x[WHEEL_RATE + i] - (j * s)[0];
        let Some(minv_jt) = solve_spd5(&m, &j.transpose()) else {
            return;
        };
        let denom = (j * minv_jt)[0] + 1.0 / p.i_w;
        let impulse = -gap / denom;
        let s_new = s - minv_jt * impulse;
        self.x.fixed_rows_mut::<5>(6).copy_from(&s_new);
        self.modes[i] = WheelMode::Stick;
        let rolling = self.rolling_rates(&self.x);
        for k in 0..3 {
            if self.modes[k] == WheelMode::Stick {
                self.x[WHEEL_RATE + k] = rolling[k];
            }
        }
    }

    /// The rolling rates j_i s of every wheel.
    fn rolling_rates(&self, x: &EffectState) -> Vector3<f64> {
        let r = world_from_body(x);
        let s: SVector<f64, 5> = x.fixed_rows::<5>(6).into_owned();
        let rows = self.wheel_rows(&r);
        Vector3::new((rows[0] * s)[0], (rows[1] * s)[0], (rows[2] * s)[0])
    }

    /// The wheel rows j_i (φ̇_i = j_i s when rolling).
    fn wheel_rows(&self, r: &Matrix3<f64>) -> [SMatrix<f64, 1, 5>; 3] {
        let p = &self.params;
        let rr = self.r_roll;
        self.wheel_axes_body.map(|d| {
            let w = r * d / p.r_w;
            SMatrix::<f64, 1, 5>::new(w[1] / rr, -w[0] / rr, -w[0], -w[1], -w[2])
        })
    }

    /// The ball's and body's mass matrix M0 and right-hand side rhs0 (no
    /// wheels, no push, no losses) at the state `x`.
    fn body_terms(
        &self,
        x: &EffectState,
        r: &Matrix3<f64>,
    ) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
        let p = &self.params;
        let omega = Vector3::new(x[8], x[9], x[10]);
        let ln = r.column(2) * p.l;
        let jv = body_linear_map(&ln);
        let inertia =
            r * Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z)) * r.transpose();
        let mut m = jv.transpose() * jv * p.m_b;
        let ball = p.m_s + p.i_s / (self.r_roll * self.r_roll);
        m[(0, 0)] += ball;
        m[(1, 1)] += ball;
        for a in 0..3 {
            for b in 0..3 {
                m[(2 + a, 2 + b)] += inertia[(a, b)];
            }
        }
        let a0 = omega.cross(&omega.cross(&ln));
        let f = Vector3::new(0.0, 0.0, -p.m_b * p.g) - a0 * p.m_b;
        let mut rhs = jv.transpose() * f;
        let gyro = omega.cross(&(inertia * omega));
        for a in 0..3 {
            rhs[2 + a] -= gyro[a];
        }
        (m, rhs)
    }

    fn evaluate(
        &self,
        x: &EffectState,
        tau: &Torques,
        push: &ExternalForce,
        modes: &[WheelMode; 3],
    ) -> Eval {
        let p = &self.params;
        let r = world_from_body(x);
        let s: SVector<f64, 5> = x.fixed_rows::<5>(6).into_owned();
        let omega = Vector3::new(x[8], x[9], x[10]);
        let ln = r.column(2) * p.l;
        let (m0, mut rhs0) = self.body_terms(x, &r);
        if push.force_world_n != Vector3::zeros() {
            let arm = r.column(2) * push.height_m;
            let fe = push.force_world_n;
            rhs0[0] += fe[0];
            rhs0[1] += fe[1];
            let t = arm.cross(&fe);
            for a in 0..3 {
                rhs0[2 + a] += t[a];
            }
        }
        rhs0 += self.effects.losses.generalized_force(&s, self.floor_load_n);
        let rows = self.wheel_rows(&r);
        let omega_s = Vector3::new(-s[1], s[0], 0.0) / self.r_roll;
        let rel = omega_s - omega;
        let mut bias = Vector3::zeros();
        let mut rolling = Vector3::zeros();
        let mut m = m0;
        let mut rhs_stick = rhs0;
        for i in 0..3 {
            let w = r * self.wheel_axes_body[i] / p.r_w;
            bias[i] = omega.cross(&w).dot(&rel);
            rolling[i] = (rows[i] * s)[0];
            if modes[i] == WheelMode::Stick {
                m += rows[i].transpose() * rows[i] * p.i_w;
                rhs_stick += rows[i].transpose() * (tau[i] - p.i_w * bias[i]);
            }
        }
        let any_slip = modes.iter().any(|m| m.is_slipping());
        let ln_jv = body_linear_map(&ln);
        let a0 = omega.cross(&omega.cross(&ln));
        // The normal forces are N = n0 + G ṡ + U λ / r_W (the body's
        // equation, see `super::contact`).
        let rt = r.transpose();
        let g_vec = Vector3::new(0.0, 0.0, -p.m_b * p.g);
        let n0 = -(self.contact_inv_body * (rt * (g_vec + push.force_world_n - a0 * p.m_b)));
        let g_map = self.contact_inv_body * rt * ln_jv * p.m_b;
        let u_map = self.contact_inv_body * Matrix3::from_columns(&self.rim_body) / p.r_w;
        let mut lambda = Vector3::zeros();
        let mut normal;
        let sd;
        if any_slip {
            // Slipping wheels transmit λ_i = c_i N_i (c_i = r_W μ_k σ_i), so
            // ṡ and N solve one linear system:
            // [M, −Σ_P j_iᵀ c_i e_iᵀ; −(G + U B), I − U diag(c)] [ṡ; N] = [rhs; n0 + U α]
            // with λ = α + B ṡ + diag(c) N (α_i = τ_i − I_w b_i, B_i = −I_w j_i on S).
            // A wheel whose normal force comes out negative lifts off and
            // transmits nothing (c_i = 0, solved again).
            let mut c = Vector3::zeros();
            for i in 0..3 {
                if let WheelMode::Slip { sign } = modes[i] {
                    c[i] = kinetic_torque_nm(self.effects.contact.mu_kinetic, 1.0, p.r_w, sign);
                }
            }
            let mut alpha = Vector3::zeros();
            let mut b_map = SMatrix::<f64, 3, 5>::zeros();
            for i in 0..3 {
                if modes[i] == WheelMode::Stick {
                    alpha[i] = tau[i] - p.i_w * bias[i];
                    b_map.set_row(i, &(rows[i] * (-p.i_w)));
                }
            }
            let mut solution = SVector::<f64, 8>::from_element(f64::NAN);
            for _ in 0..3 {
                let mut a = SMatrix::<f64, 8, 8>::zeros();
                a.fixed_view_mut::<5, 5>(0, 0).copy_from(&m);
                for i in 0..3 {
                    a.fixed_view_mut::<5, 1>(0, 5 + i)
                        .copy_from(&(rows[i].transpose() * (-c[i])));
                }
                a.fixed_view_mut::<3, 5>(5, 0)
                    .copy_from(&(-(g_map + u_map * b_map)));
                a.fixed_view_mut::<3, 3>(5, 5)
                    .copy_from(&(Matrix3::identity() - u_map * Matrix3::from_diagonal(&c)));
                let mut rhs = SVector::<f64, 8>::zeros();
                rhs.fixed_rows_mut::<5>(0).copy_from(&rhs_stick);
                rhs.fixed_rows_mut::<3>(5).copy_from(&(n0 + u_map * alpha));
                solution = a
                    .lu()
                    .solve(&rhs)
                    .unwrap_or(SVector::<f64, 8>::from_element(f64::NAN));
                let mut lifted = false;
                for i in 0..3 {
                    if c[i] != 0.0 && solution[5 + i] < 0.0 {
                        c[i] = 0.0;
                        lifted = true;
                    }
                }
                if !lifted {
                    break;
                }
            }
            sd = solution.fixed_rows::<5>(0).into_owned();
            normal = solution.fixed_rows::<3>(5).into_owned();
            lambda = alpha + b_map * sd + Matrix3::from_diagonal(&c) * normal;
        } else {
            sd = solve_spd5(&m, &rhs_stick).unwrap_or(SVector::<f64, 5>::from_element(f64::NAN));
            for i in 0..3 {
                lambda[i] = tau[i] - p.i_w * ((rows[i] * sd)[0] + bias[i]);
            }
            normal = n0 + g_map * sd + u_map * lambda;
        }
        if !normal.iter().all(|v| v.is_finite()) {
            normal = Vector3::from_element(f64::NAN);
        }
        let mut wheel_rates = rolling;
        let mut wheel_acc = Vector3::zeros();
        for i in 0..3 {
            match modes[i] {
                WheelMode::Stick => wheel_acc[i] = (rows[i] * sd)[0] + bias[i],
                WheelMode::Slip { .. } => {
                    wheel_rates[i] = x[WHEEL_RATE + i];
                    wheel_acc[i] = (tau[i] - lambda[i]) / p.i_w;
                }
            }
        }
        Eval {
            speeds_dot: sd,
            wheel_rates,
            wheel_acc,
            forces: ContactForces {
                normal_n: normal,
                tangential_n: lambda / p.r_w,
            },
        }
    }

    fn derivative(
        &self,
        x: &EffectState,
        tau: &Torques,
        push: &ExternalForce,
        modes: &[WheelMode; 3],
    ) -> EffectState {
        let e = self.evaluate(x, tau, push, modes);
        let q = Quaternion::new(x[2], x[3], x[4], x[5]);
        let w = Quaternion::new(0.0, x[8], x[9], x[10]);
        let qd = w * q * 0.5;
        let mut out = EffectState::zeros();
        out[0] = x[6];
        out[1] = x[7];
        out[2] = qd.w;
        out[3] = qd.i;
        out[4] = qd.j;
        out[5] = qd.k;
        out.fixed_rows_mut::<5>(6).copy_from(&e.speeds_dot);
        out.fixed_rows_mut::<3>(WHEEL_ANGLE)
            .copy_from(&e.wheel_rates);
        out.fixed_rows_mut::<3>(WHEEL_RATE).copy_from(&e.wheel_acc);
        out
    }
}

fn world_from_body(x: &EffectState) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(x[2], x[3], x[4], x[5]))
        .to_rotation_matrix()
        .into_inner()
}

/// The body's centre-of-mass map J_v = [e_x, e_y, −[l n]×] in the speeds s.
fn body_linear_map(ln: &Vector3<f64>) -> SMatrix<f64, 3, 5> {
    SMatrix::<f64, 3, 5>::new(
        1.0, 0.0, 0.0, ln[2], -ln[1], //
        0.0, 1.0, -ln[2], 0.0, ln[0], //
        0.0, 0.0, ln[1], -ln[0], 0.0,
    )
}
