//! Model-predictive position control (issue 9): a linear MPC on the
//! discretized planar model of the robot, whose plan the 200 Hz loop tracks
//! with the LQR. The QP is solved by clarabel ([`MpcSolverKind::Clarabel`],
//! the default and the reference) or by bbr's own Riccati interior-point
//! method (issue 18, [`MpcSolverKind::Riccati`]: O(N), no allocation in a
//! solve, warm started; not yet as accurate as issue 18 asks).
//!
//! # The model
//!
//! The planner works on the **planar** part of the linearization: the eight
//! states (x_S, y_S, ψx, ψy, ẋ_S, ẏ_S, ψ̇x, ψ̇y) ([`PLANAR_STATES`]) driven
//! by the virtual torques (τx, τy). At the upright equilibrium the yaw
//! states and τz are decoupled from them (Sec. 4.4.1), so nothing is lost in
//! the dynamics; yaw is left to the tracking LQR. The plan is made in the
//! world frame with the heading taken as zero (the LQR holds it there).
//!
//! # The QP
//!
//! Sparse (states and inputs are both decision variables), with the
//! zero-order-hold model x_{k+1} = A x_k + B u_k at the step `step_s`:
//!
//! ```text
//!   minimize   Σ_{k=1}^{N−1} (x_k − r_k)ᵀ Q (x_k − r_k) + (x_N − r_N)ᵀ P (x_N − r_N) + Σ_{k=0}^{N−1} u_kᵀ R u_k
//!   subject to x_{k+1} = A x_k + B u_k,  x_0 the estimate,
//!              |M_i1 τx_k + M_i2 τy_k| ≤ τ_max − margin   (each wheel i, k = 0..N−1),
//!              ‖(ψx_k, ψy_k)‖ ≤ ψ_max + ε_k,  ‖(ẋ_k, ẏ_k)‖ ≤ v_max + ε'_k  (k = 1..N),
//!              ψ_N = 0, ψ̇_N = 0, ‖(ẋ_N, ẏ_N)‖ ≤ 0.95 v_max + ε'_N   (the terminal set).
//! ```
//!
//! The terminal set (upright and still at the horizon's end, rolling on at
//! a speed 5% within the bound) is invariant with u = 0, so a plan shifted by
//! a step stays feasible: the bounds cannot trap a later plan. Without it
//! the non-minimum-phase zero does: to brake, the body leans back, and to
//! lean back the wheels first push the ball on, faster; a ball at the speed
//! limit could only cruise on past its goal. The 5% leave room for that. The tilt and speed bounds are
//! softened with slacks ε ≥ 0 under an exact (linear, 10⁸ per unit of the
//! bound) and a quadratic penalty, so that a start outside them (a push, a
//! model error) still gives a plan that returns within them as fast as it
//! can; with a feasible start the slacks stay zero.
//!
//! Q and R are Bryson weights (1/e_max²), P the solution of the DARE for
//! (A, B, Q, R) (the infinite-horizon cost-to-go, so that the unconstrained
//! tail is the LQR's). r_k is the previewed reference: position and velocity
//! at t₀ + k·step, zero tilt.
//!
//! The wheel-torque limit couples the two planes: wheel i's torque is
//! M_i1 τx + M_i2 τy + M_i3 τz (M the decoupling matrix), and the bound is
//! applied to the planes' part jointly, with a margin left for τz and for
//! the tracking LQR's corrections. The tilt and speed bounds are on the
//! norms (second-order cones): the body's tilt from upright and the ball's
//! speed, not per plane.
//!
//! The terminal set is hard: a start from which the body cannot be brought
//! upright within the horizon (and the torque bound) makes the QP
//! infeasible and the solve fails; the loop then falls back to the LQR.
//!
//! # The solvers
//!
//! Both solve this QP as it stands, the tilt and speed bounds as
//! second-order cones (no polytopic approximation, so no conservatism), to
//! `tolerance`. A solve stopped by `max_iterations` (or clarabel's
//! `time_limit_s`) is [`MpcError::Capped`]: no plan, and counted by the
//! planner ([`MpcPlanner::counts`]). The Riccati solver
//! (`riccati_ipm`) is a primal-dual interior-point method whose Newton
//! steps are solved by a Riccati recursion over the horizon's stages;
//! clarabel (`clarabel_qp`) solves the sparse form.

mod clarabel_qp;
mod cones;
mod planner;
mod qp;
mod riccati_ipm;

pub use planner::{MpcPlanner, MpcSolveCounts};

use crate::control::StateVector;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The most steps a plan can hold (a 2.56 s horizon at 20 ms).
pub const MAX_HORIZON: usize = 128;

/// Which solver solves the planner's QP.
///
/// Both solve the same QP (the module documentation's, second-order cones
/// and all) to the same tolerance; `tests/mpc_agreement.rs` holds them to
/// each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MpcSolverKind {
    /// bbr's own: a primal-dual interior-point method whose Newton steps are
    /// solved by a Riccati recursion over the horizon (O(N)), on fixed-size
    /// blocks allocated at construction, warm-started from the previous plan
    /// shifted by a step. Allocates nothing while it solves, and a solve
    /// can be spread over calls (the loop's ticks). The default.
    #[default]
    Riccati,
    /// clarabel on the sparse QP (the reference; allocates while it solves).
    Clarabel,
}

/// Indices of the planar states in the 10-state vector: x_S, y_S, ψx, ψy,
/// ẋ_S, ẏ_S, ψ̇x, ψ̇y.
pub const PLANAR_STATES: [usize; 8] = [0, 1, 2, 3, 5, 6, 7, 8];

/// A planar state (order of [`PLANAR_STATES`]; m, rad, m/s, rad/s).
pub type PlanarState = [f64; 8];

/// The cost's weights as Bryson maxima: each error is weighted by
/// 1/e_max² (and each virtual torque by 1/τ_max²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcWeights {
    /// Position error \[m\].
    pub position_m: f64,
    /// Velocity error \[m/s\].
    pub velocity_m_s: f64,
    /// Tilt (ψx, ψy) \[rad\].
    pub tilt_rad: f64,
    /// Tilt rate \[rad/s\].
    pub tilt_rate_rad_s: f64,
    /// Virtual torque (τx, τy) \[N m\].
    pub torque_nm: f64,
}

impl Default for MpcWeights {
    fn default() -> Self {
        Self {
            position_m: 0.05,
            velocity_m_s: 0.5,
            tilt_rad: 10f64.to_radians(),
            tilt_rate_rad_s: 2.0,
            torque_nm: 1.0,
        }
    }
}

/// The planner's settings (see [`MpcSettings::builder`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcSettings {
    /// The QP solver.
    pub solver: MpcSolverKind,
    /// Steps in the horizon, 1..=[`MAX_HORIZON`].
    pub horizon_steps: usize,
    /// The model's step \[s\].
    pub step_s: f64,
    /// The cost's weights.
    pub weights: MpcWeights,
    /// Largest tilt from upright, ‖(ψx, ψy)‖ \[rad\].
    pub tilt_limit_rad: f64,
    /// Largest ball speed, ‖(ẋ, ẏ)‖ \[m/s\].
    pub speed_limit_m_s: f64,
    /// The motors' torque limit \[N m\].
    pub torque_limit_nm: f64,
    /// Part of the torque limit left to τz and the tracking LQR \[N m\]
    /// (the plan's wheel torques stay within `torque_limit_nm − torque_margin_nm`).
    pub torque_margin_nm: f64,
    /// The interior-point solver's iteration limit.
    pub max_iterations: u32,
    /// The solver's time limit per solve \[s\] (`f64::INFINITY`: none, the
    /// iteration limit still bounds a solve; for deterministic simulation).
    /// clarabel's only: the Riccati solver reads no clock (bbr-core does no
    /// I/O); its iteration limit bounds it.
    pub time_limit_s: f64,
    /// The solver's gap and feasibility tolerance (relative and absolute).
    pub tolerance: f64,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            solver: MpcSolverKind::default(),
            horizon_steps: 50,
            step_s: 0.02,
            weights: MpcWeights::default(),
            tilt_limit_rad: 10f64.to_radians(),
            speed_limit_m_s: 1.0,
            torque_limit_nm: 3.75,
            torque_margin_nm: 0.5,
            max_iterations: 50,
            time_limit_s: 0.1,
            tolerance: 1e-8,
        }
    }
}

/// A setting the planner cannot use.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("{field} = {value}: {rule}")]
pub struct MpcSettingsError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// The rule it breaks.
    pub rule: &'static str,
}

impl MpcSettings {
    /// A builder starting from the defaults.
    pub fn builder() -> MpcSettingsBuilder {
        MpcSettingsBuilder {
            settings: Self::default(),
        }
    }

    /// The plan's wheel-torque bound \[N m\].
    pub fn planned_torque_limit_nm(&self) -> f64 {
        self.torque_limit_nm - self.torque_margin_nm
    }

    /// The horizon's length \[s\].
    pub fn horizon_s(&self) -> f64 {
        self.horizon_steps as f64 * self.step_s
    }

    /// Checks every setting; the error names the first bad one.
    pub fn validate(&self) -> Result<(), MpcSettingsError> {
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(MpcSettingsError {
                    field,
                    value,
                    rule: "must be positive and finite",
                })
            }
        };
        if self.horizon_steps == 0 || self.horizon_steps > MAX_HORIZON {
            return Err(MpcSettingsError {
                field: "horizon_steps",
                value: self.horizon_steps as f64,
                rule: "must be in 1..=128",
            });
        }
        positive("step_s", self.step_s)?;
        let w = &self.weights;
        positive("weights.position_m", w.position_m)?;
        positive("weights.velocity_m_s", w.velocity_m_s)?;
        positive("weights.tilt_rad", w.tilt_rad)?;
        positive("weights.tilt_rate_rad_s", w.tilt_rate_rad_s)?;
        positive("weights.torque_nm", w.torque_nm)?;
        positive("tilt_limit_rad", self.tilt_limit_rad)?;
        if self.tilt_limit_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(MpcSettingsError {
                field: "tilt_limit_rad",
                value: self.tilt_limit_rad,
                rule: "must be below 90 degrees",
            });
        }
        positive("speed_limit_m_s", self.speed_limit_m_s)?;
        positive("torque_limit_nm", self.torque_limit_nm)?;
        if !(self.torque_margin_nm.is_finite()
            && self.torque_margin_nm >= 0.0
            && self.torque_margin_nm < self.torque_limit_nm)
        {
            return Err(MpcSettingsError {
                field: "torque_margin_nm",
                value: self.torque_margin_nm,
                rule: "must be at least 0 and below torque_limit_nm",
            });
        }
        if self.max_iterations == 0 {
            return Err(MpcSettingsError {
                field: "max_iterations",
                value: 0.0,
                rule: "must be at least 1",
            });
        }
        // Infinite: none (the iteration limit still bounds a solve), for
        // simulations that must not depend on the machine's speed.
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(MpcSettingsError {
                field: "time_limit_s",
                value: self.time_limit_s,
                rule: "must be positive (or infinite: none)",
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1e-2) {
            return Err(MpcSettingsError {
                field: "tolerance",
                value: self.tolerance,
                rule: "must be in (0, 0.01)",
            });
        }
        Ok(())
    }
}

/// Builds [`MpcSettings`], checked by [`build`](Self::build).
#[derive(Debug, Clone, Copy)]
pub struct MpcSettingsBuilder {
    settings: MpcSettings,
}

macro_rules! setter {
    ($name:ident, $t:ty, $doc:literal) => {
        #[doc = $doc]
        pub fn $name(mut self, v: $t) -> Self {
            self.settings.$name = v;
            self
        }
    };
}

impl MpcSettingsBuilder {
    setter!(solver, MpcSolverKind, "The QP solver.");
    setter!(horizon_steps, usize, "Steps in the horizon.");
    setter!(step_s, f64, "The model's step \\[s\\].");
    setter!(weights, MpcWeights, "The cost's weights.");
    setter!(tilt_limit_rad, f64, "The tilt limit \\[rad\\].");
    setter!(speed_limit_m_s, f64, "The speed limit \\[m/s\\].");
    setter!(torque_limit_nm, f64, "The wheel-torque limit \\[N m\\].");
    setter!(
        torque_margin_nm,
        f64,
        "The torque left to yaw and tracking \\[N m\\]."
    );
    setter!(max_iterations, u32, "The solver's iteration limit.");
    setter!(time_limit_s, f64, "The solver's time limit \\[s\\].");
    setter!(tolerance, f64, "The solver's tolerance.");

    /// The settings, or the first that is unusable.
    pub fn build(self) -> Result<MpcSettings, MpcSettingsError> {
        self.settings.validate()?;
        Ok(self.settings)
    }
}

/// The reference over the horizon: sample k (0-based) is the reference at
/// t₀ + (k + 1)·step, for the planned state x_{k+1}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePreview {
    /// Samples in use.
    pub len: usize,
    /// Positions (x, y) \[m\].
    pub position_m: [[f64; 2]; MAX_HORIZON],
    /// Velocities (x, y) \[m/s\].
    pub velocity_m_s: [[f64; 2]; MAX_HORIZON],
}

impl Default for ReferencePreview {
    fn default() -> Self {
        Self {
            len: 0,
            position_m: [[0.0; 2]; MAX_HORIZON],
            velocity_m_s: [[0.0; 2]; MAX_HORIZON],
        }
    }
}

impl ReferencePreview {
    /// `len` samples (at most [`MAX_HORIZON`]) from `f(k)` = (position,
    /// velocity) of sample k.
    pub fn from_fn(len: usize, mut f: impl FnMut(usize) -> ([f64; 2], [f64; 2])) -> Self {
        let mut p = Self {
            len: len.min(MAX_HORIZON),
            ..Self::default()
        };
        for k in 0..p.len {
            let (pos, vel) = f(k);
            p.position_m[k] = pos;
            p.velocity_m_s[k] = vel;
        }
        p
    }

    /// A reference that holds `position_m` at rest over `len` samples.
    pub fn hold(len: usize, position_m: [f64; 2]) -> Self {
        Self::from_fn(len, |_| (position_m, [0.0; 2]))
    }
}

/// A plan: the planned planar states x₀..x_N and virtual torques
/// u₀..u_{N−1} on the grid t₀ + k·step. Fixed size and `Copy`, so that it
/// is handed to the loop without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The time of x₀ (the estimate it was planned from), on the loop's
    /// clock \[s\].
    pub t0_s: f64,
    /// The grid's step \[s\].
    pub step_s: f64,
    /// Steps N planned.
    pub len: usize,
    /// The planned states x₀..x_N ([`PLANAR_STATES`] order).
    pub states: [PlanarState; MAX_HORIZON + 1],
    /// The planned virtual torques (τx, τy) \[N m\], each held over a step.
    pub inputs_nm: [[f64; 2]; MAX_HORIZON],
    /// The solver's iterations.
    pub iterations: u32,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            t0_s: 0.0,
            step_s: 0.0,
            len: 0,
            states: [[0.0; 8]; MAX_HORIZON + 1],
            inputs_nm: [[0.0; 2]; MAX_HORIZON],
            iterations: 0,
        }
    }
}

/// The plan at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSample {
    /// The planned state (interpolated linearly between the grid's points;
    /// the yaw entries are zero).
    pub state: StateVector,
    /// The planned virtual torques (τx, τy) \[N m\] of the step.
    pub tau_nm: [f64; 2],
}

impl Plan {
    /// The time the plan ends \[s\].
    pub fn end_s(&self) -> f64 {
        self.t0_s + self.len as f64 * self.step_s
    }

    /// The plan at `t_s`, or `None` before t₀ (beyond a microsecond's
    /// rounding) or at or after its end.
    pub fn sample(&self, t_s: f64) -> Option<PlanSample> {
        if self.len == 0 || !(self.step_s.is_finite() && self.step_s > 0.0) || !t_s.is_finite() {
            return None;
        }
        let tau = (t_s - self.t0_s) / self.step_s;
        if tau < -1e-6 / self.step_s || tau >= self.len as f64 {
            return None;
        }
        let tau = tau.max(0.0);
        let k = (tau.floor() as usize).min(self.len - 1);
        let f = tau - k as f64;
        let mut state = StateVector::zeros();
        for (j, &i) in PLANAR_STATES.iter().enumerate() {
            state[i] = (1.0 - f) * self.states[k][j] + f * self.states[k + 1][j];
        }
        Some(PlanSample {
            state,
            tau_nm: self.inputs_nm[k],
        })
    }

    /// The planned wheel torques' largest magnitude over the plan, for the
    /// planes' part M_i1 τx + M_i2 τy \[N m\].
    pub fn peak_wheel_torque_nm(&self, wheel_from_virtual: &nalgebra::Matrix3<f64>) -> f64 {
        let mut peak = 0.0f64;
        for u in &self.inputs_nm[..self.len] {
            for i in 0..3 {
                let w = wheel_from_virtual[(i, 0)] * u[0] + wheel_from_virtual[(i, 1)] * u[1];
                peak = peak.max(w.abs());
            }
        }
        peak
    }
}

/// The model the planner is built on (continuous time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcModel {
    /// The 10×10 state matrix of the linearization \[1/s\].
    pub a: nalgebra::SMatrix<f64, 10, 10>,
    /// The 10×3 input matrix for the virtual torques (τx, τy, τz): B·M.
    pub b_virtual: nalgebra::SMatrix<f64, 10, 3>,
    /// The decoupling matrix M: wheel torques = M (τx, τy, τz).
    pub wheel_from_virtual: nalgebra::Matrix3<f64>,
}

/// Why a planner cannot be built or a solve failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MpcError {
    /// A setting is unusable.
    #[error("mpc.{0}")]
    Settings(#[from] MpcSettingsError),
    /// The model does not discretize.
    #[error("the model does not discretize: {0}")]
    Discretize(#[from] crate::lti::discretize::DiscretizeError),
    /// The terminal cost (the DARE) has no solution.
    #[error("no terminal cost: {0}")]
    Riccati(#[from] crate::riccati::RiccatiError),
    /// The model has non-finite entries or does not decouple yaw.
    #[error("unusable model: {0}")]
    Model(&'static str),
    /// clarabel refused the problem.
    #[error("the solver refused the problem: {0}")]
    Setup(String),
    /// The estimate or the preview has non-finite values.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// The preview is shorter than the horizon.
    #[error("the preview has {len} samples, the horizon {horizon}")]
    PreviewTooShort {
        /// Samples given.
        len: usize,
        /// Steps needed.
        horizon: usize,
    },
    /// The solver stopped at its iteration (or, clarabel, time) limit
    /// before it converged: no plan; the caller falls back and counts it.
    #[error("the solver stopped at its limit after {iterations} iterations")]
    Capped {
        /// Iterations made.
        iterations: u32,
    },
    /// The solver did not find a solution (an infeasible start, a numerical
    /// failure).
    #[error("no solution: {0}")]
    Solve(String),
    /// The Riccati solver failed numerically (a singular step, no progress).
    #[error("no solution: {0}")]
    Numerical(&'static str),
}

impl MpcError {
    /// Whether the solve was stopped by its iteration or time limit.
    pub fn is_capped(&self) -> bool {
        matches!(self, MpcError::Capped { .. })
    }
}
