//! The nonlinear worst case: the inverse step (an initial tilt of 10°) of
//! the robot with the nominal controller and saturated wheel torques
//! (Sec. 6.1.4, point 3; Fig. 6.4, 6.6, 6.8, 6.12, 6.14, 6.16).
//!
//! This is the idealized loop: the controller sees the true state, there is
//! no sensor, no noise, no estimator and no motor model; the full simulator
//! (`bbr sim`) is a separate tool. The plant is the nonlinear 3D model,
//! RK4 at 1 kHz: the singularity-free pose form for the physical kinematics,
//! the Euler form for the thesis's. The controller runs at 200 Hz with a
//! zero-order hold: the LQR as u = sat(−K x) with the continuous gain K, the
//! SISO cascade as the discrete law of `bbr_core::control::SisoLaw` (or its
//! attitude leads alone, as the thesis's chapter 6 runs are made "without
//! position control"), its virtual torques through the decoupling matrix M;
//! each wheel's torque is clipped at ±3.75 N m.
//!
//! "Balances" means: the tilt stays under 20° for the whole run and ends
//! within 1°.

use super::AnalyzeError;
use super::point::{Controller, Nominal};
use bbr_core::control::{ControlLaw, Reference, SisoLaw};
use bbr_core::lti::ss::DiscreteStateSpace;
use bbr_core::lti::tustin::{Prewarp, tustin_state_space};
use bbr_plant::model3d::{State, Torques};
use bbr_plant::pose_model::{PoseBallBot, PoseState};
use bbr_plant::{BallBot, Kinematics, ModelParams, rk4_step};
use nalgebra::Vector3;
use serde::Serialize;

/// How the inverse step is run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepOptions {
    /// Initial pitch ψx \[deg\] (Sec. 6.1.4: 10°).
    pub initial_pitch_deg: f64,
    /// Length of the run \[s\].
    pub duration_s: f64,
    /// Integration step \[s\] (1 ms).
    pub dt_s: f64,
    /// Control period \[s\] (5 ms, 200 Hz).
    pub control_period_s: f64,
    /// Each wheel's torque limit \[N m\] (3.75).
    pub max_torque_nm: f64,
    /// The tilt must stay under this \[deg\] (20).
    pub tilt_limit_deg: f64,
    /// ... and end within this \[deg\] (1).
    pub final_band_deg: f64,
    /// Whether the SISO position loops run (the LQR always uses its whole K).
    /// The thesis's chapter 6 runs are without position control.
    pub siso_position_control: bool,
    /// Whether to keep the trace (one sample per control period).
    pub record: bool,
    /// The plant simulated.
    pub plant: PlantForm,
}

/// Which plant the inverse step runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantForm {
    /// The nonlinear 3D model.
    #[default]
    Nonlinear,
    /// Its linearization at the upright position (with the same saturation).
    Linear,
}

impl Default for StepOptions {
    fn default() -> Self {
        Self {
            initial_pitch_deg: 10.0,
            duration_s: 10.0,
            dt_s: 1e-3,
            control_period_s: 5e-3,
            max_torque_nm: bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM,
            tilt_limit_deg: 20.0,
            final_band_deg: 1.0,
            siso_position_control: false,
            record: false,
            plant: PlantForm::Nonlinear,
        }
    }
}

/// One sample of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TracePoint {
    /// Time \[s\].
    pub t_s: f64,
    /// Pitch ψx \[deg\].
    pub pitch_deg: f64,
    /// Tilt of the body's axis from the vertical \[deg\].
    pub tilt_deg: f64,
    /// The wheel torques the controller asks for \[N m\].
    pub demanded_nm: [f64; 3],
    /// The wheel torques applied (clipped) \[N m\].
    pub applied_nm: [f64; 3],
}

/// What the inverse step gives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepOutcome {
    /// Tilt under the limit throughout and within the band at the end.
    pub balances: bool,
    /// The largest tilt \[deg\].
    pub max_tilt_deg: f64,
    /// The tilt at the end \[deg\] (at the fall when the run was stopped).
    pub final_tilt_deg: f64,
    /// The largest wheel torque the controller asked for \[N m\].
    pub peak_demanded_nm: f64,
    /// The largest wheel torque applied \[N m\] (at most the limit).
    pub peak_applied_nm: f64,
    /// How long at least one wheel was saturated \[s\].
    pub saturated_s: f64,
    /// The tilt \[deg\] at which the model broke down (its mass matrix
    /// ceased to be positive definite: the parameters describe no body),
    /// `None` when it did not.
    pub breakdown_tilt_deg: Option<f64>,
    /// The samples, when recorded.
    #[serde(skip)]
    pub trace: Vec<TracePoint>,
}

/// The plant in the form that suits its kinematics.
enum Plant {
    Linear(Box<bbr_plant::LinearModel>, State),
    Euler(BallBot, State),
    Pose(PoseBallBot, PoseState, State),
}

impl Plant {
    fn new(
        params: &ModelParams,
        kinematics: Kinematics,
        form: PlantForm,
        x0: &State,
    ) -> Result<Self, AnalyzeError> {
        let euler = BallBot::new(*params, kinematics);
        if form == PlantForm::Linear {
            let lin = bbr_plant::LinearModel::upright(&euler)
                .map_err(|e| AnalyzeError::Nominal(e.to_string()))?;
            return Ok(Plant::Linear(Box::new(lin), *x0));
        }
        Ok(match kinematics {
            Kinematics::Physical => {
                let pose = PoseBallBot::new(*params);
                Plant::Pose(pose, PoseBallBot::from_euler(&euler, x0), *x0)
            }
            Kinematics::Thesis => Plant::Euler(euler, *x0),
        })
    }

    /// The state in Euler coordinates (what the controller sees).
    fn state(&self) -> State {
        match self {
            Plant::Euler(_, x) | Plant::Linear(_, x) => *x,
            Plant::Pose(_, _, e) => *e,
        }
    }

    fn step(&mut self, u: &Torques, dt_s: f64) {
        match self {
            Plant::Euler(m, x) => *x = rk4_step(m, x, u, dt_s),
            Plant::Linear(m, x) => *x = rk4_step(m.as_ref(), x, u, dt_s),
            Plant::Pose(m, x, e) => {
                *x = rk4_step(m, x, u, dt_s);
                *e = PoseBallBot::to_euler(x, e);
            }
        }
    }

    fn tilt_rad(&self) -> f64 {
        match self {
            Plant::Euler(_, x) | Plant::Linear(_, x) => {
                (x[2].cos() * x[3].cos()).clamp(-1.0, 1.0).acos()
            }
            Plant::Pose(_, x, _) => PoseBallBot::tilt_rad(x),
        }
    }
}

/// The attitude leads of the SISO design alone (no position loops), Tustin
/// at the loop rate as in `SisoLaw`.
struct AttitudeLaw {
    pitch: DiscreteStateSpace<1>,
    roll: DiscreteStateSpace<1>,
    yaw: DiscreteStateSpace<1>,
}

impl AttitudeLaw {
    fn new(n: &Nominal, dt_s: f64) -> Result<Self, AnalyzeError> {
        let d = &n.siso;
        let lead = |t: &bbr_core::siso::lead::LeadCompensator| {
            tustin_state_space::<1>(
                &t.transfer_function(),
                dt_s,
                Prewarp::AtHz(t.bandwidth_hz()),
            )
            .map_err(|e| AnalyzeError::Numerics(format!("attitude lead: {e}")))
        };
        Ok(Self {
            pitch: lead(&d.pitch)?,
            roll: lead(&d.roll)?,
            yaw: lead(&d.yaw)?,
        })
    }
}

impl ControlLaw for AttitudeLaw {
    fn update(&mut self, x: &bbr_core::control::StateVector, r: &Reference) -> Vector3<f64> {
        Vector3::new(
            self.pitch.step(r.state[2] - x[2]),
            self.roll.step(r.state[3] - x[3]),
            self.yaw.step(r.state[4] - x[4]),
        )
    }

    fn reset(&mut self) {
        self.pitch.reset();
        self.roll.reset();
        self.yaw.reset();
    }
}

/// The wheel torques a controller asks for.
enum Law {
    Lqr,
    Siso(Box<dyn ControlLaw + Send>),
}

/// Runs the inverse step of `controller`, designed at `nominal`, on the
/// nonlinear robot with `params`.
pub fn inverse_step(
    nominal: &Nominal,
    controller: Controller,
    params: &ModelParams,
    opts: &StepOptions,
) -> Result<StepOutcome, AnalyzeError> {
    let mut x0 = State::zeros();
    x0[2] = opts.initial_pitch_deg.to_radians();
    let mut plant = Plant::new(params, nominal.kinematics, opts.plant, &x0)?;
    let mut law = match controller {
        Controller::Lqr => Law::Lqr,
        Controller::Siso if opts.siso_position_control => Law::Siso(Box::new(SisoLaw::new(
            &nominal.siso,
            opts.control_period_s,
        )?)),
        Controller::Siso => Law::Siso(Box::new(AttitudeLaw::new(nominal, opts.control_period_s)?)),
    };
    let substeps = ((opts.control_period_s / opts.dt_s).round() as usize).max(1);
    let ticks = (opts.duration_s / opts.control_period_s).round() as usize;
    let limit = opts.max_torque_nm;
    let reference = Reference::default();
    let mut out = StepOutcome {
        balances: false,
        max_tilt_deg: 0.0,
        final_tilt_deg: plant.tilt_rad().to_degrees(),
        peak_demanded_nm: 0.0,
        peak_applied_nm: 0.0,
        saturated_s: 0.0,
        breakdown_tilt_deg: None,
        trace: Vec::with_capacity(if opts.record { ticks + 1 } else { 0 }),
    };
    let fallen_deg = 80.0_f64.max(opts.tilt_limit_deg);
    let mut fell = false;
    for tick in 0..ticks {
        let x = plant.state();
        let demanded: Torques = match &mut law {
            Law::Lqr => -(nominal.lqr.k * x),
            Law::Siso(l) => nominal.decoupling * l.update(&x, &reference),
        };
        let applied = demanded.map(|t| t.clamp(-limit, limit));
        let tilt = plant.tilt_rad().to_degrees();
        out.peak_demanded_nm = out.peak_demanded_nm.max(demanded.amax());
        out.peak_applied_nm = out.peak_applied_nm.max(applied.amax());
        if demanded.amax() > limit {
            out.saturated_s += opts.control_period_s;
        }
        if opts.record {
            out.trace.push(TracePoint {
                t_s: tick as f64 * opts.control_period_s,
                pitch_deg: x[2].to_degrees(),
                tilt_deg: tilt,
                demanded_nm: [demanded[0], demanded[1], demanded[2]],
                applied_nm: [applied[0], applied[1], applied[2]],
            });
        }
        for _ in 0..substeps {
            plant.step(&applied, opts.dt_s);
        }
        let after = plant.tilt_rad().to_degrees();
        if !plant.state().iter().all(|v| v.is_finite()) || !after.is_finite() {
            out.breakdown_tilt_deg = Some(tilt);
            out.max_tilt_deg = f64::NAN;
            out.final_tilt_deg = f64::NAN;
            fell = true;
            break;
        }
        out.max_tilt_deg = out.max_tilt_deg.max(after);
        out.final_tilt_deg = after;
        if after > fallen_deg {
            fell = true;
            break;
        }
    }
    out.balances = !fell
        && out.max_tilt_deg < opts.tilt_limit_deg
        && out.final_tilt_deg.abs() <= opts.final_band_deg;
    Ok(out)
}

/// The tilt (pitch ψx) \[deg\] up to which the mass matrix of the model
/// with `params` stays positive definite, on a 0.05° scan from upright to
/// 90°: `Some(0.0)` when it is not even upright, `None` when it is up to 90°.
pub fn positive_definite_up_to_deg(params: &ModelParams, kinematics: Kinematics) -> Option<f64> {
    let model = BallBot::new(*params, kinematics);
    let mut last_ok = None;
    for i in 0..=1800 {
        let deg = i as f64 * 0.05;
        let mut q = bbr_plant::model3d::Coords::zeros();
        q[2] = deg.to_radians();
        if model.mass_matrix(&q).cholesky().is_none() {
            return Some(last_ok.unwrap_or(0.0));
        }
        last_ok = Some(deg);
    }
    None
}
