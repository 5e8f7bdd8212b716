//! One point of a sweep: the controllers designed at the nominal
//! parameters, closed around the plant linearized at the point's.
//!
//! * **Stability of the whole closed loop** from its eigenvalues. LQR: the
//!   nominal continuous gain K (wheel torques) on the perturbed plant,
//!   eig(A_p − B_p K). SISO: the nominal (continuous) controllers on the
//!   perturbed decoupled plants, each plane's cascade (lead on the tilt
//!   inside, position controller outside) and the yaw loop.
//! * **The balancing loop's margins**, the loop broken at the plant input of
//!   the pitch channel τx. LQR: the whole y-plane state feedback behind the
//!   break, L = K_x (sI − A_p)⁻¹ b_x (the honest loop of a state feedback;
//!   check.rs's `state_feedback_loop`). SISO: the pitch loop P_ψx K_ψx, as
//!   the thesis's 62° (Sec. 4.4.2) is. Each also with the other common
//!   definition ([`PointResult::alternative`]): for the LQR the thesis's
//!   per-coordinate PD loop of the pitch (Sec. 4.3.4), for SISO the loop at
//!   the pitch input with the position loop closed behind it.
//!
//! The controllers act through the nominal decoupling matrix M(α₀): when α
//! is changed the plant's B changes, M does not.

use super::AnalyzeError;
use crate::design::plane::{self, Plane};
use bbr_core::TransferFunction;
use bbr_core::lti::freq::{FrequencyGrid, margins};
use bbr_core::siso::design::{SisoDesign, SisoSpec, design_siso};
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, DecoupledPlant, Kinematics, LinearModel, ModelParams};
use bbr_robot::lqr_design::{LqrConfig, LqrGains, design as design_lqr};
use nalgebra::{Complex, DMatrix, Matrix3, SMatrix};
use serde::Serialize;

/// Which controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    /// The LQR of Sec. 4.3 (the config's `[lqr]` section).
    Lqr,
    /// The SISO cascade of Sec. 4.4 ([`SisoSpec::thesis`]).
    Siso,
}

impl Controller {
    /// `lqr` or `siso`.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Lqr => "lqr",
            Controller::Siso => "siso",
        }
    }
}

/// The controllers designed once, at the nominal parameters.
#[derive(Debug, Clone)]
pub struct Nominal {
    /// The nominal model's parameters.
    pub params: ModelParams,
    /// The kinematics of every model of the analysis.
    pub kinematics: Kinematics,
    /// The LQR.
    pub lqr: LqrGains,
    /// The SISO design.
    pub siso: SisoDesign,
    /// The decoupling matrix the controllers use, M(α₀, β₀).
    pub decoupling: Matrix3<f64>,
}

impl Nominal {
    /// Designs both controllers for the model with `params` and `kinematics`.
    pub fn design(
        params: &ModelParams,
        kinematics: Kinematics,
        lqr: &LqrConfig,
        siso: &SisoSpec,
    ) -> Result<Self, AnalyzeError> {
        let model = BallBot::new(*params, kinematics);
        let lqr = design_lqr(&model, lqr)?;
        let plants = bbr_robot::assemble::siso_plants(&model)?;
        let siso = design_siso(&plants, siso)?;
        Ok(Self {
            params: *params,
            kinematics,
            lqr,
            siso,
            decoupling: decoupling_matrix(params.alpha_rad, params.beta_rad),
        })
    }
}

/// The margins of one loop gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopFigures {
    /// Whether the loop closed by itself is stable.
    pub stable: bool,
    /// By how much the gain can rise before instability \[dB\]
    /// (`f64::INFINITY` without bound; NaN when the loop is unstable).
    pub gain_margin_db: f64,
    /// By how much the gain can fall \[dB\] (as above).
    pub gain_margin_down_db: f64,
    /// The phase margin \[deg\] (NaN when the loop is unstable, infinite
    /// without a crossover).
    pub phase_margin_deg: f64,
    /// The crossover of that phase margin \[Hz\] (NaN without one).
    pub crossover_hz: f64,
}

impl LoopFigures {
    fn of(l: &TransferFunction) -> Result<Self, AnalyzeError> {
        let m = margins(l, &FrequencyGrid::covering(l))
            .map_err(|e| AnalyzeError::Numerics(e.to_string()))?;
        let stable = m.closed_loop_stable;
        let or_nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        Ok(Self {
            stable,
            gain_margin_db: or_nan(m.gain_margin_db()),
            gain_margin_down_db: or_nan(m.downward_gain_margin_db()),
            phase_margin_deg: if stable { m.phase_margin_deg } else { f64::NAN },
            crossover_hz: if stable {
                or_nan(m.crossover_hz())
            } else {
                f64::NAN
            },
        })
    }
}

/// What one point gives.
#[derive(Debug, Clone, PartialEq)]
pub struct PointResult {
    /// Whether every closed-loop pole has a negative real part.
    pub stable: bool,
    /// The closed-loop pole with the largest real part \[rad/s\].
    pub slowest_pole: Complex<f64>,
    /// The balancing loop (broken at the pitch plant input).
    pub balancing: LoopFigures,
    /// The other definition: LQR, the pitch PD loop of Sec. 4.3.4; SISO,
    /// the loop at the pitch input with the position loop closed.
    pub alternative: LoopFigures,
}

fn numerics(e: impl std::fmt::Display) -> AnalyzeError {
    AnalyzeError::Numerics(e.to_string())
}

fn state_feedback_loop(
    p: Plane,
    k: &SMatrix<f64, 3, 10>,
) -> Result<TransferFunction, AnalyzeError> {
    plane::state_feedback_loop(p, k).map_err(numerics)
}

fn pitch_pd_loop(p: Plane, k: &SMatrix<f64, 3, 10>) -> Result<TransferFunction, AnalyzeError> {
    plane::pitch_pd_loop(p, k).map_err(numerics)
}

fn cascade_matrix(
    p: Plane,
    tilt: &TransferFunction,
    position: &TransferFunction,
) -> Result<DMatrix<f64>, AnalyzeError> {
    Ok(plane::cascade(p, tilt, position).map_err(numerics)?.a)
}

fn slowest(poles: impl IntoIterator<Item = Complex<f64>>) -> Complex<f64> {
    poles
        .into_iter()
        .fold(Complex::new(f64::NEG_INFINITY, 0.0), |best, p| {
            if p.re > best.re || p.re.is_nan() {
                p
            } else {
                best
            }
        })
}

/// The linear model at `params`, or why there is none.
pub fn linearize(
    params: &ModelParams,
    kinematics: Kinematics,
) -> Result<LinearModel, super::params::Infeasible> {
    LinearModel::upright(&BallBot::new(*params, kinematics))
        .map_err(|e| super::params::Infeasible(e.to_string()))
}

/// Evaluates `controller`, designed at `nominal`, on the plant with `params`.
/// `Ok(Err(..))` when the point describes no robot or the plant does not
/// decouple under the controllers' M.
pub fn evaluate(
    nominal: &Nominal,
    controller: Controller,
    params: &ModelParams,
) -> Result<Result<PointResult, super::params::Infeasible>, AnalyzeError> {
    let lin = match linearize(params, nominal.kinematics) {
        Ok(l) => l,
        Err(e) => return Ok(Err(e)),
    };
    let m = &nominal.decoupling;
    let plants = match DecoupledPlant::new(&lin, m) {
        Ok(p) => p,
        Err(e) => {
            return Ok(Err(super::params::Infeasible(format!(
                "the plant does not decouple under the controllers' M: {e}"
            ))));
        }
    };
    let y = Plane::y(&lin, m);
    Ok(Ok(match controller {
        Controller::Lqr => {
            let k = &nominal.lqr.k;
            let a_cl = lin.a - lin.b * k;
            let poles = a_cl.complex_eigenvalues();
            let slowest_pole = slowest(poles.iter().copied());
            PointResult {
                stable: slowest_pole.re < 0.0,
                slowest_pole,
                balancing: LoopFigures::of(&state_feedback_loop(y, &nominal.lqr.k_decoupled)?)?,
                alternative: LoopFigures::of(&pitch_pd_loop(y, &nominal.lqr.k_decoupled)?)?,
            }
        }
        Controller::Siso => {
            let d = &nominal.siso;
            let x = Plane::x(&lin, m);
            let pos = &d.position_controller;
            let mut poles: Vec<Complex<f64>> = Vec::new();
            poles.extend(
                cascade_matrix(y, &d.pitch.transfer_function(), pos)?
                    .complex_eigenvalues()
                    .iter(),
            );
            poles.extend(
                cascade_matrix(x, &d.roll.transfer_function(), pos)?
                    .complex_eigenvalues()
                    .iter(),
            );
            let yaw = plants.yaw.series(&d.yaw.transfer_function());
            poles.extend(
                yaw.closed_loop_poles()
                    .map_err(|e| AnalyzeError::Numerics(e.to_string()))?,
            );
            let slowest_pole = slowest(poles);
            let k_pitch = d.pitch.transfer_function();
            let pitch_loop = plants.pitch.series(&k_pitch);
            // τx = −K_ψx (ψx + K_pos G_yψ ψx): L = K_ψx P_ψx (1 + K_pos G_yψ).
            let outer = pos
                .series(&y.tilt_to_position().map_err(numerics)?)
                .parallel(&TransferFunction::gain(1.0));
            let input_loop = pitch_loop.series(&outer);
            PointResult {
                stable: slowest_pole.re < 0.0,
                slowest_pole,
                balancing: LoopFigures::of(&pitch_loop)?,
                alternative: LoopFigures::of(&input_loop)?,
            }
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use bbr_plant::{RobotConfig, RobotParams};

    #[test]
    fn the_nominal_point_reproduces_the_design_check() {
        let p = RobotParams::from_config(&RobotConfig::thesis())
            .unwrap()
            .model;
        let n = Nominal::design(
            &p,
            Kinematics::Thesis,
            &LqrConfig::default(),
            &SisoSpec::thesis(),
        )
        .unwrap();
        let lqr = evaluate(&n, Controller::Lqr, &p).unwrap().unwrap();
        assert!(lqr.stable);
        // `bbr design check --kinematics thesis`: 84.63° at the input, 88.86° PD.
        assert!((lqr.balancing.phase_margin_deg - 84.634).abs() < 0.01);
        assert!((lqr.alternative.phase_margin_deg - 88.857).abs() < 0.01);
        assert!(lqr.balancing.gain_margin_db.is_infinite());
        // The slowest LQR pole is one of Eq. 4.12's.
        let siso = evaluate(&n, Controller::Siso, &p).unwrap().unwrap();
        assert!(siso.stable);
        assert!((siso.balancing.phase_margin_deg - 61.93).abs() < 0.01);
    }
}
