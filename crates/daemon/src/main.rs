//! `bbr`: the ball-balancing robot's controller daemon and tools.

use bbr_daemon::commands::{Cli, Command, run};
use clap::Parser;
use std::process::ExitCode;

/// Restores the default disposition of SIGPIPE, which Rust's runtime sets
/// to "ignore": a write to a closed pipe (`bbr design bode --csv - | head`)
/// then ends the process quietly (status 141, as for any Unix filter)
/// instead of failing in `println!` with a panic.
fn die_quietly_on_closed_pipes() {
    // SAFETY: signal() with SIG_DFL installs no handler; it is called once,
    // before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    bbr_daemon::logging::install(cli.log_level);
    // The daemon must always end through its own shutdown (zero torque,
    // the log closed), so it keeps SIGPIPE ignored and sees EPIPE as an
    // error; every other command is a filter.
    if !matches!(cli.command, Command::Run(_)) {
        die_quietly_on_closed_pipes();
    }
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("bbr: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
