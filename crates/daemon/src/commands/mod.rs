//! The command line: one module per command group.

pub mod analyze;
pub mod analyze_delay;
pub mod analyze_effects;
pub mod bringup;
pub mod cmd;
pub mod config_check;
pub mod design;
pub mod doctor;
pub mod foxglove;
pub mod gains;
pub mod identify;
pub mod model;
pub mod model_planar;
pub mod number;
pub mod plant_config;
pub mod replay;
pub mod run;
pub mod sim;
pub mod telemetry;
pub mod virtual_robot;
pub mod wiring_args;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// bbr: a real-time controller for a ball-balancing robot.
#[derive(Debug, Parser)]
#[command(name = "bbr", version, about, long_about = None)]
pub struct Cli {
    /// What the libraries report on standard error (default: RUST_LOG,
    /// else warn).
    #[arg(long, global = true, value_enum, value_name = "LEVEL")]
    pub log_level: Option<crate::logging::LogLevel>,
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
    /// Designs the LQR (continuous, and discrete at the loop rate) and writes the gains file.
    Gains(gains::GainsArgs),
    /// The robot's physical parameters from its own logs of excited balancing (`--excite`), with intervals, and a config with them.
    Identify(identify::IdentifyArgs),
    /// Runs the control loop against the simulated robot (the main job).
    Sim(Box<sim::SimArgs>),
    /// Controller design checks and plots.
    #[command(subcommand)]
    Design(design::DesignCommand),
    /// Robustness of the designed controllers to parameter changes (chapter 6).
    #[command(subcommand)]
    Analyze(analyze::AnalyzeCommand),
    /// The daemon: the loop in real time on the robot (or --virtual), with safety, telemetry and logs.
    Run(Box<run::RunArgs>),
    /// Configuration files: `bbr config check FILE` validates one.
    #[command(subcommand)]
    Config(config_check::ConfigCommand),
    /// Plays the simulated robot's IMU board and motor drivers on pseudo-terminals, in real time.
    VirtualRobot(Box<virtual_robot::VirtualRobotArgs>),
    /// Runs the estimator and controller again on a daemon log's sensor data; exit 0 if identical and the whole file read, 3 if what was read is not the whole log.
    Replay(replay::ReplayArgs),
    /// A running daemon's telemetry, live (iceoryx2 shared memory).
    Telemetry(telemetry::TelemetryArgs),
    /// Sends a command to a running daemon: arm, disarm, reset, goto, trajectory, controller.
    Cmd(cmd::CmdArgs),
    /// A guided check of a new robot's wiring (IMU axes, motor order and signs, encoders, loop timing) that writes the fixes into the config.
    Bringup(bringup::BringupArgs),
    /// What this computer allows the daemon (real-time scheduling, memory lock, CPUs, kernel, serial ports, iceoryx2, systemd); exit 1 when the config asks for what it does not give.
    Doctor(doctor::DoctorArgs),
    /// A running daemon live in the Foxglove app: its telemetry over the Foxglove WebSocket protocol, the robot in 3D.
    Foxglove(foxglove::FoxgloveArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Model(cmd) => model::run(cmd),
        Command::Gains(args) => gains::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Design(cmd) => design::run(&cmd),
        Command::Analyze(cmd) => analyze::run(&cmd),
        Command::Sim(args) => sim::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::Run(args) => run::run(&args),
        Command::VirtualRobot(args) => virtual_robot::run(&args),
        Command::Config(cmd) => config_check::run(&cmd),
        Command::Replay(args) => replay::run(&args),
        Command::Telemetry(args) => telemetry::run(&args),
        Command::Cmd(args) => cmd::run(&args),
        Command::Foxglove(args) => foxglove::run(&args),
        Command::Doctor(args) => doctor::run(&args),
        Command::Bringup(args) => bringup::run(&args),
    }
}
