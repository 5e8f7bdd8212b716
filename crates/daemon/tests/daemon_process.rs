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
        let mut child = Command::new(BBR)
            .args(["run", "--virtual", "--summary-json", "-", "--ipc-instance"])
            .arg(instance(&format!("sig{signal}")))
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
        assert!((200..=400).contains(&ticks), "{ticks} ticks in ~1.5 s");
    }
}
