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
use crate::design::lqr::{LqrConfig, LqrGains, design as design_lqr};
use bbr_core::lti::freq::{FrequencyGrid, margins};
use bbr_core::lti::ss::ContinuousStateSpace;
use bbr_core::siso::design::{SisoDesign, SisoSpec, design_siso};
use bbr_core::{Polynomial, TransferFunction};
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, DecoupledPlant, Kinematics, LinearModel, ModelParams};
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
        let plants = crate::design::check::siso_plants(&model)?;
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

/// The coefficients of one vertical plane: ψ̈ = a ψ + b τ, p̈ = c ψ + d τ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Gravity stiffness \[1/s²\].
    pub a: f64,
    /// Tilt per torque \[rad/(s² N m)\].
    pub b: f64,
    /// Ball acceleration per tilt \[m/(s² rad)\].
    pub c: f64,
    /// Ball acceleration per torque \[m/(s² N m)\].
    pub d: f64,
}

impl Plane {
    /// The y plane (ψx, y_S; τx) with the controllers' decoupling `m`.
    pub fn y(lin: &LinearModel, m: &Matrix3<f64>) -> Self {
        let bm = lin.b * m;
        Self {
            a: lin.a[(7, 2)],
            b: bm[(7, 0)],
            c: lin.a[(6, 2)],
            d: bm[(6, 0)],
        }
    }

    /// The x plane (ψy, x_S; τy).
    pub fn x(lin: &LinearModel, m: &Matrix3<f64>) -> Self {
        let bm = lin.b * m;
        Self {
            a: lin.a[(8, 3)],
            b: bm[(8, 1)],
            c: lin.a[(5, 3)],
            d: bm[(5, 1)],
        }
    }

    /// ψ → position: ((d/b) s² + c − d a/b)/s² (Eq. 4.27).
    fn tilt_to_position(&self) -> Result<TransferFunction, AnalyzeError> {
        tf(
            vec![self.d / self.b, 0.0, self.c - self.d * self.a / self.b],
            vec![1.0, 0.0, 0.0],
        )
    }
}

fn tf(num: Vec<f64>, den: Vec<f64>) -> Result<TransferFunction, AnalyzeError> {
    TransferFunction::try_new(Polynomial::new(num), Polynomial::new(den))
        .map_err(|e| AnalyzeError::Numerics(e.to_string()))
}

/// The y-plane loop of a state feedback broken at τx (check.rs's
/// `state_feedback_loop`, here with the perturbed plane):
/// L = [(k_dψ s + k_ψ) b s² + (k_dy s + k_y)(d s² + c b − d a)] / (s² (s² − a)).
pub fn state_feedback_loop(
    p: Plane,
    k: &SMatrix<f64, 3, 10>,
) -> Result<TransferFunction, AnalyzeError> {
    let (k_y, k_psi, k_dy, k_dpsi) = (k[(0, 1)], k[(0, 2)], k[(0, 6)], k[(0, 7)]);
    let tilt = Polynomial::new(vec![k_dpsi * p.b, k_psi * p.b, 0.0, 0.0]);
    let pos = Polynomial::new(vec![k_dy, k_y]).mul(&Polynomial::new(vec![
        p.d,
        0.0,
        p.c * p.b - p.d * p.a,
    ]));
    tf(
        tilt.add(&pos).coeffs().to_vec(),
        vec![1.0, 0.0, -p.a, 0.0, 0.0],
    )
}

/// The thesis's per-coordinate PD loop of the pitch (Sec. 4.3.4):
/// L = (k_ψ + k_dψ s) b/(s² − a).
pub fn pitch_pd_loop(p: Plane, k: &SMatrix<f64, 3, 10>) -> Result<TransferFunction, AnalyzeError> {
    tf(vec![k[(0, 7)] * p.b, k[(0, 2)] * p.b], vec![1.0, 0.0, -p.a])
}

/// The state matrix of one plane's SISO cascade: plant (p, ψ, ṗ, ψ̇), the
/// tilt controller on e = ψ_ref − ψ, the position controller on −p giving
/// ψ_ref (as `bbr_core::control::SisoLaw` closes them).
pub fn cascade_matrix(
    p: Plane,
    tilt: &TransferFunction,
    position: &TransferFunction,
) -> Result<DMatrix<f64>, AnalyzeError> {
    let ss = |t: &TransferFunction| {
        ContinuousStateSpace::from_tf(t).map_err(|e| AnalyzeError::Numerics(e.to_string()))
    };
    let (kt, kp) = (ss(tilt)?, ss(position)?);
    let (nt, np) = (kt.order(), kp.order());
    let n = 4 + nt + np;
    let (it, ip) = (4, 4 + nt);
    // e = E·z, τ = T·z.
    let mut e = nalgebra::DVector::<f64>::zeros(n);
    for j in 0..np {
        e[ip + j] = kp.c[j];
    }
    e[0] = -kp.d;
    e[1] -= 1.0;
    let mut tau = &e * kt.d;
    for j in 0..nt {
        tau[it + j] += kt.c[j];
    }
    let mut a = DMatrix::<f64>::zeros(n, n);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    for j in 0..n {
        a[(2, j)] = p.d * tau[j];
        a[(3, j)] = p.b * tau[j];
    }
    a[(2, 1)] += p.c;
    a[(3, 1)] += p.a;
    for i in 0..nt {
        for j in 0..nt {
            a[(it + i, it + j)] += kt.a[(i, j)];
        }
        for j in 0..n {
            a[(it + i, j)] += kt.b[i] * e[j];
        }
    }
    for i in 0..np {
        for j in 0..np {
            a[(ip + i, ip + j)] += kp.a[(i, j)];
        }
        a[(ip + i, 0)] -= kp.b[i];
    }
    Ok(a)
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
                .series(&y.tilt_to_position()?)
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
