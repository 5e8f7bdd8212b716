//! The robot's LQR: Bryson weights from the `[lqr]` config section
//! (Sec. 4.3.2), designed continuous and discrete at the loop rate, on all
//! states or on the attitude subsystem only (Sec. 5.1).

use bbr_core::lqr::{LqrDomain, bryson_weights, lqr, lqr_subsystem};
use bbr_core::lti::discretize::zoh;
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, LinearModel};
use nalgebra::{Complex, DMatrix, SMatrix};
use serde::{Deserialize, Serialize};

/// Which outputs the LQR weights (the selection N of Eq. 4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Weighted {
    /// All ten states (Sec. 4.3.2).
    #[default]
    All,
    /// Only the pitch and roll angles and rates (Sec. 5.1). The position and
    /// yaw modes are then undetectable, so the design is made on the attitude
    /// subsystem and their gains are zero.
    Attitude,
}

/// The `[lqr]` config section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrConfig {
    /// ρ of the cost x'Qx + u'ρRu (Sec. 4.3.2: 1, then 0.25).
    pub rho: f64,
    /// Maximum acceptable position error \[m\] (Sec. 4.3.2: 0.5).
    pub max_position_error_m: f64,
    /// Maximum acceptable pitch and roll error \[deg\] (Sec. 4.3.2: 10).
    pub max_tilt_error_deg: f64,
    /// Maximum acceptable yaw error \[deg\] (Sec. 4.3.2: 180, then 60).
    pub max_yaw_error_deg: f64,
    /// The rates' maximum errors are this times the coordinates' \[1/s\] (Sec. 4.3.2: 3).
    pub rate_factor_per_s: f64,
    /// Maximum acceptable wheel torque of Bryson's rule \[N m\] (Eq. 4.6:
    /// 3.75); a config file that leaves it out takes `[motors]
    /// max_torque_nm`.
    #[serde(default = "thesis_max_torque_nm")]
    pub max_torque_nm: f64,
    /// Which outputs are weighted.
    #[serde(default)]
    pub weighted: Weighted,
    /// The control loop's rate for the discrete design \[Hz\] (Sec. 5.1: 200).
    pub loop_rate_hz: f64,
}

impl Default for LqrConfig {
    /// The final design of Sec. 4.3.4: ρ = 0.25 and a 60° yaw error.
    fn default() -> Self {
        Self {
            rho: 0.25,
            max_position_error_m: 0.5,
            max_tilt_error_deg: 10.0,
            max_yaw_error_deg: 60.0,
            rate_factor_per_s: 3.0,
            max_torque_nm: thesis_max_torque_nm(),
            weighted: Weighted::All,
            loop_rate_hz: 200.0,
        }
    }
}

/// The thesis's motor limit (Eq. 4.6) \[N m\].
fn thesis_max_torque_nm() -> f64 {
    bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM
}

/// A config value that the design cannot use.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("lqr.{field} = {value}: {rule}")]
pub struct LqrConfigError {
    /// The field.
    pub field: &'static str,
    /// The value.
    pub value: f64,
    /// The rule it breaks.
    pub rule: &'static str,
}

/// The slowest loop rate taken \[Hz\]: below it the loop's delay costs
/// the tilt loop its phase margin (each ms at 11.5 Hz is 4°).
pub const MIN_LOOP_RATE_HZ: f64 = 50.0;
/// The fastest loop rate taken \[Hz\]: the IMU gives 200 samples a second
/// (oversampled at most 5×), and beyond 1 kHz a tick has no time to run
/// (issue 19: `loop_rate_hz = 1e6` was taken and the sim ran for minutes).
pub const MAX_LOOP_RATE_HZ: f64 = 1000.0;

impl LqrConfig {
    /// Checks that every number is positive and finite, and the loop rate
    /// within [`MIN_LOOP_RATE_HZ`, `MAX_LOOP_RATE_HZ`].
    pub fn validate(&self) -> Result<(), LqrConfigError> {
        for (field, value) in [
            ("rho", self.rho),
            ("max_position_error_m", self.max_position_error_m),
            ("max_tilt_error_deg", self.max_tilt_error_deg),
            ("max_yaw_error_deg", self.max_yaw_error_deg),
            ("rate_factor_per_s", self.rate_factor_per_s),
            ("max_torque_nm", self.max_torque_nm),
            ("loop_rate_hz", self.loop_rate_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LqrConfigError {
                    field,
                    value,
                    rule: "must be positive and finite",
                });
            }
        }
        if !(MIN_LOOP_RATE_HZ..=MAX_LOOP_RATE_HZ).contains(&self.loop_rate_hz) {
            return Err(LqrConfigError {
                field: "loop_rate_hz",
                value: self.loop_rate_hz,
                rule: "must be in [50, 1000] Hz",
            });
        }
        Ok(())
    }

    /// The maximum errors of the ten states in SI units and radians.
    pub fn max_errors(&self) -> [f64; 10] {
        let p = self.max_position_error_m;
        let t = self.max_tilt_error_deg.to_radians();
        let y = self.max_yaw_error_deg.to_radians();
        let f = self.rate_factor_per_s;
        [p, p, t, t, y, f * p, f * p, f * t, f * t, f * y]
    }
}

/// State indices of the attitude subsystem (ψx, ψy, ψ̇x, ψ̇y).
pub const ATTITUDE_STATES: [usize; 4] = [2, 3, 7, 8];

/// The designed gains, with what they were designed from.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrGains {
    /// Continuous-time gain of τ = −K x \[N m per state unit\] (3×10).
    pub k: SMatrix<f64, 3, 10>,
    /// Discrete-time gain at the loop rate (3×10).
    pub k_discrete: SMatrix<f64, 3, 10>,
    /// Eigenvalues of A − B K \[rad/s\] (of the designed subsystem for `attitude`).
    pub poles: Vec<Complex<f64>>,
    /// Eigenvalues of A_d − B_d K_d (dimensionless).
    pub poles_discrete: Vec<Complex<f64>>,
    /// Relative residuals of the CARE and the DARE.
    pub residual: f64,
    /// Relative residual of the DARE.
    pub residual_discrete: f64,
    /// The decoupled form M⁻¹K: rows τx, τy, τz (3×10).
    pub k_decoupled: SMatrix<f64, 3, 10>,
}

/// Why a design failed.
#[derive(Debug, thiserror::Error)]
pub enum LqrDesignError {
    /// A config value is unusable.
    #[error(transparent)]
    Config(#[from] LqrConfigError),
    /// The model cannot be linearized.
    #[error(transparent)]
    Model(#[from] bbr_plant::ModelError),
    /// The weights are unusable.
    #[error(transparent)]
    Weights(#[from] bbr_core::lqr::BrysonError),
    /// Discretization failed.
    #[error(transparent)]
    Discretize(#[from] bbr_core::lti::discretize::DiscretizeError),
    /// The Riccati equation has no acceptable solution.
    #[error(transparent)]
    Lqr(#[from] bbr_core::lqr::LqrError),
    /// M is singular (α at 0° or 90°).
    #[error("the decoupling matrix is singular")]
    SingularDecoupling,
}

fn to_fixed(m: &DMatrix<f64>) -> SMatrix<f64, 3, 10> {
    SMatrix::<f64, 3, 10>::from_fn(|i, j| m[(i, j)])
}

/// Designs the LQR for `model` from `config`.
pub fn design(model: &BallBot, config: &LqrConfig) -> Result<LqrGains, LqrDesignError> {
    config.validate()?;
    let lin = LinearModel::upright(model)?;
    let a = DMatrix::from_fn(10, 10, |i, j| lin.a[(i, j)]);
    let b = DMatrix::from_fn(10, 3, |i, j| lin.b[(i, j)]);
    let dt_s = 1.0 / config.loop_rate_hz;
    let (ad, bd) = zoh(&a, &b, dt_s)?;
    let max_inputs = [config.max_torque_nm; 3];
    let errors = config.max_errors();
    let (k, k_d, cont, disc) = match config.weighted {
        Weighted::All => {
            let (q, r) =
                bryson_weights(&DMatrix::identity(10, 10), &errors, &max_inputs, config.rho)?;
            let cont = lqr(LqrDomain::Continuous, &a, &b, &q, &r)?;
            let disc = lqr(LqrDomain::Discrete, &ad, &bd, &q, &r)?;
            (cont.k.clone(), disc.k.clone(), cont, disc)
        }
        Weighted::Attitude => {
            let selection =
                DMatrix::from_fn(
                    4,
                    10,
                    |i, j| {
                        if ATTITUDE_STATES[i] == j { 1.0 } else { 0.0 }
                    },
                );
            let sel_errors: Vec<f64> = ATTITUDE_STATES.iter().map(|&i| errors[i]).collect();
            let (q, r) = bryson_weights(&selection, &sel_errors, &max_inputs, config.rho)?;
            let (k, cont) = lqr_subsystem(LqrDomain::Continuous, &a, &b, &q, &r, &ATTITUDE_STATES)?;
            let (k_d, disc) =
                lqr_subsystem(LqrDomain::Discrete, &ad, &bd, &q, &r, &ATTITUDE_STATES)?;
            (k, k_d, cont, disc)
        }
    };
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let m_inv = m.try_inverse().ok_or(LqrDesignError::SingularDecoupling)?;
    let k = to_fixed(&k);
    Ok(LqrGains {
        k_decoupled: m_inv * k,
        k,
        k_discrete: to_fixed(&k_d),
        poles: cont.closed_loop_eigenvalues,
        poles_discrete: disc.closed_loop_eigenvalues,
        residual: cont.relative_residual,
        residual_discrete: disc.relative_residual,
    })
}
