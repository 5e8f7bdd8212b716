//! Builds the control loop from the configuration and the run's choices:
//! the same assembly for `bbr sim` and the daemon.

use super::control_loop::{ControlLoop, ControllerKind, Law};
use super::estimator::{
    AccelCompensation, Estimator, EstimatorKind, EstimatorSetup, TiltAxisModel,
};
use super::mpc::{InlinePlanner, MpcConfig, MpcPlacement, MpcTracker, PlanSource, planner_for};
use super::reference_plan::ReferencePlan;
use super::safety::{Safety, SafetyLimits};
use super::settings::SisoDesignKind;
use super::supervisor::Supervisor;
use crate::lqr_design::{LqrConfig, design as design_lqr};
use bbr_core::control::{Allocation, AllocationMethod, LqrLaw, SisoLaw};
use bbr_core::estimate::BallAxisModel;
use bbr_core::filter::fir_design::thesis_torque_fir;
use bbr_core::reference::ReferenceLimits;
use bbr_core::siso::design::{SisoSpec, design_siso};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, LinearModel};
use nalgebra::SMatrix;

/// The run's choices.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopChoices {
    /// The controller.
    pub controller: ControllerKind,
    /// Which SISO cascade (`[controller] siso_design`).
    pub siso_design: SisoDesignKind,
    /// The estimator.
    pub estimator: EstimatorKind,
    /// The FIR torque filter of Sec. 5.1.2 on or off.
    pub torque_filter: bool,
    /// Average the tick's oversampled gyro samples (Sec. 5.1.2).
    pub average_gyro: bool,
    /// Discrete LQR gains to use (from a gains file); designed from the
    /// config when `None`.
    pub lqr_gains: Option<SMatrix<f64, 3, 10>>,
    /// Flip the LQR's sign (to show that the checks tell a broken controller).
    pub flip_lqr_sign: bool,
    /// Feed the reference acceleration forward in the LQR (beyond the thesis).
    pub lqr_feedforward: bool,
    /// How wheel torques beyond the motors' limit are handled (default:
    /// each wheel clipped on its own).
    pub allocation: AllocationMethod,
    /// How the attitude filters' accelerometer is compensated for the
    /// IMU's own acceleration (beyond the thesis; default: the linear model).
    pub accel_compensation: AccelCompensation,
    /// The MPC's settings (the `[mpc]` section), for `ControllerKind::Mpc`.
    pub mpc: MpcConfig,
    /// The motors' limit, per wheel (`[motors] max_torque_nm`) \[N m\].
    pub max_torque_nm: f64,
    /// The torque scales and the IMU's level offset the loop undoes
    /// (`[motors] torque_scale`, `[controller] imu_level_offset_deg`).
    pub calibration: crate::calibration::Calibration,
}

impl Default for LoopChoices {
    fn default() -> Self {
        Self {
            controller: ControllerKind::Lqr,
            siso_design: SisoDesignKind::default(),
            estimator: EstimatorKind::Complementary,
            torque_filter: false,
            average_gyro: true,
            lqr_gains: None,
            flip_lqr_sign: false,
            lqr_feedforward: true,
            allocation: AllocationMethod::Clip,
            accel_compensation: AccelCompensation::default(),
            mpc: MpcConfig::default(),
            max_torque_nm: bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM,
            calibration: crate::calibration::Calibration::default(),
        }
    }
}

/// The SISO design `kind` (Sec. 4.4) for these plants, with the
/// feedforward gain set to the inverse of the low-frequency gain of
/// ψ → x_S (the thesis tuned 0.25 by hand for its plant, whose gain is
/// 1/4.029 = 0.248; on the physical plant the same rule gives 0.146).
pub fn siso_spec_for(
    plants: &bbr_core::siso::design::SisoPlants,
    kind: SisoDesignKind,
) -> SisoSpec {
    let mut spec = kind.spec();
    let num = plants.angle_to_position.num().coeffs();
    let k_lf = num[num.len() - 1];
    if k_lf.is_finite() && k_lf.abs() > 1e-9 {
        spec.feedforward.gain = 1.0 / k_lf;
    }
    spec
}

/// The LQR's reference feedforward for `model`'s linearization: in each
/// plane ψ̈ = a ψ + b τ and p̈ = c ψ + d τ, so a steady lean ψ* needs
/// τ* = −(a/b) ψ* and accelerates the ball at (c − d a/b) ψ*.
pub fn lqr_feedforward(model: &BallBot) -> anyhow::Result<bbr_core::control::LqrFeedforward> {
    let p = model.params();
    let lin = LinearModel::upright(model)?;
    let bm = lin.b * decoupling_matrix(p.alpha_rad, p.beta_rad);
    // x plane: ψy (3), ẍ (5), ψ̈y (8), τy (1); y plane: ψx (2), ÿ (6), ψ̈x (7), τx (0).
    let plane = |psi: usize, acc: usize, ang: usize, tau: usize| {
        let (a, b) = (lin.a[(ang, psi)], bm[(ang, tau)]);
        let (c, d) = (lin.a[(acc, psi)], bm[(acc, tau)]);
        let torque_per_tilt = -a / b;
        let accel_per_tilt = c + d * torque_per_tilt;
        (1.0 / accel_per_tilt, torque_per_tilt)
    };
    let (tx, qx) = plane(3, 5, 8, 1);
    let (ty, qy) = plane(2, 6, 7, 0);
    if !(tx.is_finite() && ty.is_finite() && qx.is_finite() && qy.is_finite()) {
        anyhow::bail!("the linear model gives no finite feedforward");
    }
    Ok(bbr_core::control::LqrFeedforward {
        tilt_per_accel_rad_s2_m: [tx, ty],
        torque_per_tilt_nm_rad: [qx, qy],
    })
}

/// The LQR of `choices` for `model` at the loop rate of `lqr`: the gains
/// file's or designed, its sign flipped and its feedforward on as `choices`
/// say.
fn lqr_law(model: &BallBot, lqr: &LqrConfig, choices: &LoopChoices) -> anyhow::Result<LqrLaw> {
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let k = match choices.lqr_gains {
        Some(k) => k,
        None => design_lqr(model, lqr)?.k_discrete,
    };
    let k = if choices.flip_lqr_sign { -k } else { k };
    let law = LqrLaw::from_wheel_gain(&k, &m)
        .ok_or_else(|| anyhow::anyhow!("the decoupling matrix is singular"))?;
    Ok(if choices.lqr_feedforward {
        law.with_feedforward(lqr_feedforward(model)?)
    } else {
        law
    })
}

/// Builds the control law `kind` (LQR, SISO or none) for `model`, with the
/// choices' LQR gains, sign and feedforward: what a controller switch at
/// run time (and its replay) puts in place. The MPC needs its planner:
/// [`build_mpc_loop`].
pub fn build_law(
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    kind: ControllerKind,
) -> anyhow::Result<Law> {
    Ok(match kind {
        ControllerKind::None => Law::None,
        ControllerKind::Lqr => Law::Lqr(lqr_law(model, lqr, choices)?),
        ControllerKind::Siso => {
            let plants = siso_plants(model)?;
            let design = design_siso(&plants, &siso_spec_for(&plants, choices.siso_design))?;
            Law::Siso(Box::new(SisoLaw::new(&design, 1.0 / lqr.loop_rate_hz)?))
        }
        ControllerKind::Mpc => {
            anyhow::bail!("the MPC is built with its planner (build_mpc_loop), not on its own")
        }
    })
}

/// Builds the loop for `model` (the controller is designed on it).
pub fn build_loop(
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    profile: &SensorProfile,
) -> anyhow::Result<ControlLoop> {
    build_loop_with(model, lqr, choices, profile, None)
}

/// Builds an MPC loop (whatever `choices.controller` says) whose plans come
/// from `source` (for example the daemon's planner thread, started by the caller on a
/// planner of its own).
pub fn build_mpc_loop(
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    profile: &SensorProfile,
    source: PlanSource,
) -> anyhow::Result<ControlLoop> {
    let choices = LoopChoices {
        controller: ControllerKind::Mpc,
        ..choices.clone()
    };
    build_loop_with(model, lqr, &choices, profile, Some(source))
}

fn build_loop_with(
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    profile: &SensorProfile,
    mpc_source: Option<PlanSource>,
) -> anyhow::Result<ControlLoop> {
    let p = model.params();
    let dt_s = 1.0 / lqr.loop_rate_hz;
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let lqr_law = || lqr_law(model, lqr, choices);
    let law = match choices.controller {
        ControllerKind::Mpc => {
            let cfg = &choices.mpc;
            cfg.validate(lqr.loop_rate_hz)?;
            let source = match mpc_source {
                Some(source) => source,
                None => {
                    // On the loop's clock a wall-clock time limit would
                    // make the run depend on the machine: the iteration
                    // limit alone bounds the solve.
                    let inline = MpcConfig {
                        time_limit_s: f64::INFINITY,
                        ..cfg.clone()
                    };
                    let planner = Box::new(planner_for(model, &inline)?);
                    let ticks = cfg.ticks_per_plan(lqr.loop_rate_hz);
                    PlanSource::Inline(match cfg.planner {
                        MpcPlacement::Tick => {
                            InlinePlanner::spread(planner, ticks, cfg.iterations_per_tick)
                        }
                        // The daemon starts the thread and hands the loop
                        // its end (`build_mpc_loop`); elsewhere (`bbr sim`)
                        // the whole plan is made in its tick, on the
                        // loop's clock: deterministic.
                        MpcPlacement::Thread => InlinePlanner::new(planner, ticks),
                    })
                }
            };
            Law::Mpc(Box::new(MpcTracker::new(
                lqr_law()?,
                source,
                cfg.max_plan_age_s,
                cfg.horizon_steps,
            )))
        }
        kind => build_law(model, lqr, choices, kind)?,
    };
    let lin = LinearModel::upright(model)?;
    let bm = lin.b * m;
    let vib_var: f64 = profile
        .imu
        .gyro_vibration
        .iter()
        .map(|v| v.std_rad_s * v.std_rad_s)
        .sum();
    let raw_rate = if profile.imu.oversampling {
        profile.imu.raw_rate_hz
    } else {
        profile.imu.rate_hz
    };
    let gyro_density =
        (profile.imu.gyro_white_rad_s_sqrt_hz.powi(2) + vib_var / (0.5 * raw_rate)).sqrt();
    let setup = EstimatorSetup {
        dt_s,
        r_s_m: p.r_s,
        r_w_m: p.r_w,
        decoupling: m,
        x_axis: BallAxisModel {
            accel_per_tilt_m_s2_rad: lin.a[(5, 3)],
            accel_per_torque_m_s2_nm: bm[(5, 1)],
        },
        y_axis: BallAxisModel {
            accel_per_tilt_m_s2_rad: lin.a[(6, 2)],
            accel_per_torque_m_s2_nm: bm[(6, 0)],
        },
        g_m_s2: p.g,
        gyro_noise_density_rad_s_sqrt_hz: gyro_density.max(1e-5),
        accel_noise_m_s2: profile.imu.accel_white_std_m_s2,
        average_gyro: choices.average_gyro,
        // x plane: ψ̈y (8) from ψy (3) and τy (1); y plane: ψ̈x (7), ψx (2), τx (0).
        x_tilt: TiltAxisModel {
            angular_accel_per_tilt_s2: lin.a[(8, 3)],
            angular_accel_per_torque_rad_s2_nm: bm[(8, 1)],
        },
        y_tilt: TiltAxisModel {
            angular_accel_per_tilt_s2: lin.a[(7, 2)],
            angular_accel_per_torque_rad_s2_nm: bm[(7, 0)],
        },
        imu_position_body_m: nalgebra::Vector3::from(profile.imu.position_body_m),
        accel_compensation: choices.accel_compensation,
        torque_delay_ticks: profile.motor.delay_samples,
    };
    let estimator = Estimator::new(choices.estimator, &setup)?;
    let fir = if choices.torque_filter {
        Some(thesis_torque_fir()?)
    } else {
        None
    };
    let allocation = Allocation::new(m, choices.max_torque_nm, choices.allocation)
        .ok_or_else(|| anyhow::anyhow!("invalid torque limit or allocation settings"))?;
    Ok(
        ControlLoop::new(estimator, law, fir, allocation).with_calibration(
            crate::calibration::AppliedCalibration::new(
                &choices.calibration,
                choices.max_torque_nm,
            ),
        ),
    )
}

/// The SISO plants of a model.
pub fn siso_plants(
    model: &BallBot,
) -> Result<bbr_core::siso::design::SisoPlants, bbr_plant::ModelError> {
    let d = bbr_plant::DecoupledPlant::of(model)?;
    Ok(bbr_core::siso::design::SisoPlants {
        pitch: d.pitch,
        roll: d.roll,
        yaw: d.yaw,
        angle_to_position: d.position,
    })
}

/// Puts `control` (built by [`build_loop`] or [`build_mpc_loop`] for
/// `model`) under the safety state machine with `safety`'s limits, with
/// the other controllers it may switch to (the LQR, the SISO cascade and
/// none, but those `excluded`; the MPC only when it is the one at start)
/// and the commanded
/// reference plan within `reference`'s limits: the supervised tick of
/// `bbr sim`, `bbr run` and `bbr replay`, in idle.
pub fn supervise(
    control: ControlLoop,
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    safety: SafetyLimits,
    reference: ReferenceLimits,
    excluded: &[ControllerKind],
) -> anyhow::Result<Supervisor> {
    let mut spare: Vec<Law> = Vec::new();
    for kind in [
        ControllerKind::Lqr,
        ControllerKind::Siso,
        ControllerKind::None,
    ] {
        if kind != control.controller() && !excluded.contains(&kind) {
            spare.push(build_law(model, lqr, choices, kind)?);
        }
    }
    Ok(Supervisor::new(
        control,
        spare,
        Safety::new(safety, 1.0 / lqr.loop_rate_hz),
        ReferencePlan::new(reference),
    ))
}
