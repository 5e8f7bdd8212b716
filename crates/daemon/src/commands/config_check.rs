//! `bbr config check FILE`: validates a configuration file without running
//! anything: the TOML, every section's rules, and the gains file it names
//! (against the robot's parameters, kinematics and loop rate). Exit status
//! 0 when the file can be used; otherwise the first error, naming the file,
//! the field and the rule.

use crate::config::Config;
use anyhow::Result;
use bbr_plant::BallBot;
use bbr_tools::design::gains_file::load_gains;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// `bbr config ...`.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Validates a configuration file (and the gains file it names).
    Check(CheckArgs),
}

/// `bbr config check` arguments.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The configuration file.
    file: PathBuf,
}

/// Runs `bbr config ...`.
pub fn run(cmd: &ConfigCommand) -> Result<ExitCode> {
    match cmd {
        ConfigCommand::Check(args) => check(args),
    }
}

fn check(args: &CheckArgs) -> Result<ExitCode> {
    let config = Config::load(&args.file)?;
    let params = config.robot_params()?;
    let kinematics = config.model.kinematics;
    if let Some(gains) = &config.controller.gains_file {
        let path = if gains.is_relative() {
            args.file
                .parent()
                .map_or_else(|| gains.clone(), |d| d.join(gains))
        } else {
            gains.clone()
        };
        load_gains(
            &path,
            &BallBot::new(params.model, kinematics),
            config.lqr.loop_rate_hz,
        )?;
    }
    // The linearization must exist for the controllers to be designed.
    bbr_plant::LinearModel::upright(&BallBot::new(params.model, kinematics))?;
    let c = &config.controller;
    println!("{}: ok", args.file.display());
    println!(
        "  controller {} ({} estimator, allocation {}), gains {}",
        c.kind.name(),
        c.estimator.name(),
        c.allocation_method().name(),
        c.gains_file
            .as_ref()
            .map_or("designed at start".to_string(), |p| p.display().to_string())
    );
    println!(
        "  safety: tilt limit {} deg, ramp {} s, overrun streak {}, current mismatch {} A for {} ticks",
        config.safety.max_tilt_deg,
        config.safety.ramp_s,
        config.safety.overrun_streak,
        config.safety.current_mismatch_a,
        config.safety.current_mismatch_ticks
    );
    println!(
        "  serial: {}",
        if config.serial.is_some() {
            "configured"
        } else {
            "none (give --imu/--motors or --virtual)"
        }
    );
    Ok(ExitCode::SUCCESS)
}
