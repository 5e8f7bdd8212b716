//! The planner's QP as data (the module documentation's problem), built once
//! from the model and the settings and handed to either solver: the
//! discretized planar model, the weights, the bounds and the slacks'
//! penalties.

use super::{MpcError, MpcModel, MpcSettings, PLANAR_STATES, PlanarState, ReferencePreview};
use crate::lti::discretize::zoh;
use crate::riccati::solve_dare;
use nalgebra::{DMatrix, SMatrix, SVector};

/// Planar states.
pub(crate) const NX: usize = 8;
/// Planar inputs (τx, τy).
pub(crate) const NU: usize = 2;
/// Indices of ψx, ψy and of ẋ, ẏ in the planar state.
pub(crate) const TILT: [usize; 2] = [2, 3];
pub(crate) const SPEED: [usize; 2] = [4, 5];
/// The terminal set's equalities: ψx, ψy, ψ̇x, ψ̇y of x_N are zero.
pub(crate) const TERMINAL: [usize; 4] = [2, 3, 6, 7];
/// The exact (linear) penalty on a bound's slack, per unit of the slack
/// relative to the bound: large enough that the slack stays zero whenever
/// the bounds can be met.
const SLACK_LINEAR: f64 = 1e8;
/// The terminal set's speed bound is this fraction below the speed limit:
/// braking (leaning back) first speeds the ball up (the non-minimum-phase
/// zero), so a plan that ends at the limit could only cruise on.
const TERMINAL_SPEED_MARGIN: f64 = 0.05;
/// The quadratic penalty on a bound's relative slack.
const SLACK_QUADRATIC: f64 = 1e5;

pub(crate) type StateVec = SVector<f64, NX>;
pub(crate) type InputVec = SVector<f64, NU>;

/// The QP: minimize Σ_{k=1}^{N−1} ½(x_k − r_k)ᵀQ(x_k − r_k) + ½(x_N − r_N)ᵀP(x_N − r_N)
/// plus Σ_k ½ r u_kᵀu_k and Σ_{k,c} (½ slack_quadratic\[c\] ε_{c,k}² +
/// slack_linear\[c\] ε_{c,k}) under the module documentation's constraints
/// (the ½ on every term: clarabel's ½ zᵀPz convention).
#[derive(Debug, Clone)]
pub(crate) struct MpcQp {
    /// Steps N.
    pub n: usize,
    /// The ZOH model x_{k+1} = A x_k + B u_k.
    pub a_d: SMatrix<f64, NX, NX>,
    pub b_d: SMatrix<f64, NX, NU>,
    /// Q's diagonal (Bryson).
    pub q_diag: [f64; NX],
    /// R = r I.
    pub r: f64,
    /// The terminal weight P (the DARE's solution, symmetric).
    pub p_terminal: SMatrix<f64, NX, NX>,
    /// The wheels' shares of (τx, τy): wheel i's torque is row i · u.
    pub wheel_from_planar: SMatrix<f64, 3, NU>,
    /// The plan's wheel-torque bound \[N m\].
    pub torque_limit_nm: f64,
    /// The tilt bound \[rad\].
    pub tilt_limit_rad: f64,
    /// The speed bound \[m/s\] (k < N).
    pub speed_limit_m_s: f64,
    /// The terminal set's speed bound \[m/s\] (k = N).
    pub terminal_speed_m_s: f64,
    /// The slacks' linear penalty per unit of slack, (tilt, speed).
    pub slack_linear: [f64; 2],
    /// The slacks' quadratic penalty (the Hessian's entry), (tilt, speed).
    pub slack_quadratic: [f64; 2],
}

impl MpcQp {
    /// The QP for `model` (continuous time, discretized with a zero-order
    /// hold at `settings.step_s`); `settings` must be valid.
    pub fn new(model: &MpcModel, settings: &MpcSettings) -> Result<Self, MpcError> {
        if !(model.a.iter().all(|v| v.is_finite())
            && model.b_virtual.iter().all(|v| v.is_finite())
            && model.wheel_from_virtual.iter().all(|v| v.is_finite()))
        {
            return Err(MpcError::Model("non-finite entries"));
        }
        // The planar states must not depend on yaw (ψz, ψ̇z) nor on τz.
        let scale = model.a.abs().max().max(model.b_virtual.abs().max());
        for &i in &PLANAR_STATES {
            if model.a[(i, 4)].abs() > 1e-9 * scale
                || model.a[(i, 9)].abs() > 1e-9 * scale
                || model.b_virtual[(i, 2)].abs() > 1e-9 * scale
            {
                return Err(MpcError::Model("the planar states couple to yaw"));
            }
        }
        let a = DMatrix::from_fn(NX, NX, |i, j| model.a[(PLANAR_STATES[i], PLANAR_STATES[j])]);
        let b = DMatrix::from_fn(NX, NU, |i, j| model.b_virtual[(PLANAR_STATES[i], j)]);
        let (a_d, b_d) = zoh(&a, &b, settings.step_s)?;
        let w = &settings.weights;
        let inv2 = |e: f64| 1.0 / (e * e);
        let q_diag = [
            inv2(w.position_m),
            inv2(w.position_m),
            inv2(w.tilt_rad),
            inv2(w.tilt_rad),
            inv2(w.velocity_m_s),
            inv2(w.velocity_m_s),
            inv2(w.tilt_rate_rad_s),
            inv2(w.tilt_rate_rad_s),
        ];
        let r = inv2(w.torque_nm);
        let q_mat = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&q_diag));
        let r_mat = DMatrix::from_diagonal_element(NU, NU, r);
        let dare = solve_dare(&a_d, &b_d, &q_mat, &r_mat)?;
        let p_terminal =
            SMatrix::<f64, NX, NX>::from_fn(|i, j| 0.5 * (dare.p[(i, j)] + dare.p[(j, i)]));
        let limits = [settings.tilt_limit_rad, settings.speed_limit_m_s];
        Ok(Self {
            n: settings.horizon_steps,
            a_d: SMatrix::from_fn(|i, j| a_d[(i, j)]),
            b_d: SMatrix::from_fn(|i, j| b_d[(i, j)]),
            q_diag,
            r,
            p_terminal,
            wheel_from_planar: SMatrix::from_fn(|i, j| model.wheel_from_virtual[(i, j)]),
            torque_limit_nm: settings.planned_torque_limit_nm(),
            tilt_limit_rad: settings.tilt_limit_rad,
            speed_limit_m_s: settings.speed_limit_m_s,
            terminal_speed_m_s: settings.speed_limit_m_s * (1.0 - TERMINAL_SPEED_MARGIN),
            slack_linear: limits.map(|l| SLACK_LINEAR / l),
            slack_quadratic: limits.map(|l| 2.0 * SLACK_QUADRATIC / (l * l)),
        })
    }

    /// The speed bound of x_k (k = 1..=N).
    pub fn speed_bound_m_s(&self, k: usize) -> f64 {
        if k == self.n {
            self.terminal_speed_m_s
        } else {
            self.speed_limit_m_s
        }
    }

    /// The reference state r_k of x_k (k = 1..=N) from the preview.
    pub fn reference(preview: &ReferencePreview, k: usize) -> PlanarState {
        let p = preview.position_m[k - 1];
        let v = preview.velocity_m_s[k - 1];
        [p[0], p[1], 0.0, 0.0, v[0], v[1], 0.0, 0.0]
    }

    /// The linear cost term of x_k: −W r_k (W = Q, or P at k = N).
    pub fn state_linear_cost(&self, preview: &ReferencePreview, k: usize) -> StateVec {
        let r = StateVec::from(Self::reference(preview, k));
        if k < self.n {
            StateVec::from_fn(|j, _| -self.q_diag[j] * r[j])
        } else {
            -(self.p_terminal * r)
        }
    }
}
