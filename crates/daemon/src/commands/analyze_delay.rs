//! `bbr analyze delay-margin [--controller lqr|siso|both] [--json]`: the
//! largest extra delay of the wheel torques each controller takes before it
//! loses balance, from its implemented loops and checked against the
//! nonlinear simulation ([`bbr_tools::analyze::delay_margin`]), and what is
//! left of it on the robot, after the config's computation delay and gyro
//! average.

use super::model::ModelArgs;
use anyhow::Result;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::{AccelCompensation, EstimatorKind};
use bbr_sim::run::SimSetup;
use bbr_tools::analyze::delay_margin::{
    exact_loop_delay_margin, loop_delay_margin, simulated_delay_margin,
};
use bbr_tools::design::implemented::{AccelerometerModel, Implementation};
use clap::{Args, ValueEnum};
use serde_json::json;

/// Which controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// The LQR (and the MPC, which tracks with it).
    Lqr,
    /// The SISO cascade of `[controller] siso_design`.
    Siso,
    /// Both.
    Both,
}

/// `bbr analyze delay-margin` arguments.
#[derive(Debug, Args)]
pub struct DelayMarginArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The controllers.
    #[arg(long, value_enum, default_value = "both")]
    controller: Which,
    /// The longest extra delay simulated [ms].
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u32).range(1..=500))]
    max_ms: u32,
    /// The estimator's accelerometer compensation in the simulation
    /// (default: the loop's, as `bbr sim` and `bbr run` use it).
    #[arg(long, value_enum)]
    accel_compensation: Option<bbr_robot::estimator::AccelCompensation>,
    /// One JSON object per controller.
    #[arg(long)]
    json: bool,
}

/// The loop both methods judge: 200 Hz, the complementary filter, no gyro
/// oversampling, no FIR, no computation delay (what `bbr sim` runs with
/// the sensor models off).
fn bare_loop(rate_hz: f64) -> Implementation {
    Implementation {
        dt_s: 1.0 / rate_hz,
        delay_ticks: 0,
        gyro_average: None,
        torque_fir: None,
        gamma: bbr_robot::estimator::COMPLEMENTARY_GAMMA,
        extra_delay_s: 0.0,
    }
}

/// Runs `bbr analyze delay-margin`.
pub fn run(args: &DelayMarginArgs) -> Result<()> {
    let loaded = args.model.load()?;
    let config = &loaded.config;
    let rate_hz = config.lqr.loop_rate_hz;
    let siso = config.controller.siso_design.spec();
    let robot_imp = super::design::implementation_of(
        config,
        config.controller.average_gyro,
        config.controller.torque_filter,
    )?;
    let kinds: &[ControllerKind] = match args.controller {
        Which::Lqr => &[ControllerKind::Lqr],
        Which::Siso => &[ControllerKind::Siso],
        Which::Both => &[ControllerKind::Lqr, ControllerKind::Siso],
    };
    let compensation = args
        .accel_compensation
        .unwrap_or(LoopChoices::default().accel_compensation);
    // The accelerometer as the simulation has it (the IMU where the
    // sensor models put it), compensated as the estimator does; the
    // velocity compensation is not modelled in the loops.
    let accel_with = |profile: &SensorProfile| match compensation {
        AccelCompensation::Velocity => None,
        c => Some(AccelerometerModel {
            imu_height_m: profile.imu.position_body_m[2],
            g_m_s2: loaded.model.params().g,
            model_compensated: c != AccelCompensation::None,
            compensation_delay_ticks: profile.motor.delay_samples,
        }),
    };
    // The simulation's (sensor models off) and the robot's (the thesis's
    // sensors, whose motor model's delay the estimator's history takes).
    let accel = accel_with(&SensorProfile::off());
    let robot_accel = accel_with(&SensorProfile::thesis());
    let max_s = f64::from(args.max_ms) * 1e-3;
    for &kind in kinds {
        let bare = exact_loop_delay_margin(
            &loaded.model,
            &config.lqr,
            &siso,
            kind,
            &bare_loop(rate_hz),
            accel.as_ref(),
            max_s,
        )?;
        let robot = exact_loop_delay_margin(
            &loaded.model,
            &config.lqr,
            &siso,
            kind,
            &robot_imp,
            robot_accel.as_ref(),
            max_s,
        )?;
        // The classic figure: the phase margin over the crossover's
        // angular frequency, the accelerometer taken as compensated.
        let phase = loop_delay_margin(
            &loaded.model,
            &config.lqr,
            &siso,
            kind,
            &bare_loop(rate_hz),
            None,
        )?;
        let setup = SimSetup {
            params: *loaded.model.params(),
            kinematics: loaded.model.kinematics(),
            lqr: config.lqr.clone(),
            choices: LoopChoices {
                controller: kind,
                siso_design: config.controller.siso_design,
                estimator: EstimatorKind::Complementary,
                average_gyro: false,
                torque_filter: false,
                accel_compensation: compensation,
                ..LoopChoices::default()
            },
            profile: SensorProfile::off(),
            noise_name: "off".into(),
            seed: 1,
            safety: config.safety.limits(),
            reference: config.reference.limits()?,
            effects: bbr_plant::effects::PlantEffects::off(),
            plant_params: None,
        };
        let simulated = simulated_delay_margin(&setup, args.max_ms)?;
        let bare_ms = bare.as_ref().map(|b| b.margin_s * 1e3);
        let robot_ms = robot.as_ref().map(|b| b.margin_s * 1e3);
        if args.json {
            println!(
                "{}",
                json!({
                    "controller": kind.name(),
                    "loop_margin_ms": bare_ms,
                    "loop": bare.as_ref().map(|b| b.loop_name.clone()),
                    "accelerometer_modelled": accel.is_some(),
                    "phase_margin_ms": phase.as_ref().map(|b| b.margin_s * 1e3),
                    "simulated_margin_ms": simulated.margin_ms,
                    "robot_margin_ms": robot_ms,
                    "runs": simulated.runs.iter().map(|r| json!({
                        "delay_ms": r.delay_ms,
                        "growth_per_s": if r.growth_per_s.is_finite() { json!(r.growth_per_s) } else { json!(null) },
                        "late_peak_rad_s": r.late_peak_rad_s,
                        "balanced": r.balanced,
                    })).collect::<Vec<_>>(),
                })
            );
            continue;
        }
        match (bare_ms, &bare) {
            (Some(ms), Some(b)) => println!(
                "{}: delay margin {ms:.2} ms from the implemented loops with the delay in them ({}; the accelerometer {}); the nonlinear simulation loses balance from {:.0} ms ({:.2} ms ± 0.5)",
                kind.name(),
                b.loop_name,
                if accel.is_some() {
                    "modelled"
                } else {
                    "taken as compensated"
                },
                simulated.margin_ms + 0.5,
                simulated.margin_ms,
            ),
            _ => println!(
                "{}: the implemented loop is unstable; the nonlinear simulation loses balance from {:.2} ms",
                kind.name(),
                simulated.margin_ms
            ),
        }
        if let Some(ms) = robot_ms {
            println!(
                "  on the robot ({}): {ms:.2} ms of extra delay left",
                robot_imp.describe()
            );
        }
    }
    Ok(())
}
