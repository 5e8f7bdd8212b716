//! `bbr run --virtual` as a process: signals end it cleanly with zero
//! torque and a complete log; another process sees every telemetry sample
//! and its commands take effect within a tick.

use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn instance(name: &str) -> String {
    format!("t{}-{name}", std::process::id())
}

/// Waits for `child` to end, at most `limit`.
fn wait(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("bbr run did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigint_and_sigterm_stop_the_daemon_with_status_0() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let log = tmp(&format!("sig{signal}.mcap"));
        let mut child = Command::new(BBR)
            .args(["run", "--virtual", "--summary-json", "-", "--ipc-instance"])
            .arg(instance(&format!("sig{signal}")))
            .arg("--log")
            .arg(&log)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start bbr run");
        std::thread::sleep(Duration::from_millis(1500));
        // SAFETY: kill sends a signal to a child we own.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let status = wait(&mut child, Duration::from_secs(10));
        assert!(status.success(), "signal {signal}: {status}");
        let out = child.wait_with_output().expect("output");
        let summary: Value = serde_json::from_slice(&out.stdout).expect("summary JSON");
        assert_eq!(summary["stopped_by"], "signal", "{summary}");
        assert_eq!(summary["final_mode"], "balancing", "{summary}");
        let ticks = summary["ticks"].as_u64().unwrap();
        // At most one tick a period, and some ticks: the debug build's
        // set-up took 1.42 s of the 1.5 s once (15 ticks), with the other
        // tests of this file starting daemons beside it on the 2-core
        // machine, so the lower bound is no timing claim.
        assert!((1..=400).contains(&ticks), "{ticks} ticks in ~1.5 s");
        // The log is complete, holds every tick, and replays identically.
        assert_eq!(summary["log"]["records"].as_u64(), Some(ticks), "{summary}");
        let replay = replay(&log);
        assert_eq!(replay["complete_file"], true, "{replay}");
        assert_eq!(replay["records"].as_u64(), Some(ticks), "{replay}");
        assert_eq!(replay["identical"], true, "{replay}");
        std::fs::remove_file(&log).ok();
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("bbr-{}-{name}", std::process::id()))
}

/// `bbr replay FILE --summary-json -`, which must exit 0 (identical).
fn replay(log: &std::path::Path) -> Value {
    replay_exiting(log, 0)
}

/// `bbr replay FILE --summary-json -`, which must exit `code` (3: every
/// tick read matched, but the file was cut short, so it is not verified).
fn replay_exiting(log: &std::path::Path, code: i32) -> Value {
    let out = Command::new(BBR)
        .arg("replay")
        .arg(log)
        .args(["--summary-json", "-"])
        .output()
        .expect("bbr replay");
    assert!(
        out.status.code() == Some(code),
        "bbr replay {}: {}\n{}",
        log.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("replay JSON")
}

#[test]
fn after_sigkill_the_log_is_recovered_but_for_its_last_second() {
    let log = tmp("kill.mcap");
    let mut child = Command::new(BBR)
        .args(["run", "--virtual", "--no-telemetry", "--log"])
        .arg(&log)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start bbr run");
    // Kill it mid-second, at the worst moment for the 1 s flushes.
    std::thread::sleep(Duration::from_millis(3900));
    // SAFETY: kill sends a signal to a child we own.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGKILL) }, 0);
    let status = wait(&mut child, Duration::from_secs(5));
    assert!(!status.success());
    // Cut short by the kill: what was read replays identically, but the
    // file has no summary to check it against (exit 3, issue 19).
    let replay = replay_exiting(&log, 3);
    assert_eq!(replay["complete_file"], false, "{replay}");
    assert_eq!(replay["verdict"], "unverified", "{replay}");
    assert_eq!(replay["ticks_mismatched"], 0, "{replay}");
    assert_eq!(replay["first_mismatch"], Value::Null, "{replay}");
    let last_s = replay["last_t_ns"].as_u64().unwrap() as f64 * 1e-9;
    // The loop started after the daemon's set-up (~0.1-0.5 s): at least
    // 3.9 - 0.5 - 1 s of it must be there.
    assert!(last_s > 2.4, "recovered up to {last_s:.2} s of a 3.9 s run");
    let ticks = replay["records"].as_u64().unwrap();
    // No record lost from the chunks that were written: the ticks read are
    // numbered 0, 1, 2, ... without a gap and all compared. (Deadlines the
    // loaded machine skipped have no tick, so the count is at most one a
    // period.)
    assert_eq!(replay["gap"], Value::Null, "no tick missing: {replay}");
    assert_eq!(replay["ticks_compared"], ticks, "{replay}");
    assert!(
        ticks as f64 <= (last_s * 200.0).round() + 1.0,
        "more ticks than periods: {replay}"
    );
    assert!(
        ticks as f64 >= 0.9 * last_s * 200.0,
        "most periods have their tick: {replay}"
    );
    std::fs::remove_file(&log).ok();
}

#[test]
fn another_process_sees_every_sample_and_its_command_acts_within_a_tick() {
    let inst = instance("ipc");
    let viewer = Command::new(BBR)
        .args([
            "telemetry",
            "--json",
            "--count",
            "2000",
            "--instance",
            &inst,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start bbr telemetry");
    // The viewer is there before the daemon's first tick: it sees tick 0
    // (a subscriber that joins later starts at the newest sample).
    std::thread::sleep(Duration::from_millis(300));
    let mut daemon = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "10",
            "--summary-json",
            "-",
        ])
        .args(["--ipc-instance", &inst])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start bbr run");
    std::thread::sleep(Duration::from_secs(5));
    let cmd = Command::new(BBR)
        .args(["cmd", "--instance", &inst, "disarm"])
        .output()
        .expect("bbr cmd");
    let answer = String::from_utf8_lossy(&cmd.stdout).to_string();
    assert!(cmd.status.success(), "{answer}");
    let tick: u64 = answer
        .trim()
        .strip_prefix("accepted at tick ")
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{answer}"));
    let status = wait(&mut daemon, Duration::from_secs(15));
    assert!(status.success());
    let viewer = viewer.wait_with_output().expect("telemetry output");
    assert!(viewer.status.success());
    let samples: Vec<Value> = String::from_utf8_lossy(&viewer.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON sample per line"))
        .collect();
    assert_eq!(samples.len(), 2000);
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(s["tick"].as_u64(), Some(i as u64), "no gap: {s}");
        assert!(s["t_ns"].as_u64().is_some());
    }
    // The disarm took effect in the tick that answered it.
    let at = tick as usize;
    assert_eq!(samples[at - 1]["mode"], "balancing");
    assert_eq!(samples[at]["mode"], "stopped");
    assert_eq!(
        samples[at]["wheel_command_nm"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    let out = daemon.wait_with_output().expect("summary");
    let summary: Value = serde_json::from_slice(&out.stdout).expect("summary JSON");
    assert_eq!(summary["ipc"]["published"], 2000, "{summary}");
    assert_eq!(summary["ipc"]["dropped"], 0, "{summary}");
    assert_eq!(summary["ipc"]["commands_answered"], 1, "{summary}");
}
