//! Requirements 1 and 2 judged on the loops as they run (issue 14): each
//! loop of the LQR and of the SISO cascade assembled by
//! [`super::implemented`] from the discrete controller that the loop runs
//! (the LQR's discrete gains, the SISO law's Tustin blocks), the plant
//! behind a zero-order hold, the computation delay, the gyro average and
//! the torque FIR. The MPC tracks its plans with the same LQR, so its
//! tracking loops are the LQR's.
//!
//! Requirement 3 (|T| above 100 Hz) has no counterpart here: the discrete
//! loop's frequencies end at the Nyquist frequency (100 Hz at 200 Hz).

use super::check::{CheckError, MarginFigures, Row, margin_rows};
use super::implemented::{
    AccelerometerModel, Block, DiscreteLoop, Implementation, Plant, assemble,
};
use super::plane::Plane;
use bbr_core::control::siso::SisoLaw;
use bbr_core::siso::design::{Requirements, SisoSpec, design_siso};
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, LinearModel};
use bbr_robot::lqr_design::{LqrConfig, design as design_lqr};

/// The implemented LQR's loops: `(subject, loop)`.
pub fn lqr_loops(
    model: &BallBot,
    config: &LqrConfig,
    imp: &Implementation,
) -> Result<Vec<(String, DiscreteLoop)>, CheckError> {
    lqr_loops_with(model, config, imp, None)
}

/// The plane's plant, its accelerometer's tilt (the measured tilt state
/// `tilt`) carrying the IMU's acceleration when `accel` is given.
fn measured(plant: Plant, tilt: usize, plane: &Plane, accel: Option<&AccelerometerModel>) -> Plant {
    match accel {
        Some(a) => plant.with_accelerometer(tilt, plane, a),
        None => plant,
    }
}

/// The block with the estimator's model compensation of the accelerometer
/// on its input `acc`, when `accel` is given.
fn compensated(
    block: Block,
    acc: usize,
    plane: &Plane,
    accel: Option<&AccelerometerModel>,
) -> Block {
    match accel {
        Some(a) if a.model_compensated => {
            let (per_tilt, per_torque) = a.coefficients(plane);
            block.with_model_compensation(acc, per_tilt, per_torque, a.compensation_delay_ticks)
        }
        _ => block,
    }
}

/// [`lqr_loops`], with the accelerometer modelled (`accel`) or taken as
/// compensated (`None`).
pub fn lqr_loops_with(
    model: &BallBot,
    config: &LqrConfig,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
) -> Result<Vec<(String, DiscreteLoop)>, CheckError> {
    let gains = design_lqr(model, config)?;
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let m_inv = m.try_inverse().ok_or(CheckError::Singular)?;
    // What the loop runs: τ̃ = −M⁻¹ K_d x.
    let k = m_inv * gains.k_discrete;
    let plane = Plane::y(&lin, &m);
    // The y plane: (y_S, ψx, ẏ_S, ψ̇x) at (1, 2, 6, 7); τx is row 0.
    let pitch = assemble(
        &measured(Plant::plane(plane), 1, &plane, accel),
        &compensated(
            Block::plane_state_feedback([k[(0, 1)], k[(0, 2)], k[(0, 6)], k[(0, 7)]], imp),
            1,
            &plane,
            accel,
        ),
        imp,
    )?;
    let g = (lin.b * m)[(9, 2)];
    let yaw = assemble(
        &Plant::yaw(g),
        &Block::yaw_state_feedback(k[(2, 4)], k[(2, 9)], imp),
        imp,
    )?;
    Ok(vec![
        ("LQR pitch input, implemented".into(), pitch),
        ("LQR yaw input, implemented".into(), yaw),
    ])
}

/// The implemented SISO cascade's loops: `(subject, loop, requirements)`.
pub fn siso_loops(
    model: &BallBot,
    spec: &SisoSpec,
    imp: &Implementation,
) -> Result<Vec<(String, DiscreteLoop, Requirements)>, CheckError> {
    siso_loops_with(model, spec, imp, None)
}

/// [`siso_loops`], with the accelerometer modelled (`accel`) or taken as
/// compensated (`None`).
pub fn siso_loops_with(
    model: &BallBot,
    spec: &SisoSpec,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
) -> Result<Vec<(String, DiscreteLoop, Requirements)>, CheckError> {
    let design = design_siso(&bbr_robot::assemble::siso_plants(model)?, spec)?;
    let law = SisoLaw::new(&design, imp.dt_s)?;
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let plane = Plane::y(&lin, &m);
    let g = (lin.b * m)[(9, 2)];
    let pitch = assemble(
        &measured(Plant::tilt(plane), 0, &plane, accel),
        &compensated(
            Block::plane_tilt_compensator(law.pitch_block(), imp),
            0,
            &plane,
            accel,
        ),
        imp,
    )?;
    let yaw = assemble(
        &Plant::yaw(g),
        &Block::yaw_compensator(law.yaw_block(), imp),
        imp,
    )?;
    let position = assemble(
        &measured(Plant::plane(plane), 1, &plane, accel),
        &compensated(
            Block::plane_cascade(law.pitch_block(), &law.position_y_block(), imp),
            1,
            &plane,
            accel,
        ),
        imp,
    )?;
    Ok(vec![
        (
            "SISO pitch loop, implemented".into(),
            pitch,
            Requirements::attitude(),
        ),
        (
            "SISO yaw loop, implemented".into(),
            yaw,
            Requirements::attitude(),
        ),
        (
            "SISO position loop, implemented".into(),
            position,
            Requirements::position(),
        ),
    ])
}

/// The implemented SISO cascade on one plane broken at the torque (its
/// position loop closed inside): the loop a torque delay meets, for the
/// delay margin; not one of the requirement check's loops, which break the
/// cascade at the tilt reference.
pub fn siso_cascade_at_torque(
    model: &BallBot,
    spec: &SisoSpec,
    imp: &Implementation,
) -> Result<DiscreteLoop, CheckError> {
    siso_cascade_at_torque_with(model, spec, imp, None)
}

/// [`siso_cascade_at_torque`], with the accelerometer modelled (`accel`)
/// or taken as compensated (`None`).
pub fn siso_cascade_at_torque_with(
    model: &BallBot,
    spec: &SisoSpec,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
) -> Result<DiscreteLoop, CheckError> {
    let design = design_siso(&bbr_robot::assemble::siso_plants(model)?, spec)?;
    let law = SisoLaw::new(&design, imp.dt_s)?;
    let lin = LinearModel::upright(model)?;
    let p = model.params();
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let plane = Plane::y(&lin, &m);
    Ok(assemble(
        &measured(Plant::plane(plane), 1, &plane, accel),
        &compensated(
            Block::plane_cascade_at_torque(law.pitch_block(), &law.position_y_block(), imp),
            1,
            &plane,
            accel,
        ),
        imp,
    )?)
}

/// Requirements 1 and 2 of one implemented loop.
pub fn rows(subject: &str, l: &DiscreteLoop, req: &Requirements, imp: &Implementation) -> Vec<Row> {
    let m = l.margins();
    let mut rows = margin_rows(
        subject,
        &MarginFigures {
            stable: m.closed_loop_stable,
            stable_bound: "all poles inside the unit circle",
            up_db: m.gain_increase_db(),
            down_db: m.gain_decrease_db(),
            phase_margin_deg: m.phase_margin_deg,
            crossover_hz: m.crossover_hz,
            modulus_margin: m.modulus_margin,
        },
        req,
    );
    rows[0].push_note(format!(
        "{}; largest |z| {:.4}",
        imp.describe(),
        m.spectral_radius
    ));
    if let Some(f) = m.gain_increase_hz {
        rows[1].push_note(format!("phase crossover {f:.3} Hz"));
    }
    if req.min_modulus_margin == 0.0 {
        let s = 20.0 * l.max_sensitivity_up_to(req.disturbance_band_hz).log10();
        rows.push(
            Row::new(2, subject, "max |S| up to 2 Hz")
                .value(Some(s), "dB")
                .bound("<= -14 dB", s <= req.max_sensitivity_db),
        );
        // The torque-noise budget: a figure of the design, no requirement.
        if let Some(g) = l.torque_noise_per_gyro() {
            rows.push(
                Row::new(3, subject, "RMS torque per gyro noise")
                    .value(Some(g), "N m/(rad/s)")
                    .bound("budget, no bound", true)
                    .note("white noise of 1 rad/s RMS on the tick's gyro rate"),
            );
        }
    }
    rows
}

/// The implemented LQR's rows.
pub fn check_lqr(
    model: &BallBot,
    config: &LqrConfig,
    imp: &Implementation,
) -> Result<Vec<Row>, CheckError> {
    let req = Requirements::attitude();
    Ok(lqr_loops(model, config, imp)?
        .iter()
        .flat_map(|(s, l)| rows(s, l, &req, imp))
        .collect())
}

/// The implemented SISO cascade's rows.
pub fn check_siso(
    model: &BallBot,
    spec: &SisoSpec,
    imp: &Implementation,
) -> Result<Vec<Row>, CheckError> {
    Ok(siso_loops(model, spec, imp)?
        .iter()
        .flat_map(|(s, l, req)| rows(s, l, req, imp))
        .collect())
}
