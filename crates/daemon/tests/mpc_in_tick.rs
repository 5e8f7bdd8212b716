//! The MPC planned in the loop's own ticks (issue 18, `[mpc] planner =
//! "tick"`, the default): `bbr run --virtual --controller mpc` keeps the
//! loop's period as the LQR does on the same machine in the same test, and
//! `bbr replay` of its log reproduces every command bit for bit.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("bbr-mpc-in-tick-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `bbr run --virtual` with `controller` for 8 s, told `goto 3 1` over the
/// command path once it runs; its summary.
fn run(controller: &str, log: Option<&str>) -> serde_json::Value {
    let instance = format!("mpc-in-tick-{controller}-{}", std::process::id());
    let mut args = vec![
        "run",
        "--virtual",
        "--controller",
        controller,
        "--duration",
        "8",
        "--summary-json",
        "-",
        "--ipc-instance",
        &instance,
    ];
    if let Some(log) = log {
        args.extend(["--log", log]);
    }
    let daemon = Command::new(BBR)
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The daemon answers once its loop runs.
    let started = Instant::now();
    loop {
        let out = Command::new(BBR)
            .args(["cmd", "--instance", &instance, "goto", "3", "1"])
            .output()
            .unwrap();
        if out.status.success() {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "goto not accepted: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = daemon.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "bbr {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bbr {args:?}: no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no {key} in the summary: {v}"))
}

#[test]
fn the_mpc_in_the_tick_keeps_the_period_and_its_run_replays_bit_for_bit() {
    let dir = out_dir();
    let log = dir.join("mpc.mcap");
    let lqr = run("lqr", None);
    let mpc = run("mpc", Some(log.to_str().unwrap()));
    let counters = &mpc["mpc"];
    println!(
        "missed ticks: LQR {}, MPC {}; compute p50/p99/max: LQR {}/{}/{} us, MPC {}/{}/{} us; \
         wake latency p99: LQR {} us, MPC {} us; MPC {counters}",
        lqr["missed_ticks"],
        mpc["missed_ticks"],
        lqr["compute_p50_us"],
        lqr["compute_p99_us"],
        lqr["compute_max_us"],
        mpc["compute_p50_us"],
        mpc["compute_p99_us"],
        mpc["compute_max_us"],
        lqr["wake_latency_p99_us"],
        mpc["wake_latency_p99_us"],
    );
    // The MPC balanced and moved, on its plans.
    assert_eq!(mpc["fell"], false, "{mpc}");
    let end = &mpc["final_position_m"];
    let (x, y) = (end[0].as_f64().unwrap(), end[1].as_f64().unwrap());
    assert!(
        (x - 3.0).hypot(y - 1.0) < 0.05,
        "ended at ({x}, {y}): {mpc}"
    );
    let tracking = f(counters, "tracking_ticks");
    let fallback = f(counters, "fallback_ticks");
    assert!(
        tracking > 0.95 * (tracking + fallback),
        "tracked {tracking} ticks, fell back {fallback}"
    );
    // A capped solve is counted, and the loop goes on with the last plan
    // (under the thesis's noise one in a few hundred is).
    let unsolved = f(counters, "capped_solves") + f(counters, "solve_failures");
    assert!(unsolved <= 0.01 * f(counters, "plans"), "{counters}");
    // The period: no missed ticks beyond the machine's own (those the LQR,
    // whose tick takes a microsecond, also meets on this machine), and no
    // overrun streak (a fault).
    // In a debug build (plain `cargo test`) the solver's 13 iterations take
    // up to a period on this machine on a slow day (p99 3.1 ms, max 9.2 ms
    // once), so the timing is judged in a release build (`cargo test
    // --release`); a debug run only shows that no overrun streak faulted
    // the run (it arrived, above).
    let (missed_lqr, missed_mpc) = (f(&lqr, "missed_ticks"), f(&mpc, "missed_ticks"));
    let (overruns_lqr, overruns_mpc) = (f(&lqr, "overruns"), f(&mpc, "overruns"));
    if !cfg!(debug_assertions) {
        assert!(
            missed_mpc <= 2.0 * missed_lqr + 3.0,
            "MPC missed {missed_mpc} ticks, the LQR {missed_lqr}"
        );
        assert!(
            overruns_mpc <= 2.0 * overruns_lqr + 3.0,
            "MPC overran {overruns_mpc} ticks, the LQR {overruns_lqr}"
        );
    }
    // The log replays bit for bit.
    let out = Command::new(BBR)
        .args(["replay", log.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("identical"), "{text}");
}

#[test]
fn a_sim_mpc_log_is_refused_by_replay_naming_the_preview() {
    // `bbr sim`'s MPC previews the scenario's reference over its horizon,
    // which the log does not hold: replay says so rather than differ.
    let dir = out_dir();
    let log = dir.join("sim-mpc.mcap");
    let out = Command::new(BBR)
        .args(["sim", "--scenario", "move", "--controller", "mpc"])
        .args(["--duration", "1", "--log", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(BBR)
        .args(["replay", log.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("previewed the scenario's reference"), "{err}");
}
