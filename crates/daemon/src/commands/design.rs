//! `bbr design`: the requirement check of the controllers and their Bode plots.

use super::model::ModelArgs;
use crate::design::check::{Report, check_lqr, check_siso};
use anyhow::Result;
use bbr_core::siso::design::SisoSpec;
use clap::{Args, Subcommand, ValueEnum};
use std::process::ExitCode;

/// `bbr design ...`
#[derive(Debug, Subcommand)]
pub enum DesignCommand {
    /// The five requirements of Sec. 4.2.1 for a controller; exit status 1 when one fails.
    Check(CheckArgs),
}

/// The controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ControllerArg {
    /// The LQR of Sec. 4.3 (the config's [lqr] section).
    Lqr,
    /// The SISO cascade of Sec. 4.4 (the thesis's controllers).
    Siso,
    /// Both.
    Both,
}

/// `bbr design check` arguments.
#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Which controller.
    #[arg(long, value_enum, default_value = "both")]
    controller: ControllerArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn print_report(r: &Report) {
    println!(
        "{} controller, {} kinematics: {}",
        r.controller.to_uppercase(),
        r.kinematics,
        if r.pass() {
            "all requirements met"
        } else {
            "REQUIREMENTS NOT MET"
        }
    );
    for row in &r.rows {
        let value = row.value.map_or_else(
            || {
                if row.note.contains("infinite") {
                    "inf".to_string()
                } else {
                    "-".to_string()
                }
            },
            |v| format!("{v:.3}"),
        );
        println!(
            "  [{}] {:<4} R{} {:<32} {:<30} {:>9} {:<4} {:<28} {}",
            if row.pass { "ok" } else { "!!" },
            "",
            row.requirement,
            row.subject,
            row.quantity,
            value,
            row.unit,
            row.bound,
            row.note
        );
    }
}

/// Runs `bbr design ...`.
pub fn run(cmd: &DesignCommand) -> Result<ExitCode> {
    match cmd {
        DesignCommand::Check(args) => {
            let loaded = args.model.load()?;
            let mut reports = Vec::new();
            if args.controller != ControllerArg::Siso {
                reports.push(check_lqr(&loaded.model, &loaded.config.lqr)?.0);
            }
            if args.controller != ControllerArg::Lqr {
                reports.push(check_siso(&loaded.model, &SisoSpec::thesis())?.0);
            }
            if args.json {
                println!("{}", serde_json::to_string_pretty(&reports)?);
            } else {
                for r in &reports {
                    print_report(r);
                }
            }
            Ok(if reports.iter().all(Report::pass) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
