//! `bbr analyze effects [--effect KEY] [--controller lqr|siso|mpc]...
//! [--noise off|thesis] [--json]`: for each effect the thesis's model
//! leaves out, the value at which each controller stops meeting
//! requirement 4 (the inverse step settled within 4 s) or falls (the
//! inverse step or the move to (3, 1)), in the nonlinear simulation
//! ([`bbr_tools::analyze::effects`]).

use super::model::ModelArgs;
use anyhow::{Result, bail};
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::EstimatorKind;
use bbr_sim::noise::NoiseKind;
use bbr_sim::run::SimSetup;
use bbr_tools::analyze::effects::{
    CONTROLLERS, EFFECTS, Effect, MISALIGNMENTS_DEG, cell, effect, misalignment_tolerance, sweep,
};
use clap::Args;
use serde_json::json;

/// `bbr analyze effects` arguments.
#[derive(Debug, Args)]
pub struct EffectsArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// One effect (mu, rolling-resistance, rolling-viscous, bandwidth,
    /// delay, ripple, misalignment, gyro-scale, encoder, deformation);
    /// default: all.
    #[arg(long)]
    effect: Option<String>,
    /// The controllers (repeat the flag; default: lqr, siso and mpc).
    #[arg(long, value_enum)]
    controller: Vec<ControllerKind>,
    /// The sensors' noise (default off: the effect alone).
    #[arg(long, value_enum, default_value = "off")]
    noise: NoiseKind,
    /// The estimator (default: the config's `[controller] estimator`).
    #[arg(long, value_enum)]
    estimator: Option<EstimatorKind>,
    /// One JSON object per effect and controller, with every run.
    #[arg(long)]
    json: bool,
}

/// Runs `bbr analyze effects`.
pub fn run(args: &EffectsArgs) -> Result<()> {
    let loaded = args.model.load()?;
    let config = &loaded.config;
    let effects: Vec<&Effect> = match &args.effect {
        None => EFFECTS.iter().collect(),
        Some(key) => match effect(key) {
            Some(e) => vec![e],
            None => bail!(
                "--effect {key:?}: not an effect; one of {}",
                EFFECTS.map(|e| e.key).join(", ")
            ),
        },
    };
    let controllers: Vec<ControllerKind> = if args.controller.is_empty() {
        CONTROLLERS.to_vec()
    } else {
        args.controller.clone()
    };
    if controllers.contains(&ControllerKind::None) {
        bail!("--controller none: the effects are judged on a balancing controller");
    }
    let estimator = args.estimator.unwrap_or(config.controller.estimator);
    if estimator == EstimatorKind::Truth {
        bail!("--estimator truth: the sensors' errors would not reach the controller");
    }
    let base = |controller, estimator| -> Result<SimSetup> {
        Ok(SimSetup {
            params: *loaded.model.params(),
            kinematics: loaded.model.kinematics(),
            lqr: config.lqr.clone(),
            choices: LoopChoices {
                controller,
                siso_design: config.controller.siso_design,
                // The estimator the robot runs, so that the sensors'
                // errors reach the controller.
                estimator,
                mpc: config.mpc.clone(),
                max_torque_nm: config.motors.max_torque_nm,
                ..LoopChoices::default()
            },
            profile: args.noise.profile(config.motors.max_torque_nm),
            noise_name: args.noise.name().into(),
            seed: 1,
            // The plant and the controller are judged, not the slip
            // detector: a slip is noted, and balancing goes on through it.
            safety: bbr_robot::safety::SafetyLimits {
                slip_action: bbr_robot::safety::SlipAction::Warn,
                ..config.safety.limits()
            },
            reference: config.reference.limits()?,
            effects: bbr_plant::effects::PlantEffects::off(),
            plant_params: None,
        })
    };
    if !args.json {
        let names: Vec<String> = controllers
            .iter()
            .map(|c| c.name().to_uppercase())
            .collect();
        println!(
            "| effect | swept (benign to severe) | realistic | {} |",
            names.join(" | ")
        );
        println!("|{}", " --- |".repeat(3 + names.len()));
    }
    for e in effects {
        let mut cells = Vec::new();
        for &c in &controllers {
            let s = sweep(&base(c, estimator)?, e)?;
            if args.json {
                println!(
                    "{}",
                    json!({
                        "effect": e.key,
                        "name": e.name,
                        "realistic": e.realistic,
                        "sweep": s,
                    })
                );
                continue;
            }
            let mut text = format!(
                "{} / {}",
                cell(s.requirement_lost_at, s.passes_again),
                cell(s.falls_at, false)
            );
            if let Some(v) = s.slips_at {
                text.push_str(&format!(" (slips at {})", cell(Some(v), false)));
            }
            cells.push(text);
        }
        if !args.json {
            let values: Vec<String> = e.values.iter().map(|&v| cell(Some(v), false)).collect();
            println!(
                "| {} | {} | {} | {} |",
                e.name,
                values.join(", "),
                cell(Some(e.realistic), false),
                cells.join(" | ")
            );
        }
    }
    table_note(args, estimator);
    if args.effect.as_deref().is_none_or(|k| k == "misalignment") {
        misalignment_table(args, &controllers, &base)?;
    }
    Ok(())
}

/// The misalignment each estimator tolerates before the station keeping
/// drifts beyond 5 cm: 30 s at each of [`MISALIGNMENTS_DEG`].
fn misalignment_table(
    args: &EffectsArgs,
    controllers: &[ControllerKind],
    base: &dyn Fn(ControllerKind, EstimatorKind) -> Result<SimSetup>,
) -> Result<()> {
    let estimators = [EstimatorKind::Complementary, EstimatorKind::Kalman];
    if !args.json {
        println!();
        let degs: Vec<String> = MISALIGNMENTS_DEG.iter().map(|d| format!("{d}°")).collect();
        println!(
            "| station keeping, 30 s: largest distance from the station [cm] at an IMU pitch misalignment of | {} | drifts beyond 5 cm from |",
            degs.join(" | ")
        );
        println!("|{}", " --- |".repeat(2 + degs.len()));
    }
    for &c in controllers {
        for &est in &estimators {
            let t = misalignment_tolerance(&base(c, est)?)?;
            if args.json {
                println!("{}", json!({ "misalignment_tolerance": t }));
                continue;
            }
            let cells: Vec<String> = t
                .drift_m
                .iter()
                .map(|(_, d)| {
                    if d.is_finite() {
                        format!("{:.1}", d * 100.0)
                    } else {
                        "fell".into()
                    }
                })
                .collect();
            println!(
                "| {} with the {} filter | {} | {} |",
                c.name().to_uppercase(),
                est.name(),
                cells.join(" | "),
                t.drifts_beyond_at_deg
                    .map_or("—".to_string(), |d| format!("{d}°"))
            );
        }
    }
    Ok(())
}

fn table_note(args: &EffectsArgs, estimator: EstimatorKind) {
    if !args.json {
        println!();
        println!(
            "Each cell: the first value at which the inverse step no longer settles into ±0.5° within 4 s (requirement 4; * it passes again at a later value) / the first at which the inverse step or the move to (3, 1) falls; — none within the values swept. Noise {}, the {} estimator, each effect alone.",
            args.noise.name(),
            estimator.name()
        );
    }
}
