//! The command line: one module per command group.

pub mod model;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// bbr: a real-time controller for a ball-balancing robot.
#[derive(Debug, Parser)]
#[command(name = "bbr", version, about, long_about = None)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The command groups.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The robot's models: parameters, linearization, evaluation, open-loop simulation.
    #[command(subcommand)]
    Model(model::ModelCommand),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Model(cmd) => model::run(cmd),
    }
}
