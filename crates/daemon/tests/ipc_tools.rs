//! `bbr telemetry` and `bbr cmd` against a fake daemon in this process: a
//! fake 200 Hz loop publishing through the telemetry port and deciding
//! commands through the command bridge.

use std::process::Command as Process;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bbr_daemon::runtime::command_bridge::{CommandBridge, Verdict};
use bbr_daemon::runtime::telemetry_port::TelemetryPort;
use bbr_telemetry::{Command, ControllerCode, Mode, TelemetrySample};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

struct FakeDaemon {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FakeDaemon {
    /// Starts a loop at 200 Hz in mode idle, armed by `arm` (refused in
    /// fault), publishing its mode and controller every tick.
    fn start(instance: &str) -> Self {
        let (port, mut telemetry) = TelemetryPort::start(instance).expect("telemetry");
        let (bridge, mut commands) = CommandBridge::start(instance).expect("bridge");
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let (_port, _bridge) = (port, bridge);
            let mut mode = Mode::Idle;
            let mut controller = ControllerCode::Lqr;
            let mut next = Instant::now();
            let mut tick = 0u64;
            while !flag.load(Ordering::Relaxed) {
                while let Some(p) = commands.poll() {
                    let verdict = match p.command {
                        Command::Arm if mode == Mode::Fault => {
                            Verdict::Refused("not while in fault: reset first")
                        }
                        Command::Arm => {
                            mode = Mode::Armed;
                            Verdict::Accepted
                        }
                        Command::Controller(c) => {
                            controller = c;
                            Verdict::Accepted
                        }
                        _ => Verdict::Refused("not in this fake"),
                    };
                    commands.answer(p.id, tick, verdict).expect("answer");
                }
                let mut s = TelemetrySample::ZERO;
                s.tick = tick;
                s.t_ns = tick * 5_000_000;
                s.mode = mode.code();
                s.controller = controller.code();
                // Component i of the estimate is i, of the reference -i.
                for i in 0..s.estimate.len() {
                    s.estimate[i] = i as f64;
                    s.reference[i] = -(i as f64);
                }
                telemetry.push(&s);
                tick += 1;
                next += Duration::from_millis(5);
                if let Some(d) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for FakeDaemon {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The state's components, named as in the log's JSON schema.
const STATE_FIELDS: [&str; 10] = [
    "x_s", "y_s", "psi_x", "psi_y", "psi_z", "dx_s", "dy_s", "dpsi_x", "dpsi_y", "dpsi_z",
];

fn instance(test: &str) -> String {
    format!("test-tools-{test}-{}", std::process::id())
}

#[test]
fn bbr_telemetry_json_prints_every_sample_as_a_json_line() {
    let name = instance("json");
    let _daemon = FakeDaemon::start(&name);
    let out = Process::new(BBR)
        .args(["telemetry", "--count", "100", "--json", "--instance", &name])
        .output()
        .expect("bbr telemetry");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8(out.stdout).expect("utf-8");
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON object per line"))
        .collect();
    assert_eq!(lines.len(), 100);
    let first = lines[0]["tick"].as_u64().expect("tick");
    for (i, v) in lines.iter().enumerate() {
        assert_eq!(
            v["tick"].as_u64(),
            Some(first + i as u64),
            "gap at line {i}"
        );
        assert_eq!(v["t_ns"].as_u64(), Some((first + i as u64) * 5_000_000));
        assert_eq!(v["mode"], "idle");
        assert_eq!(v["controller"], "lqr");
        assert_eq!(v["fault"], "none");
        for (i, name) in STATE_FIELDS.iter().enumerate() {
            assert_eq!(v["estimate"][name].as_f64(), Some(i as f64), "{v}");
            assert_eq!(v["reference"][name].as_f64(), Some(-(i as f64)), "{v}");
        }
        assert_eq!(v["estimate"].as_object().map(|o| o.len()), Some(10));
    }
    assert!(
        stderr.contains("100 samples") && stderr.contains("0 gap(s)"),
        "{stderr}"
    );
}

#[test]
fn bbr_cmd_changes_the_loop_and_the_telemetry_shows_it() {
    let name = instance("cmd");
    let _daemon = FakeDaemon::start(&name);
    let out = Process::new(BBR)
        .args(["cmd", "arm", "--instance", &name])
        .output()
        .expect("bbr cmd");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.starts_with("accepted at tick "), "{stdout}");
    let at: u64 = stdout.trim()["accepted at tick ".len()..]
        .parse()
        .expect("tick");

    let out = Process::new(BBR)
        .args(["cmd", "--instance", &name, "controller", "mpc"])
        .output()
        .expect("bbr cmd");
    assert_eq!(out.status.code(), Some(0));

    let out = Process::new(BBR)
        .args(["cmd", "reset", "--instance", &name])
        .output()
        .expect("bbr cmd");
    assert_eq!(out.status.code(), Some(1), "refused is exit status 1");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let tick = stdout
        .trim_end()
        .strip_prefix("refused: not in this fake (at tick ")
        .and_then(|t| t.strip_suffix(')'))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(tick.parse::<u64>().expect("tick") >= at, "{stdout}");

    // The telemetry (with its history) shows the armed loop from the tick
    // the arm was decided on.
    let out = Process::new(BBR)
        .args(["telemetry", "--count", "20", "--json", "--instance", &name])
        .output()
        .expect("bbr telemetry");
    let stdout = String::from_utf8(out.stdout).expect("utf-8");
    let last: serde_json::Value =
        serde_json::from_str(stdout.lines().last().expect("a line")).expect("json");
    assert!(last["tick"].as_u64().expect("tick") > at);
    assert_eq!(last["mode"], "armed");
    assert_eq!(last["controller"], "mpc");
}

#[test]
fn bbr_cmd_without_a_daemon_fails_with_status_2() {
    let name = instance("nodaemon");
    let out = Process::new(BBR)
        .args(["cmd", "arm", "--instance", &name])
        .output()
        .expect("bbr cmd");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("bbr/{name}/command")), "{stderr}");
}

#[test]
fn bbr_telemetry_with_a_count_gives_up_when_nothing_comes() {
    let name = instance("silent");
    let start = Instant::now();
    let out = Process::new(BBR)
        .args([
            "telemetry",
            "--count",
            "5",
            "--timeout-s",
            "0.5",
            "--instance",
            &name,
        ])
        .output()
        .expect("bbr telemetry");
    assert!(!out.status.success());
    assert!(start.elapsed() < Duration::from_secs(20));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no telemetry sample"), "{stderr}");
}

/// The demonstration with the fake loop in place of `bbr run
/// --virtual`: `bbr telemetry` started first receives every sample of 10 s
/// at 200 Hz, and a `bbr cmd arm` sent meanwhile shows in the sample of the
/// very tick it was accepted at. 10 s long: `cargo test -- --ignored`.
#[test]
#[ignore = "runs for 10 s"]
fn ten_seconds_at_200_hz_every_sample_and_the_command_in_its_tick() {
    let name = instance("tensec");
    let viewer = Process::new(BBR)
        .args([
            "telemetry",
            "--count",
            "2000",
            "--json",
            "--instance",
            &name,
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("bbr telemetry");
    std::thread::sleep(Duration::from_millis(500));
    let daemon = FakeDaemon::start(&name);
    std::thread::sleep(Duration::from_secs(3));
    let out = Process::new(BBR)
        .args(["cmd", "arm", "--instance", &name])
        .output()
        .expect("bbr cmd");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let at: u64 = stdout
        .trim()
        .strip_prefix("accepted at tick ")
        .unwrap_or_else(|| panic!("{stdout}"))
        .parse()
        .expect("tick");
    let out = viewer.wait_with_output().expect("bbr telemetry");
    drop(daemon);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    eprintln!("{stderr}");
    let samples: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .expect("utf-8")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let ticks: Vec<u64> = samples
        .iter()
        .map(|v| v["tick"].as_u64().expect("tick"))
        .collect();
    assert_eq!(ticks, (0..2000).collect::<Vec<_>>(), "gaps");
    let at = at as usize;
    assert_eq!(samples[at - 1]["mode"], "idle");
    assert_eq!(
        samples[at]["mode"], "armed",
        "the command took effect in its tick"
    );
}
