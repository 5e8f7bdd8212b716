//! Must-show 3 of issue 19, the soak: `bbr run --virtual` (the virtual
//! robot in a harness) for `BBR_SOAK_S` seconds (default 600) with a fault
//! from the matrix injected every few seconds (`--inject-stdin`; the
//! faults, their order, lengths and pauses drawn from `BBR_SOAK_SEED`,
//! default 19), and moderate pushes between, that the robot must ride out.
//! After each fault, `bbr cmd reset` and `bbr cmd arm`. It then checks:
//!
//! - every injected fault is caught with its reason (the log's faults, in
//!   order, one per injection, between its arm and its reset), and no
//!   other fault happened (a push is ridden out: no fault);
//! - each reset and each arm is accepted, and the robot balances again
//!   before the next injection;
//! - the true tilt never exceeds `[safety] max_tilt_deg` while armed or
//!   balancing;
//! - the daemon exits 0 and nothing panics;
//! - `bbr replay` of the log says identical (exit 0) for every tick.
//!
//! Ignored by default (10 minutes): `BBR_SOAK_S=60 cargo test -p bbr-daemon
//! --test soak -- --ignored --nocapture`. It prints one line of figures.

use bbr_log::LogFile;
use bbr_robot::safety::{FaultReason, Mode};
use bbr_robot::supervisor::tilt_rad;
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");
/// The shipped config's `[safety] max_tilt_deg`.
const MAX_TILT_DEG: f64 = 20.0;

/// SplitMix64: a seeded generator, enough to draw a schedule.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// What an injection must give.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    /// A fault for this reason.
    Fault(&'static str),
    /// No fault (a push the robot rides out).
    Nothing,
}

/// The matrix's faults the virtual robot can be given, as
/// `--inject-stdin` lines, the reason each must fault with, and how long
/// the injection lasts [s].
fn draw(rng: &mut Rng) -> (String, Expect, f64) {
    let hold_s = rng.uniform(0.1, 0.6);
    match rng.below(10) {
        0 => (
            "silent_imu".into(),
            Expect::Fault("sensor_silent imu"),
            hold_s,
        ),
        1 => (
            "silent_motors".into(),
            Expect::Fault("sensor_silent motors"),
            hold_s,
        ),
        2 => ("stale_imu".into(), Expect::Fault("stale_data imu"), hold_s),
        3 => (
            "stale_motors".into(),
            Expect::Fault("stale_data motors"),
            hold_s,
        ),
        4 => {
            let bit = 1u32 << rng.below(8);
            (
                format!("motor_fault {bit}"),
                Expect::Fault("motor_fault"),
                hold_s,
            )
        }
        5 => {
            let a = rng.uniform(2.5, 6.0) * if rng.below(2) == 0 { 1.0 } else { -1.0 };
            (
                format!("current_offset_a {a:.2}"),
                Expect::Fault("current_mismatch"),
                hold_s.max(0.2),
            )
        }
        6 => ("nan_gyro".into(), Expect::Fault("non_finite"), hold_s),
        7 => (
            format!("slow_ticks_ms {:.1}", rng.uniform(7.0, 12.0)),
            Expect::Fault("overrun_streak"),
            // Long enough for 5 overruns in a row, short enough to
            // leave the machine to the others.
            rng.uniform(0.08, 0.2),
        ),
        _ => {
            // A push the controller rides out (20-40 N for 0.1-0.3 s).
            let f = rng.uniform(20.0, 40.0);
            let a = rng.uniform(0.0, std::f64::consts::TAU);
            (
                format!("push {:.1} {:.1}", f * a.cos(), f * a.sin()),
                Expect::Nothing,
                rng.uniform(0.1, 0.3),
            )
        }
    }
}

/// A fault's kind as the log names it, with the sensor where it has one
/// (`stale_data imu`).
fn reason_name(r: &FaultReason) -> String {
    let v = serde_json::to_value(r).expect("a reason serializes");
    let kind = v["kind"].as_str().unwrap_or("?");
    match v["sensor"].as_str() {
        Some(sensor) => format!("{kind} {sensor}"),
        None => kind.to_string(),
    }
}

/// `bbr cmd --instance INSTANCE WORDS`: (accepted, the tick it answered at).
fn cmd(instance: &str, words: &[&str]) -> (bool, Option<u64>, String) {
    let out = Command::new(BBR)
        .args(["cmd", "--instance", instance, "--timeout-ms", "2000"])
        .args(words)
        .output()
        .expect("bbr cmd");
    let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let tick = text
        .rsplit("tick ")
        .next()
        .and_then(|t| t.trim_end_matches(')').parse().ok());
    (out.status.success(), tick, text)
}

fn inject(stdin: &mut ChildStdin, line: &str) {
    writeln!(stdin, "{line}").expect("write to bbr run's standard input");
    stdin.flush().expect("flush");
}

fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        assert!(t0.elapsed() < limit, "bbr run did not end within {limit:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// One injection and the ticks of the reset and the arm after it.
struct Cycle {
    line: String,
    expect: Expect,
    /// The tick of the accepted arm before the injection (or 0).
    armed_tick: u64,
    /// The tick of the accepted reset after a fault.
    reset_tick: Option<u64>,
}

fn env_f64(name: &str, default: f64) -> f64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v:?} is not a number")),
        Err(_) => default,
    }
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("bbr-soak-{}-{name}", std::process::id()))
}

/// Replays `log`; it must exit 0 and say identical.
fn replay(log: &Path) -> Value {
    let out = Command::new(BBR)
        .arg("replay")
        .arg(log)
        .args(["--summary-json", "-"])
        .output()
        .expect("bbr replay");
    assert!(
        out.status.success(),
        "bbr replay {}: {}\n{}",
        log.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("replay JSON")
}

#[test]
#[ignore = "the soak: 10 minutes by default (BBR_SOAK_S), run by hand"]
fn soak_random_faults_are_caught_and_reset_recovers() {
    let soak_s = env_f64("BBR_SOAK_S", 600.0);
    let seed = env_f64("BBR_SOAK_SEED", 19.0) as u64;
    let wall = Instant::now();
    let log = tmp("run.mcap");
    let summary_path = tmp("summary.json");
    let instance = format!("soak{}", std::process::id());
    let mut daemon = Command::new(BBR)
        .args(["run", "--virtual", "--harness", "--inject-stdin"])
        .args(["--seed", &seed.to_string(), "--ipc-instance", &instance])
        // The loop under SCHED_FIFO where allowed (else a warning): the
        // machine's other load must not look like an injected overrun.
        .args(["--realtime-priority", "50"])
        .arg("--log")
        .arg(&log)
        .arg("--summary-json")
        .arg(&summary_path)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start bbr run");
    let mut stdin = daemon.stdin.take().expect("stdin");
    let stderr = daemon.stderr.take().expect("stderr");
    let stderr_reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::BufReader::new(stderr), &mut s).ok();
        s
    });
    // Wait for the command bridge: a disarm, then an arm, answered.
    let t0 = Instant::now();
    let mut armed_tick = loop {
        let (ok, tick, text) = cmd(&instance, &["disarm"]);
        if ok {
            let (ok, tick, text) = cmd(&instance, &["arm"]);
            assert!(ok, "arm at start: {text}");
            break tick.expect("a tick");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the daemon never answered: {text} {tick:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let mut rng = Rng(seed);
    let mut cycles: Vec<Cycle> = Vec::new();
    while wall.elapsed().as_secs_f64() < soak_s {
        // Balance a few seconds (the ramp takes 1 s), then inject.
        std::thread::sleep(Duration::from_secs_f64(rng.uniform(2.0, 4.0)));
        let (line, expect, hold_s) = draw(&mut rng);
        inject(&mut stdin, &line);
        std::thread::sleep(Duration::from_secs_f64(hold_s));
        inject(&mut stdin, "clear");
        let mut cycle = Cycle {
            line,
            expect,
            armed_tick,
            reset_tick: None,
        };
        if expect != Expect::Nothing {
            // The fault holds (zero torque, caught by the harness) until
            // the reset.
            std::thread::sleep(Duration::from_millis(200));
            let (ok, tick, text) = cmd(&instance, &["reset"]);
            assert!(ok, "reset after {:?}: {text}", cycle.line);
            cycle.reset_tick = tick;
            let (ok, tick, text) = cmd(&instance, &["arm"]);
            assert!(ok, "arm after {:?}: {text}", cycle.line);
            armed_tick = tick.expect("a tick");
        }
        cycles.push(cycle);
    }
    // Let the last arm start balancing, then stop the daemon.
    std::thread::sleep(Duration::from_secs(2));
    drop(stdin);
    // SAFETY: kill sends a signal to a child we own.
    assert_eq!(unsafe { libc::kill(daemon.id() as i32, libc::SIGINT) }, 0);
    let status = wait(&mut daemon, Duration::from_secs(60));
    let stderr = stderr_reader.join().expect("stderr");
    assert!(status.success(), "bbr run: {status}\n{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).expect("summary"))
            .expect("summary JSON");
    let ticks = summary["ticks"].as_u64().expect("ticks");

    // The log: every fault episode (the tick a fault began, its reason),
    // and the peak true tilt while armed or balancing.
    let file = LogFile::open(&log).expect("the log");
    let mut episodes: Vec<(u64, String)> = Vec::new();
    let mut balancing_ticks: Vec<u64> = Vec::new();
    let mut prev = Mode::Idle;
    let mut peak_tilt_deg = 0f64;
    let mut records = 0u64;
    let recovery = file
        .for_each_record(|r| {
            records += 1;
            if r.mode == Mode::Fault && prev != Mode::Fault {
                let reason = r.fault.as_ref().map_or("none".into(), reason_name);
                episodes.push((r.tick, reason));
            }
            if r.mode == Mode::Balancing && prev != Mode::Balancing {
                balancing_ticks.push(r.tick);
            }
            if matches!(r.mode, Mode::Armed | Mode::Balancing) {
                let truth = r.frame.truth.expect("the virtual robot's truth");
                peak_tilt_deg = peak_tilt_deg.max(tilt_rad(&truth.state).to_degrees());
            }
            prev = r.mode;
        })
        .expect("read the log");
    assert!(recovery.complete, "the log is complete");
    assert_eq!(records, ticks, "every tick logged");

    // Each fault injection: exactly one fault, with its reason, since the
    // reset before it and before its own reset (a fault during a push
    // would fall there too); balancing again after the arm that followed.
    let mut faults_injected = 0;
    let mut caught = 0;
    let mut pushes = 0;
    let mut unexplained: Vec<String> = Vec::new();
    let mut prev_reset = 0u64;
    for c in &cycles {
        let want = match c.expect {
            Expect::Nothing => {
                pushes += 1;
                continue;
            }
            Expect::Fault(want) => want,
        };
        faults_injected += 1;
        let reset = c.reset_tick.expect("the reset's tick");
        let mine: Vec<&(u64, String)> = episodes
            .iter()
            .filter(|(t, _)| *t > prev_reset && *t < reset)
            .collect();
        match mine.as_slice() {
            [(t, got)] if got == want && *t > c.armed_tick => caught += 1,
            _ => unexplained.push(format!(
                "{:?} (armed at tick {}, reset at {reset}) wanted one {want} fault, got {mine:?}",
                c.line, c.armed_tick
            )),
        }
        assert!(
            balancing_ticks.iter().any(|&t| t > reset),
            "no balancing after the reset at tick {reset} ({:?})",
            c.line
        );
        prev_reset = reset;
    }
    for (t, r) in episodes.iter().filter(|(t, _)| *t > prev_reset) {
        unexplained.push(format!("{r} at tick {t}, after the last reset"));
    }

    let replay = replay(&log);
    assert_eq!(replay["identical"], true, "{replay}");
    assert_eq!(replay["records"].as_u64(), Some(ticks), "{replay}");
    let line = format!(
        "soak: {soak_s:.0} s of bbr run --virtual (seed {seed}), {faults_injected} faults injected, \
         {caught} caught with their reason, {pushes} pushes ridden out, {} unexplained; \
         peak true tilt while armed or balancing {peak_tilt_deg:.2} deg (limit {MAX_TILT_DEG}); \
         {ticks} ticks, replay identical; wall {:.0} s",
        unexplained.len(),
        wall.elapsed().as_secs_f64()
    );
    eprintln!("{line}");
    assert!(unexplained.is_empty(), "{line}\n{unexplained:#?}");
    assert_eq!(caught, faults_injected, "{line}");
    assert!(faults_injected > 0, "{line}");
    assert!(peak_tilt_deg < MAX_TILT_DEG, "{line}");
    std::fs::remove_file(&log).ok();
    std::fs::remove_file(&summary_path).ok();
}
