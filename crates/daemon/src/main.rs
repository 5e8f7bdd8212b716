//! `bbr`: the ball-balancing robot's controller daemon and tools.

use bbr_daemon::commands::{Cli, run};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("bbr: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
