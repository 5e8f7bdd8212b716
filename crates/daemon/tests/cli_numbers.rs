//! Every numeric flag refuses NaN, infinity and values that do not fit,
//! naming the flag; none panics (issue 19: `bbr telemetry --timeout-s
//! 1e308` and `bbr virtual-robot --duration 1e308` panicked with exit 101,
//! `bbr sim --yaw-deg nan` made the move silently not happen,
//! `model simulate --init psi_x_deg=nan` printed a CSV of NaN).
//!
//! The test walks the whole command line (clap's tree): each flag that
//! takes a value is given `nan`, `inf` and `1e308`; a flag whose value is
//! not a number (a path, a name, a list parsed later) is listed below with
//! the test of its later parse, so that a new numeric flag without a
//! parser fails here.

use bbr_daemon::commands::Cli;
use clap::{CommandFactory, Parser};
use std::process::Command;

/// Flags whose values are text: `(command path, flag)`. A list of numbers
/// among them is parsed by `commands::number::list` and tested below.
const TEXT_FLAGS: &[&str] = &[
    "config",
    "log",
    "plot",
    "summary-json",
    "gains",
    "out",
    "csv",
    "instance",
    "ipc-instance",
    "bind",
    "imu",
    "motors",
    "param",
    "param2",
    "effect",
    "file",
    "recovered",
    "to",
    "torque-offset",
    "state",
    "torque",
    "init",
    "svg",
    "png",
    "dir",
    "mcap",
    "patch",
    "json-out",
    "scenario-file",
    "imu-protocol",
    "imu-axes",
    "imu-mount",
    "motor-wiring",
    "plant-effects",
    "plant-config",
    "params",
];

fn walk(cmd: &clap::Command, path: &mut Vec<String>, found: &mut Vec<(Vec<String>, String)>) {
    for arg in cmd.get_arguments() {
        let Some(long) = arg.get_long() else {
            continue;
        };
        let takes_value = arg.get_num_args().is_none_or(|n| n.takes_values())
            && !matches!(
                arg.get_action(),
                clap::ArgAction::SetTrue
                    | clap::ArgAction::SetFalse
                    | clap::ArgAction::Help
                    | clap::ArgAction::Version
                    | clap::ArgAction::Count
            );
        if !takes_value || !arg.get_possible_values().is_empty() {
            continue; // a switch or a choice among names (value_enum)
        }
        found.push((path.clone(), long.to_string()));
    }
    for sub in cmd.get_subcommands() {
        path.push(sub.get_name().to_string());
        walk(sub, path, found);
        path.pop();
    }
}

/// The positional arguments a command needs to reach its flags' parsing.
fn required_positionals(path: &[String]) -> Vec<&'static str> {
    match path
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .as_slice()
    {
        ["config", "check"] | ["replay"] => vec!["x.toml"],
        _ => vec![],
    }
}

#[test]
fn every_numeric_flag_refuses_nan_infinity_and_huge_values_naming_itself() {
    let mut found = Vec::new();
    walk(&Cli::command(), &mut Vec::new(), &mut found);
    assert!(found.len() > 20, "{found:?}");
    let mut numeric = 0;
    for (path, flag) in &found {
        if TEXT_FLAGS.contains(&flag.as_str()) {
            continue;
        }
        numeric += 1;
        for bad in ["nan", "inf", "-inf", "1e308"] {
            let mut argv = vec!["bbr".to_string()];
            argv.extend(path.iter().cloned());
            argv.extend(required_positionals(path).iter().map(|s| s.to_string()));
            argv.push(format!("--{flag}={bad}"));
            match Cli::try_parse_from(&argv) {
                Ok(_) => panic!("{argv:?} was taken"),
                Err(e) => {
                    let text = e.to_string();
                    // A missing required argument would hide the flag's
                    // own refusal: the error must be about this flag.
                    assert!(
                        text.contains(&format!("--{flag}")) && text.contains("invalid value"),
                        "{argv:?}: {text}"
                    );
                }
            }
        }
    }
    assert!(numeric >= 15, "only {numeric} numeric flags found");
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The cases of the issue, through the binary: exit 2 (a usage error) or
/// 1 (refused), the flag named, never 101 (a panic).
#[test]
fn the_flags_that_panicked_or_took_nan_are_refused_by_the_binary() {
    for (args, needle) in [
        (vec!["telemetry", "--timeout-s", "1e308"], "--timeout-s"),
        (vec!["telemetry", "--timeout-s", "nan"], "--timeout-s"),
        (vec!["virtual-robot", "--duration", "1e308"], "--duration"),
        (vec!["sim", "--yaw-deg", "nan"], "--yaw-deg"),
        (vec!["sim", "--amplitude-deg", "inf"], "--amplitude-deg"),
        (
            vec!["sim", "--torque-offset", "nan,0,0"],
            "--torque-offset: item 1: NaN is not a finite number",
        ),
        (
            vec!["sim", "--to", "1,inf"],
            "--to: item 2: inf is not a finite number",
        ),
        (
            vec![
                "model",
                "simulate",
                "--duration",
                "1",
                "--init",
                "psi_x_deg=nan",
            ],
            "--init: the value of 'psi_x_deg': NaN is not a finite number",
        ),
        (
            vec!["model", "simulate", "--duration", "1e6", "--dt", "1e-9"],
            "--duration / --dt is 1.000e15 steps",
        ),
        (
            vec!["run", "--virtual", "--link-timeout-ms", "100000000"],
            "--link-timeout-ms",
        ),
        (
            vec!["run", "--virtual", "--max-tilt-deg", "89"],
            "--max-tilt-deg",
        ),
        (
            vec!["cmd", "goto", "nan", "0"],
            "NaN is not a finite number",
        ),
        (
            vec!["cmd", "trajectory", "1,nan"],
            "NaN is not a finite number",
        ),
        (
            vec![
                "model",
                "eval",
                "--state",
                "0,0,nan,0,0,0,0,0,0,0",
                "--torque",
                "0,0,0",
            ],
            "--state: item 3",
        ),
    ] {
        let (code, err) = run(&args);
        assert!(
            matches!(code, Some(1) | Some(2)),
            "{args:?}: exit {code:?}: {err}"
        );
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
