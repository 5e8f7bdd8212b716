//! `bbr telemetry` joining a running `bbr run --virtual`: it starts at the
//! daemon's newest sample (not with a second of the past), and `--count N`
//! prints N lines, with `--json` or without.

use serde_json::Value;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

/// The daemon, killed if the test ends before it does.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_daemon(instance: &str) -> Daemon {
    let child = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "8",
            "--ipc-instance",
            instance,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start bbr run");
    Daemon(child)
}

fn telemetry(instance: &str, args: &[&str]) -> Output {
    Command::new(BBR)
        .arg("telemetry")
        .args(args)
        .args(["--instance", instance])
        .output()
        .expect("bbr telemetry")
}

/// Sends `bbr cmd ARGS` and returns the tick it was answered at, waiting
/// for the daemon to be up (at most 10 s).
fn command_tick(instance: &str, args: &[&str]) -> u64 {
    let start = Instant::now();
    loop {
        let out = Command::new(BBR)
            .arg("cmd")
            .args(["--instance", instance])
            .args(args)
            .output()
            .expect("bbr cmd");
        let answer = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if let Some(t) = answer.strip_prefix("accepted at tick ") {
            return t.parse().unwrap_or_else(|_| panic!("{answer}"));
        }
        if let Some(t) = answer
            .split("(at tick ")
            .nth(1)
            .and_then(|t| t.strip_suffix(')'))
        {
            return t.parse().unwrap_or_else(|_| panic!("{answer}"));
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no answer: {answer} {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn a_viewer_that_joins_late_starts_at_the_newest_sample() {
    let instance = format!("t{}-join", std::process::id());
    let _daemon = start_daemon(&instance);
    // Past the first 1.28 s, so that a history of the past would show.
    std::thread::sleep(Duration::from_secs(2));
    let at = command_tick(&instance, &["goto", "0.1", "0"]);
    let out = telemetry(&instance, &["--count", "1", "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON sample per line"))
        .collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    let tick = lines[0]["tick"].as_u64().expect("tick");
    assert!(
        tick >= at,
        "the first sample is of tick {tick}, before the command answered at tick {at}"
    );
}

#[test]
fn count_n_prints_n_lines_with_json_and_without() {
    let instance = format!("t{}-count", std::process::id());
    let _daemon = start_daemon(&instance);
    let _ = command_tick(&instance, &["goto", "0", "0"]);
    for json in [false, true] {
        let mut args = vec!["--count", "5"];
        if json {
            args.push("--json");
        }
        let out = telemetry(&instance, &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(stdout.lines().count(), 5, "--json {json}: {stdout}");
        assert!(
            stdout
                .lines()
                .all(|l| l.starts_with(if json { "{" } else { "tick" })),
            "{stdout}"
        );
    }
}
