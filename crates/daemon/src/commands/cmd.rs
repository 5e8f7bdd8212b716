//! `bbr cmd`: sends one command to a running daemon (iceoryx2
//! request-response, `bbr/<instance>/command`) and prints its answer.
//!
//! Exit status: 0 accepted, 1 refused, 2 no answer (no daemon, timeout, or
//! an invalid command).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use bbr_telemetry::{
    Command, CommandClient, CommandResponse, ControllerCode, DEFAULT_INSTANCE, Trajectory,
};
use clap::{Args, Subcommand, ValueEnum};

/// `bbr cmd` arguments.
#[derive(Debug, Args)]
pub struct CmdArgs {
    /// The command.
    #[command(subcommand)]
    action: CmdAction,
    /// The daemon's instance name (its `--ipc-instance`).
    #[arg(long, default_value = DEFAULT_INSTANCE, global = true)]
    instance: String,
    /// How long to wait for the answer [ms].
    #[arg(long, default_value_t = 1000, global = true)]
    timeout_ms: u64,
}

/// The commands.
#[derive(Debug, Subcommand)]
enum CmdAction {
    /// Idle or stopped → armed (balancing starts once upright).
    Arm,
    /// Armed or balancing → stopped (zero torque).
    Disarm,
    /// Fault → idle.
    Reset,
    /// Move the ball to (X, Y) [m].
    Goto {
        /// Target x [m].
        #[arg(allow_negative_numbers = true, value_parser = super::number::finite)]
        x_m: f64,
        /// Target y [m].
        #[arg(allow_negative_numbers = true, value_parser = super::number::finite)]
        y_m: f64,
    },
    /// Follow waypoints X,Y [m] (1 to 32 of them).
    Trajectory {
        /// Waypoints, each "X,Y" in metres.
        #[arg(required = true, value_parser = parse_point, allow_hyphen_values = true)]
        points: Vec<[f64; 2]>,
    },
    /// Switch the balancing controller.
    Controller {
        /// The controller.
        #[arg(value_enum)]
        controller: CliController,
    },
}

/// A controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum CliController {
    /// The full-state LQR.
    Lqr,
    /// The decoupled planar controllers.
    Siso,
    /// The model-predictive controller.
    Mpc,
}

impl From<CliController> for ControllerCode {
    fn from(c: CliController) -> Self {
        match c {
            CliController::Lqr => ControllerCode::Lqr,
            CliController::Siso => ControllerCode::Siso,
            CliController::Mpc => ControllerCode::Mpc,
        }
    }
}

/// Parses "X,Y" \[m\].
fn parse_point(s: &str) -> Result<[f64; 2], String> {
    if s.starts_with("--") {
        return Err(format!(
            "{s:?} is not a waypoint: put options before the command \
             (bbr cmd --instance NAME trajectory X,Y ...)"
        ));
    }
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: a waypoint is X,Y (metres)"))?;
    let parse = |v: &str| super::number::finite_value(v).map_err(|e| format!("{s:?}: {e}"));
    Ok([parse(x)?, parse(y)?])
}

fn command(action: &CmdAction) -> Result<Command> {
    Ok(match action {
        CmdAction::Arm => Command::Arm,
        CmdAction::Disarm => Command::Disarm,
        CmdAction::Reset => Command::Reset,
        CmdAction::Goto { x_m, y_m } => Command::Goto {
            x_m: *x_m,
            y_m: *y_m,
        },
        CmdAction::Trajectory { points } => Command::Trajectory(Trajectory::new(points)?),
        CmdAction::Controller { controller } => Command::Controller((*controller).into()),
    })
}

/// The answer as printed.
fn describe(r: &CommandResponse) -> String {
    if r.is_accepted() {
        format!("accepted at tick {}", r.tick)
    } else if r.tick == CommandResponse::NOT_DECIDED_BY_LOOP {
        format!("refused: {}", r.reason_str())
    } else {
        format!("refused: {} (at tick {})", r.reason_str(), r.tick)
    }
}

fn send(args: &CmdArgs) -> Result<CommandResponse> {
    let command = command(&args.action)?;
    // Checked before looking for the daemon: a bad command is the user's.
    bbr_telemetry::CommandRequest::encode(&command)?;
    let client = match CommandClient::create(&args.instance) {
        Ok(client) => client,
        Err(e) if e.is_missing_service() => bail!(
            "no daemon is running on instance {:?} (no service {})",
            args.instance,
            e.service
        ),
        Err(e) => return Err(e.into()),
    };
    let response = client.request(&command, Duration::from_millis(args.timeout_ms))?;
    if response.accepted > 1 {
        bail!("malformed answer (accepted = {})", response.accepted);
    }
    Ok(response)
}

/// Runs `bbr cmd`.
///
/// # Errors
/// None: failures are printed and give exit status 2.
pub fn run(args: &CmdArgs) -> Result<ExitCode> {
    match send(args) {
        Ok(r) => {
            println!("{}", describe(&r));
            Ok(if r.is_accepted() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Err(e) => {
            eprintln!("bbr: error: {e:#}");
            Ok(ExitCode::from(2))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: CmdArgs,
    }

    fn parse(argv: &[&str]) -> Result<Command> {
        let cli = Cli::try_parse_from(std::iter::once("cmd").chain(argv.iter().copied()))?;
        command(&cli.args.action)
    }

    #[test]
    fn the_command_line_becomes_the_command() {
        assert_eq!(parse(&["arm"]).unwrap(), Command::Arm);
        assert_eq!(
            parse(&["goto", "-0.5", "0.25"]).unwrap(),
            Command::Goto {
                x_m: -0.5,
                y_m: 0.25
            }
        );
        let Command::Trajectory(t) = parse(&["trajectory", "0,0", "-0.1,0.2"]).unwrap() else {
            panic!("not a trajectory");
        };
        assert_eq!(t.points_m(), &[[0.0, 0.0], [-0.1, 0.2]]);
        assert_eq!(
            parse(&["controller", "mpc", "--instance", "x"]).unwrap(),
            Command::Controller(ControllerCode::Mpc)
        );
        assert!(parse(&["trajectory", "0;0"]).is_err());
        assert!(parse(&["controller", "pid"]).is_err());
        let many: Vec<String> = (0..33).map(|i| format!("{i},0")).collect();
        let mut argv = vec!["trajectory"];
        argv.extend(many.iter().map(String::as_str));
        let e = parse(&argv).unwrap_err();
        assert!(e.to_string().contains("point_count"), "{e}");
    }

    #[test]
    fn answers_are_described() {
        assert_eq!(
            describe(&CommandResponse::accepted(12)),
            "accepted at tick 12"
        );
        assert_eq!(
            describe(&CommandResponse::refused(
                3,
                "not while in fault: reset first"
            )),
            "refused: not while in fault: reset first (at tick 3)"
        );
        assert_eq!(
            describe(&CommandResponse::refused(
                CommandResponse::NOT_DECIDED_BY_LOOP,
                "busy"
            )),
            "refused: busy"
        );
    }
}
