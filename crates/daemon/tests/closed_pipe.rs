//! A reader that goes away (`bbr design bode --csv - | head`) ends `bbr`
//! quietly: killed by SIGPIPE (status 141 in a shell) or exit 0, never a
//! panic ("failed printing to stdout: Broken pipe") or an error message.

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

/// Runs `bbr ARGS` with its stdout a pipe whose reading end is closed
/// before `bbr` writes anything, so that its every write finds no reader
/// (as `| head` is after its lines, without the race on when).
fn with_closed_stdout(args: &[&str]) {
    let mut child = Command::new(BBR)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start bbr");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait for bbr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let quiet = out.status.code() == Some(0) || out.status.signal() == Some(libc::SIGPIPE);
    assert!(quiet, "bbr {args:?}: {} {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "bbr {args:?}: {stderr}");
    assert!(!stderr.contains("error"), "bbr {args:?}: {stderr}");
}

#[test]
fn design_bode_csv_to_a_closed_pipe_ends_quietly() {
    with_closed_stdout(&["design", "bode", "--loop", "pitch", "--csv", "-"]);
}

#[test]
fn design_check_json_to_a_closed_pipe_ends_quietly() {
    with_closed_stdout(&["design", "check", "--json"]);
}

#[test]
fn model_linearize_json_to_a_closed_pipe_ends_quietly() {
    with_closed_stdout(&["model", "linearize", "--json"]);
}

#[test]
fn a_reader_that_reads_one_line_and_goes_ends_it_quietly_too() {
    let mut child = Command::new(BBR)
        .args(["design", "bode", "--loop", "pitch", "--csv", "-"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start bbr");
    let stdout = child.stdout.take().expect("stdout");
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line).expect("a line");
    assert!(!line.is_empty());
    let out = child.wait_with_output().expect("wait for bbr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let quiet = out.status.code() == Some(0) || out.status.signal() == Some(libc::SIGPIPE);
    assert!(quiet, "{} {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
