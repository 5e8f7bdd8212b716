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
