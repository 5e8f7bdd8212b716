//! The five requirements of Sec. 4.2.1 as one check, for the LQR and the
//! SISO controllers, on either kinematics.
//!
//! 1. Closed loop stable, gain margin ≥ 6 dB, phase margin ≥ 30°.
//! 2. |S| ≤ −14 dB up to 2 Hz.
//! 3. |T| ≤ −14 dB above 100 Hz.
//! 4. Inverse step (10° of pitch): settled within 0.5° in 2-4 s.
//! 5. Torque saturation minimized: the peak wheel torques of the thesis's two
//!    disturbance runs (a 0.5 Hz sinusoid on the measured roll angle, 5° and
//!    15°, 5 s; Sec. 4.3.4) against 3.75 N m. The inverse step's peak torque
//!    is reported with requirement 4: a 10° error at once saturates the
//!    motors with either controller (13 N m for the LQR, hundreds for the
//!    SISO leads), which only the nonlinear simulation with saturation
//!    (`bbr sim`) can judge.
//!
//! Loops. LQR: broken at the plant input of the pitch channel with the
//! whole y-plane state feedback behind it, L = K_x (sI − A)⁻¹ b_x (the
//! honest loop of a state feedback), and, as the thesis does in Sec. 4.3.4,
//! the PD loop of the pitch angle alone; the yaw channel likewise. SISO: the
//! pitch, yaw and position loops of Sec. 4.4. Time responses are of the
//! linear closed loop (the cascade for SISO), exact at 1 ms.

use super::linear_sim::{Sampled, settling_time_s};
use super::plane::{Cascade, Plane, cascade, pitch_pd_loop, state_feedback_loop};
use bbr_core::siso::design::{Requirements, SisoDesign, SisoSpec, analyze_loop, design_siso};
use bbr_core::{Polynomial, TransferFunction};
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, LinearModel};
use bbr_robot::lqr_design::{LqrConfig, LqrGains, design as design_lqr};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix};
use serde::Serialize;
use std::f64::consts::PI;

/// The inverse step's initial pitch \[rad\] (footnote 3: 10°).
pub const INVERSE_STEP_RAD: f64 = 10.0 * PI / 180.0;
/// The settling band \[rad\] (footnote 2: 0.5°).
pub const SETTLING_BAND_RAD: f64 = 0.5 * PI / 180.0;
/// The motors' maximum wheel torque \[N m\].
/// The disturbance runs' amplitudes \[deg\] (Sec. 4.3.4).
pub const DISTURBANCE_AMPLITUDES_DEG: [f64; 2] = [5.0, 15.0];
/// The disturbance's frequency \[Hz\].
pub const DISTURBANCE_HZ: f64 = 0.5;
const DT_S: f64 = 1e-3;
const HORIZON_S: f64 = 15.0;
const DISTURBANCE_S: f64 = 5.0;

/// One line of the requirement table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Requirement number (1-5).
    pub requirement: u8,
    /// Which loop or response.
    pub subject: String,
    /// What is measured.
    pub quantity: String,
    /// The measured figure (`null` in JSON when infinite or undefined; see `note`).
    pub value: Option<f64>,
    /// Its unit.
    pub unit: String,
    /// The bound, in words.
    pub bound: String,
    /// Whether it holds.
    pub pass: bool,
    /// Anything the reader should know.
    pub note: String,
}

impl Row {
    pub(crate) fn new(requirement: u8, subject: &str, quantity: &str) -> Self {
        Self {
            requirement,
            subject: subject.into(),
            quantity: quantity.into(),
            value: None,
            unit: String::new(),
            bound: String::new(),
            pass: false,
            note: String::new(),
        }
    }

    pub(crate) fn value(mut self, v: Option<f64>, unit: &str) -> Self {
        if v.is_some_and(f64::is_infinite) {
            self.note = "infinite".into();
        }
        self.value = v.filter(|v| v.is_finite());
        self.unit = unit.into();
        self
    }

    pub(crate) fn bound(mut self, bound: &str, pass: bool) -> Self {
        self.bound = bound.into();
        self.pass = pass;
        self
    }

    pub(crate) fn note(mut self, note: impl Into<String>) -> Self {
        self.push_note(note);
        self
    }

    /// Adds `note` to the row's notes.
    pub(crate) fn push_note(&mut self, note: impl Into<String>) {
        let n = note.into();
        if !n.is_empty() {
            self.note = if self.note.is_empty() {
                n
            } else {
                format!("{}; {n}", self.note)
            };
        }
    }
}

/// A controller's requirement table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// `lqr` or `siso`.
    pub controller: String,
    /// The SISO design checked (`implementable`, `thesis`), if one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design: Option<String>,
    /// The kinematics of the model checked.
    pub kinematics: String,
    /// The rows.
    pub rows: Vec<Row>,
}

impl Report {
    /// Whether every row passes.
    pub fn pass(&self) -> bool {
        self.rows.iter().all(|r| r.pass)
    }

    /// The first row with this requirement, subject prefix and quantity prefix.
    pub fn find(&self, requirement: u8, subject: &str, quantity: &str) -> Option<&Row> {
        self.rows.iter().find(|r| {
            r.requirement == requirement
                && r.subject.starts_with(subject)
                && r.quantity.starts_with(quantity)
        })
    }
}

/// Why a check could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The LQR could not be designed.
    #[error(transparent)]
    Lqr(#[from] bbr_robot::lqr_design::LqrDesignError),
    /// The model could not be linearized or decoupled.
    #[error(transparent)]
    Model(#[from] bbr_plant::ModelError),
    /// The SISO design failed.
    #[error(transparent)]
    Siso(#[from] bbr_core::siso::design::DesignError),
    /// The SISO design could not be made the discrete law that runs.
    #[error(transparent)]
    Law(#[from] bbr_core::control::siso::SisoLawError),
    /// An implemented loop could not be formed.
    #[error(transparent)]
    Implemented(#[from] super::implemented::ImplementedError),
    /// The decoupling matrix has no inverse.
    #[error("the wheel geometry's decoupling matrix is singular")]
    Singular,
    /// A transfer-function operation failed.
    #[error(transparent)]
    Tf(#[from] bbr_core::lti::tf::TfError),
    /// A time response could not be computed.
    #[error(transparent)]
    Discretize(#[from] bbr_core::lti::discretize::DiscretizeError),
    /// A state-space realization failed.
    #[error(transparent)]
    StateSpace(#[from] bbr_core::lti::ss::StateSpaceError),
}

/// A loop's requirement-1 figures, continuous or implemented.
pub(crate) struct MarginFigures<'a> {
    /// Closed loop stable.
    pub stable: bool,
    /// What stability means for this loop, in words.
    pub stable_bound: &'a str,
    /// The gain margins, dB.
    pub up_db: Option<f64>,
    pub down_db: Option<f64>,
    /// The smallest phase margin, degrees, and its crossover, Hz.
    pub phase_margin_deg: f64,
    pub crossover_hz: Option<f64>,
    /// `1/max|S|`.
    pub modulus_margin: f64,
}

/// Requirement 1's rows of one loop.
pub(crate) fn margin_rows(subject: &str, f: &MarginFigures, req: &Requirements) -> Vec<Row> {
    let gm_ok = |g: Option<f64>| g.is_some_and(|g| g >= req.min_gain_margin_db);
    let mut rows = vec![
        Row::new(1, subject, "closed loop stable")
            .value(Some(if f.stable { 1.0 } else { 0.0 }), "bool")
            .bound(f.stable_bound, f.stable),
        Row::new(1, subject, "gain margin (gain increase)")
            .value(f.up_db, "dB")
            .bound(">= 6 dB", gm_ok(f.up_db)),
        Row::new(1, subject, "gain margin (gain decrease)")
            .value(f.down_db, "dB")
            .bound(">= 6 dB", gm_ok(f.down_db)),
        Row::new(1, subject, "phase margin")
            .value(Some(f.phase_margin_deg), "deg")
            .bound(">= 30 deg", f.phase_margin_deg >= req.min_phase_margin_deg)
            .note(
                f.crossover_hz
                    .map_or(String::new(), |f| format!("crossover {f:.3} Hz")),
            ),
    ];
    if req.min_modulus_margin > 0.0 {
        rows.push(
            Row::new(1, subject, "modulus margin 1/max|S|")
                .value(Some(f.modulus_margin), "-")
                .bound(
                    ">= 0.5 (Sec. 4.4.4)",
                    f.modulus_margin >= req.min_modulus_margin,
                ),
        );
    }
    rows
}

/// The frequency-domain rows (requirements 1-3) of one loop gain.
fn loop_rows(
    subject: &str,
    l: &TransferFunction,
    req: &Requirements,
    bands: bool,
) -> Result<Vec<Row>, CheckError> {
    let rep = analyze_loop(l, req)?;
    let m = &rep.margins;
    let mut rows = margin_rows(
        subject,
        &MarginFigures {
            stable: m.closed_loop_stable,
            stable_bound: "all poles in the left half plane",
            up_db: m.upward_gain_margin.map(|g| g.db),
            down_db: m.downward_gain_margin.map(|g| g.db),
            phase_margin_deg: m.phase_margin_deg,
            crossover_hz: m.crossover_hz(),
            modulus_margin: m.modulus_margin,
        },
        req,
    );
    if bands {
        let s = rep.sensitivity_in_band.db();
        let t = rep.complementary_above_band.db();
        rows.push(
            Row::new(2, subject, "max |S| up to 2 Hz")
                .value(Some(s), "dB")
                .bound("<= -14 dB", s <= req.max_sensitivity_db),
        );
        rows.push(
            Row::new(3, subject, "max |T| above 100 Hz")
                .value(Some(t), "dB")
                .bound("<= -14 dB", t <= req.max_complementary_db),
        );
    }
    Ok(rows)
}

fn tf(num: Vec<f64>, den: Vec<f64>) -> Result<TransferFunction, CheckError> {
    Ok(TransferFunction::try_new(
        Polynomial::new(num),
        Polynomial::new(den),
    )?)
}

/// The yaw loop of a state feedback: L = (k_ψz + k_dψz s) g / s².
fn yaw_feedback_loop(
    lin: &LinearModel,
    k: &SMatrix<f64, 3, 10>,
    m: &Matrix3<f64>,
) -> Result<TransferFunction, CheckError> {
    let g = (lin.b * m)[(9, 2)];
    tf(vec![k[(2, 9)] * g, k[(2, 4)] * g], vec![1.0, 0.0, 0.0])
}

fn inverse_step_row(pitch_rad: &[f64], peak_nm: f64, how: &str) -> Row {
    let settle = settling_time_s(pitch_rad, 0.0, SETTLING_BAND_RAD, DT_S);
    let overshoot =
        pitch_rad.iter().copied().fold(0.0f64, f64::min).abs() / INVERSE_STEP_RAD * 100.0;
    Row::new(4, "inverse step, pitch", "settling time (0.5 deg)")
        .value(settle, "s")
        .bound("2-4 s", settle.is_some_and(|t| (2.0..=4.0).contains(&t)))
        .note(format!(
            "{how}; overshoot {overshoot:.1}%; peak wheel torque {peak_nm:.2} N m"
        ))
}

fn saturation_rows(peaks_nm: &[(f64, f64)], max_torque_nm: f64) -> Vec<Row> {
    peaks_nm
        .iter()
        .map(|(amp, peak)| {
            Row::new(
                5,
                &format!("roll disturbance {amp:.0} deg, 0.5 Hz"),
                "peak wheel torque",
            )
            .value(Some(*peak), "N m")
            .bound(&format!("<= {max_torque_nm} N m"), *peak <= max_torque_nm)
            .note(if *peak <= 1.74 {
                "within the nominal 1.74 N m"
            } else {
                "above the nominal 1.74 N m"
            })
        })
        .collect()
}

/// The singular values of the MIMO loop of a state feedback broken at all
/// three plant inputs, L(jω) = K (jωI − A)⁻¹ B: the largest singular value
/// of S = (I + L)⁻¹ up to `band_s_hz`, of T = L (I + L)⁻¹ above `band_t_hz`,
/// and the least singular value of I + L over all frequencies (the
/// multivariable modulus margin).
pub fn mimo_state_feedback_figures(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    band_s_hz: f64,
    band_t_hz: f64,
) -> (f64, f64, f64) {
    use nalgebra::Complex;
    let n = a.nrows();
    let m = b.ncols();
    let to_c = |x: &DMatrix<f64>| x.map(|v| Complex::new(v, 0.0));
    let (ac, bc, kc) = (to_c(a), to_c(b), to_c(k));
    let mut s_max: f64 = 0.0;
    let mut t_max: f64 = 0.0;
    let mut modulus = f64::INFINITY;
    for i in 0..=400 {
        let f_hz = 10f64.powf(-3.0 + 6.0 * i as f64 / 400.0);
        let jw = Complex::new(0.0, 2.0 * PI * f_hz);
        let m_jw = DMatrix::<Complex<f64>>::identity(n, n) * jw - &ac;
        let Some(x) = m_jw.lu().solve(&bc) else {
            continue;
        };
        let l = &kc * x;
        let i_plus_l = DMatrix::<Complex<f64>>::identity(m, m) + &l;
        let sv = i_plus_l.clone().singular_values();
        let min_sv = sv.iter().copied().fold(f64::INFINITY, f64::min);
        modulus = modulus.min(min_sv);
        if f_hz <= band_s_hz && min_sv > 0.0 {
            s_max = s_max.max(1.0 / min_sv);
        }
        if f_hz >= band_t_hz
            && let Some(inv) = i_plus_l.try_inverse()
        {
            let t = &l * inv;
            t_max = t_max.max(t.singular_values().iter().copied().fold(0.0, f64::max));
        }
    }
    (s_max, t_max, modulus)
}

fn db(x: f64) -> f64 {
    20.0 * x.log10()
}

/// The LQR's linear inverse step (Sec. 4.3.2): from a pitch of 10°, the
/// closed loop ẋ = (A − BK) x at 1 ms for 15 s.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseStep {
    /// The sample time \[s\].
    pub dt_s: f64,
    /// The pitch at each sample \[rad\].
    pub pitch_rad: Vec<f64>,
    /// The largest wheel torque asked for \[N m\].
    pub peak_wheel_nm: f64,
}

impl InverseStep {
    /// The settling time into ±0.5° (requirement 4), `None` if never.
    pub fn settling_time_s(&self) -> Option<f64> {
        settling_time_s(&self.pitch_rad, 0.0, SETTLING_BAND_RAD, self.dt_s)
    }
}

/// The inverse step of the LQR `gains` on `model`'s linearization.
pub fn lqr_inverse_step(model: &BallBot, gains: &LqrGains) -> Result<InverseStep, CheckError> {
    let lin = LinearModel::upright(model)?;
    let a = DMatrix::from_fn(10, 10, |i, j| lin.a[(i, j)]);
    let b = DMatrix::from_fn(10, 3, |i, j| lin.b[(i, j)]);
    let k = DMatrix::from_fn(3, 10, |i, j| gains.k[(i, j)]);
    let sim = Sampled::new(&(&a - &b * &k), &DVector::zeros(10), DT_S)?;
    let mut x0 = DVector::zeros(10);
    x0[2] = INVERSE_STEP_RAD;
    let xs = sim.run(&x0, HORIZON_S, |_| 0.0);
    Ok(InverseStep {
        dt_s: DT_S,
        pitch_rad: xs.iter().map(|x| x[2]).collect(),
        peak_wheel_nm: xs.iter().map(|x| (&k * x).amax()).fold(0.0, f64::max),
    })
}

/// The LQR's requirement table.
pub fn check_lqr(
    model: &BallBot,
    config: &LqrConfig,
    max_torque_nm: f64,
) -> Result<(Report, LqrGains), CheckError> {
    let gains = design_lqr(model, config)?;
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let plane = Plane::y(&lin, &m);
    let att = Requirements::attitude();
    let mut rows = loop_rows(
        "LQR, loop at the pitch input",
        &state_feedback_loop(plane, &gains.k_decoupled)?,
        &att,
        true,
    )?;
    rows.extend(loop_rows(
        "LQR, pitch PD loop (Sec. 4.3.4)",
        &pitch_pd_loop(plane, &gains.k_decoupled)?,
        &att,
        true,
    )?);
    rows.extend(loop_rows(
        "LQR, loop at the yaw input",
        &yaw_feedback_loop(&lin, &gains.k_decoupled, &m)?,
        &att,
        true,
    )?);
    // The linear closed loop ẋ = (A − BK) x − B K e_ψy w, τ = −K (x + e_ψy w).
    let a = DMatrix::from_fn(10, 10, |i, j| lin.a[(i, j)]);
    let b = DMatrix::from_fn(10, 3, |i, j| lin.b[(i, j)]);
    let k = DMatrix::from_fn(3, 10, |i, j| gains.k[(i, j)]);
    let (s_max, t_max, modulus) = mimo_state_feedback_figures(&a, &b, &k, 2.0, 100.0);
    let subject = "LQR, all three inputs (MIMO)";
    rows.push(
        Row::new(1, subject, "least singular value of I + L")
            .value(Some(modulus), "-")
            .bound(">= 0.5 (gain margin >= 6 dB)", modulus >= 0.5)
            .note("1 for any LQR (Kalman's inequality)"),
    );
    rows.push(
        Row::new(2, subject, "max singular value of S up to 2 Hz")
            .value(Some(db(s_max)), "dB")
            .bound("<= -14 dB", db(s_max) <= -14.0),
    );
    rows.push(
        Row::new(3, subject, "max singular value of T above 100 Hz")
            .value(Some(db(t_max)), "dB")
            .bound("<= -14 dB", db(t_max) <= -14.0),
    );
    let a_cl = &a - &b * &k;
    let b_w: DVector<f64> = -(&b * k.column(3));
    let sim = Sampled::new(&a_cl, &b_w, DT_S)?;
    let step = lqr_inverse_step(model, &gains)?;
    rows.push(inverse_step_row(
        &step.pitch_rad,
        step.peak_wheel_nm,
        "linear model from an initial pitch of 10 deg (Sec. 4.3.2)",
    ));
    let peaks: Vec<(f64, f64)> = DISTURBANCE_AMPLITUDES_DEG
        .iter()
        .map(|&amp| {
            let w = |t: f64| amp.to_radians() * (2.0 * PI * DISTURBANCE_HZ * t).sin();
            let xs = sim.run(&DVector::zeros(10), DISTURBANCE_S, w);
            let peak = xs
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    let mut xm = x.clone();
                    xm[3] += w(i as f64 * DT_S);
                    (&k * xm).amax()
                })
                .fold(0.0, f64::max);
            (amp, peak)
        })
        .collect();
    rows.extend(saturation_rows(&peaks, max_torque_nm));
    Ok((
        Report {
            controller: "lqr".into(),
            design: None,
            kinematics: model.kinematics().name().into(),
            rows,
        },
        gains,
    ))
}

/// Which loop a Bode plot shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopName {
    /// The pitch loop (the LQR: broken at the pitch input).
    Pitch,
    /// The yaw loop.
    Yaw,
    /// The SISO position loop (the LQR has none of its own).
    Position,
}

/// The LQR's loop gains: `(pitch input, yaw input)`.
pub fn lqr_loop(
    model: &BallBot,
    config: &LqrConfig,
    which: LoopName,
) -> Result<Option<TransferFunction>, CheckError> {
    let gains = design_lqr(model, config)?;
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    Ok(match which {
        LoopName::Pitch => Some(state_feedback_loop(Plane::y(&lin, &m), &gains.k_decoupled)?),
        LoopName::Yaw => Some(yaw_feedback_loop(&lin, &gains.k_decoupled, &m)?),
        LoopName::Position => None,
    })
}

/// The SISO design's loop gain.
pub fn siso_loop(
    model: &BallBot,
    spec: &SisoSpec,
    which: LoopName,
) -> Result<TransferFunction, CheckError> {
    let design = design_siso(&bbr_robot::assemble::siso_plants(model)?, spec)?;
    Ok(match which {
        LoopName::Pitch => design.pitch_loop,
        LoopName::Yaw => design.yaw_loop,
        LoopName::Position => design.position_loop,
    })
}

/// The SISO controllers' requirement table.
pub fn check_siso(
    model: &BallBot,
    spec: &SisoSpec,
    max_torque_nm: f64,
) -> Result<(Report, SisoDesign), CheckError> {
    let plants = bbr_robot::assemble::siso_plants(model)?;
    let design = design_siso(&plants, spec)?;
    let att = Requirements::attitude();
    let mut rows = loop_rows("SISO pitch loop", &design.pitch_loop, &att, true)?;
    rows.extend(loop_rows("SISO yaw loop", &design.yaw_loop, &att, true)?);
    rows.extend(loop_rows(
        "SISO position loop",
        &design.position_loop,
        &Requirements::position(),
        false,
    )?);
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let plane = Plane::x(&lin, &m);
    let Cascade { a, b_w, tau, tau_w } = cascade(
        plane,
        &design.roll.transfer_function(),
        &design.position_controller,
    )?;
    let wheel_per_tau_y = m.column(1).amax();
    let sim = Sampled::new(&a, &b_w, DT_S)?;
    let mut z0 = DVector::zeros(a.nrows());
    z0[1] = INVERSE_STEP_RAD;
    let zs = sim.run(&z0, HORIZON_S, |_| 0.0);
    let roll: Vec<f64> = zs.iter().map(|z| z[1]).collect();
    let step_peak = zs.iter().map(|z| tau.dot(z).abs()).fold(0.0, f64::max) * wheel_per_tau_y;
    rows.push(inverse_step_row(
        &roll,
        step_peak,
        "linear cascade (attitude and position loops) from an initial tilt of 10 deg",
    ));
    let peaks: Vec<(f64, f64)> = DISTURBANCE_AMPLITUDES_DEG
        .iter()
        .map(|&amp| {
            let w = |t: f64| amp.to_radians() * (2.0 * PI * DISTURBANCE_HZ * t).sin();
            let zs = sim.run(&DVector::zeros(a.nrows()), DISTURBANCE_S, w);
            let peak = zs
                .iter()
                .enumerate()
                .map(|(i, z)| (tau.dot(z) + tau_w * w(i as f64 * DT_S)).abs())
                .fold(0.0, f64::max)
                * wheel_per_tau_y;
            (amp, peak)
        })
        .collect();
    rows.extend(saturation_rows(&peaks, max_torque_nm));
    Ok((
        Report {
            controller: "siso".into(),
            design: None,
            kinematics: model.kinematics().name().into(),
            rows,
        },
        design,
    ))
}

/// The margins of a loop gain.
pub fn loop_margins(l: &TransferFunction) -> Result<bbr_core::lti::freq::Margins, CheckError> {
    Ok(
        bbr_core::lti::freq::margins(l, &bbr_core::lti::freq::FrequencyGrid::covering(l))
            .map_err(bbr_core::siso::design::DesignError::from)?,
    )
}
