//! Open-loop responses of the 3D model and its linearization (Sec. 3.7).

use crate::error::ModelError;
use crate::linearize::LinearModel;
use crate::model3d::{BallBot, State, Torques};
use crate::rk4::rk4_step;

/// How far the linear model is off when the nonlinear pitch reaches a tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearizationError {
    /// Time at which the nonlinear ψx reaches the target \[s\].
    pub t_s: f64,
    /// The nonlinear ψx then (the target) \[rad\].
    pub psi_nonlinear_rad: f64,
    /// The linear model's ψx at the same time \[rad\].
    pub psi_linear_rad: f64,
    /// |ψ_lin − ψ_nl| / |ψ_nl| · 100 \[%\].
    pub error_percent: f64,
}

/// The free response from ψx = `init_rad` with zero torque, nonlinear and
/// linearized, integrated with RK4 at `dt_s`; the error of the linear pitch
/// at the moment the nonlinear pitch reaches `target_rad` (interpolated
/// linearly within the step). `None` if it never gets there within 60 s.
pub fn linearization_error(
    model: &BallBot,
    init_rad: f64,
    target_rad: f64,
    dt_s: f64,
) -> Result<Option<LinearizationError>, ModelError> {
    let lin = LinearModel::upright(model)?;
    let mut x = State::zeros();
    x[2] = init_rad;
    let mut xl = x;
    let zero = Torques::zeros();
    let steps = (60.0 / dt_s).ceil() as usize;
    for k in 0..steps {
        let xn = rk4_step(model, &x, &zero, dt_s);
        let xln = rk4_step(&lin, &xl, &zero, dt_s);
        if xn[2].abs() >= target_rad.abs() {
            let frac = (target_rad.abs() - x[2].abs()) / (xn[2].abs() - x[2].abs());
            let psi_nl = x[2] + frac * (xn[2] - x[2]);
            let psi_l = xl[2] + frac * (xln[2] - xl[2]);
            return Ok(Some(LinearizationError {
                t_s: (k as f64 + frac) * dt_s,
                psi_nonlinear_rad: psi_nl,
                psi_linear_rad: psi_l,
                error_percent: ((psi_l - psi_nl) / psi_nl).abs() * 100.0,
            }));
        }
        x = xn;
        xl = xln;
    }
    Ok(None)
}

/// How far a linear model is off when one state component of the nonlinear
/// model first reaches a magnitude (Sec. 2.8 and 3.7 report these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossingError {
    /// Time at which the nonlinear component first reaches |target| \[s\].
    pub t_s: f64,
    /// The nonlinear component then (± the target), in its unit.
    pub nonlinear: f64,
    /// The linear model's component at the same time.
    pub linear: f64,
    /// |linear − nonlinear| / |nonlinear| · 100 \[%\].
    pub error_percent: f64,
}

/// Integrates `nonlinear` and `linear` side by side from `x0` with the input
/// `u` held (RK4 at `dt_s`) until |x_nl\[component\]| first reaches
/// |`target`| (interpolated linearly within the step), and returns the
/// linear model's error in that component then. `None` if it does not get
/// there within `t_max_s`, or if `component` is not a state index.
#[allow(clippy::too_many_arguments)]
pub fn crossing_error<N, L, const NX: usize, const NU: usize>(
    nonlinear: &N,
    linear: &L,
    x0: &nalgebra::SVector<f64, NX>,
    u: &nalgebra::SVector<f64, NU>,
    component: usize,
    target: f64,
    dt_s: f64,
    t_max_s: f64,
) -> Option<CrossingError>
where
    N: crate::rk4::Dynamics<NX, NU>,
    L: crate::rk4::Dynamics<NX, NU>,
{
    if component >= NX || dt_s.is_nan() || dt_s <= 0.0 || !t_max_s.is_finite() {
        return None;
    }
    let goal = target.abs();
    let mut x = *x0;
    let mut xl = *x0;
    let steps = (t_max_s / dt_s).ceil() as usize;
    for k in 0..steps {
        let xn = rk4_step(nonlinear, &x, u, dt_s);
        let xln = rk4_step(linear, &xl, u, dt_s);
        let (a, b) = (x[component], xn[component]);
        if b.abs() >= goal && a.abs() < goal {
            let frac = (goal - a.abs()) / (b.abs() - a.abs());
            let nl = a + frac * (b - a);
            let lin = xl[component] + frac * (xln[component] - xl[component]);
            return Some(CrossingError {
                t_s: (k as f64 + frac) * dt_s,
                nonlinear: nl,
                linear: lin,
                error_percent: ((lin - nl) / nl).abs() * 100.0,
            });
        }
        x = xn;
        xl = xln;
    }
    None
}

/// Which response of Sec. 2.8 / 3.7: the free response from a pitch angle,
/// or the forced response from rest under a constant torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Excitation {
    /// No torque, initial ψx \[rad\].
    Free {
        /// The initial pitch ψx \[rad\].
        psi_x0_rad: f64,
    },
    /// From rest, a constant torque τx of the (virtual) x-axis wheel \[N m\];
    /// for the 3D model it reaches the wheels through the decoupling matrix
    /// of Eq. 4.8, τ = M [τx, 0, 0].
    Forced {
        /// The torque τx \[N m\].
        tau_x_nm: f64,
    },
    /// From rest, constant wheel torques τ1..τ3 \[N m\] (3D model only; the
    /// planar models take the first as τx).
    ForcedWheels {
        /// The torques of wheels 1..3 \[N m\].
        tau_nm: [f64; 3],
    },
}

/// The 3D model's response (Sec. 3.7) against its linearization at upright:
/// the error of state `component` (order of [`crate::model3d::STATE_NAMES`])
/// when the nonlinear one first reaches |`target`|; RK4 at `dt_s`, up to 60 s.
pub fn response_error_3d(
    model: &BallBot,
    excitation: Excitation,
    component: usize,
    target: f64,
    dt_s: f64,
) -> Result<Option<CrossingError>, ModelError> {
    let lin = LinearModel::upright(model)?;
    let (x0, tau) = initial_3d(model, excitation);
    Ok(crossing_error(
        model, &lin, &x0, &tau, component, target, dt_s, 60.0,
    ))
}

/// The linearization of the vertical-plane model at upright as a model that
/// can be integrated (Eq. 2.22-2.25).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarLinear {
    a: nalgebra::Matrix4<f64>,
    b: nalgebra::Vector4<f64>,
}

impl PlanarLinear {
    /// The linearization of `plane`.
    pub fn of(plane: &crate::planar::VerticalPlane) -> Self {
        let (a, b) = plane.linearize();
        Self { a, b }
    }
}

impl crate::rk4::Dynamics<4, 1> for PlanarLinear {
    fn derivative(
        &self,
        x: &nalgebra::Vector4<f64>,
        u: &nalgebra::SVector<f64, 1>,
    ) -> nalgebra::Vector4<f64> {
        self.a * x + self.b * u[0]
    }
}

/// The vertical-plane model's response (Sec. 2.8) against its
/// linearization: state `[θx, ψx, θ̇x, ψ̇x]`, the error of `component` when the
/// nonlinear one first reaches |`target`|; RK4 at `dt_s`, up to 60 s.
pub fn response_error_planar(
    plane: &crate::planar::VerticalPlane,
    excitation: Excitation,
    component: usize,
    target: f64,
    dt_s: f64,
) -> Option<CrossingError> {
    let lin = PlanarLinear::of(plane);
    let (x0, u) = initial_planar(excitation);
    crossing_error(plane, &lin, &x0, &u, component, target, dt_s, 60.0)
}

/// One sample of a response: the nonlinear and the linear state at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseSample<const NX: usize> {
    /// Time \[s\].
    pub t_s: f64,
    /// The nonlinear model's state.
    pub nonlinear: nalgebra::SVector<f64, NX>,
    /// The linear model's state.
    pub linear: nalgebra::SVector<f64, NX>,
}

/// The responses of `nonlinear` and `linear` from `x0` with `u` held (RK4 at
/// `dt_s`) over `t_end_s`, one sample every `every` steps, starting with
/// t = 0 (for plotting Fig. 2.9-2.10 and 3.5-3.6). Empty if `dt_s` is not
/// positive or `t_end_s` not finite.
#[allow(clippy::too_many_arguments)]
pub fn response_series<N, L, const NX: usize, const NU: usize>(
    nonlinear: &N,
    linear: &L,
    x0: &nalgebra::SVector<f64, NX>,
    u: &nalgebra::SVector<f64, NU>,
    dt_s: f64,
    t_end_s: f64,
    every: usize,
) -> Vec<ResponseSample<NX>>
where
    N: crate::rk4::Dynamics<NX, NU>,
    L: crate::rk4::Dynamics<NX, NU>,
{
    if dt_s.is_nan() || dt_s <= 0.0 || !t_end_s.is_finite() || t_end_s < 0.0 {
        return Vec::new();
    }
    let every = every.max(1);
    let steps = (t_end_s / dt_s).round() as usize;
    let mut out = Vec::with_capacity(steps / every + 1);
    let (mut x, mut xl) = (*x0, *x0);
    out.push(ResponseSample {
        t_s: 0.0,
        nonlinear: x,
        linear: xl,
    });
    for k in 1..=steps {
        x = rk4_step(nonlinear, &x, u, dt_s);
        xl = rk4_step(linear, &xl, u, dt_s);
        if k % every == 0 {
            out.push(ResponseSample {
                t_s: k as f64 * dt_s,
                nonlinear: x,
                linear: xl,
            });
        }
    }
    out
}

/// The 3D model's free or forced response (Sec. 3.7, Fig. 3.5-3.6) beside
/// its linearization, sampled every `every` steps of `dt_s` up to `t_end_s`.
pub fn response_series_3d(
    model: &BallBot,
    excitation: Excitation,
    dt_s: f64,
    t_end_s: f64,
    every: usize,
) -> Result<Vec<ResponseSample<10>>, ModelError> {
    let lin = LinearModel::upright(model)?;
    let (x0, tau) = initial_3d(model, excitation);
    Ok(response_series(
        model, &lin, &x0, &tau, dt_s, t_end_s, every,
    ))
}

/// The vertical-plane model's free or forced response (Sec. 2.8, Fig.
/// 2.9-2.10) beside its linearization, state `[θx, ψx, θ̇x, ψ̇x]`.
pub fn response_series_planar(
    plane: &crate::planar::VerticalPlane,
    excitation: Excitation,
    dt_s: f64,
    t_end_s: f64,
    every: usize,
) -> Vec<ResponseSample<4>> {
    let lin = PlanarLinear::of(plane);
    let (x0, u) = initial_planar(excitation);
    response_series(plane, &lin, &x0, &u, dt_s, t_end_s, every)
}

fn initial_3d(model: &BallBot, excitation: Excitation) -> (State, Torques) {
    let mut x0 = State::zeros();
    let mut tau = Torques::zeros();
    match excitation {
        Excitation::Free { psi_x0_rad } => x0[2] = psi_x0_rad,
        Excitation::Forced { tau_x_nm } => {
            let p = model.params();
            let m = crate::torque::decoupling_matrix(p.alpha_rad, p.beta_rad);
            tau = m * Torques::new(tau_x_nm, 0.0, 0.0);
        }
        Excitation::ForcedWheels { tau_nm } => tau = Torques::from(tau_nm),
    }
    (x0, tau)
}

fn initial_planar(excitation: Excitation) -> (nalgebra::Vector4<f64>, nalgebra::SVector<f64, 1>) {
    let mut x0 = nalgebra::Vector4::zeros();
    let mut u = nalgebra::SVector::<f64, 1>::zeros();
    match excitation {
        Excitation::Free { psi_x0_rad } => x0[1] = psi_x0_rad,
        Excitation::Forced { tau_x_nm } => u[0] = tau_x_nm,
        Excitation::ForcedWheels { tau_nm } => u[0] = tau_nm[0],
    }
    (x0, u)
}
