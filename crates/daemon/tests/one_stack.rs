//! One robot stack: `bbr sim`, `bbr run --virtual` and `bbr replay` drive
//! the same supervised tick and log one schema (issue 13).
//!
//! - a push beyond `[safety] max_tilt_deg` is a fault in `bbr sim` at the
//!   same tick, for the same reason, as in `bbr run --virtual` under the
//!   same scenario, with zero torque from that tick on;
//! - an initial tilt beyond the limit is a fault in the first tick;
//! - `bbr replay` of a `bbr sim --log` file reproduces every command;
//! - the two commands' logs have the same schema (name and JSON schema) on
//!   every topic they share, and both carry the header metadata.

use bbr_log::LogFile;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::Mode;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bbr-one-stack-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped config with the line `from` replaced by `to`.
fn config_with(dir: &Path, from: &str, to: &str) -> PathBuf {
    let shipped = include_str!("../../../config/robot.toml");
    let changed = shipped.replacen(&format!("\n{from}\n"), &format!("\n{to}\n"), 1);
    assert_ne!(shipped, changed, "the shipped config has the line {from:?}");
    let path = dir.join("robot.toml");
    std::fs::write(&path, changed).unwrap();
    path
}

/// The shipped config with `[safety] max_tilt_deg` set to `tilt_deg`.
/// The arm tilt (3 deg) must lie below it: it is set to half the limit
/// when the limit is not above 3 deg.
fn config_with_tilt_limit(dir: &Path, tilt_deg: f64) -> PathBuf {
    let path = config_with(
        dir,
        "max_tilt_deg = 20.0       # fault beyond this estimated tilt (at most 30)",
        &format!("max_tilt_deg = {tilt_deg:?}"),
    );
    if tilt_deg <= 3.0 {
        let text = std::fs::read_to_string(&path).unwrap();
        let changed = text.replacen(
            "\narm_tilt_deg = 3.0\n",
            &format!("\narm_tilt_deg = {:?}\n", tilt_deg / 2.0),
            1,
        );
        assert_ne!(text, changed, "the shipped config has arm_tilt_deg = 3.0");
        std::fs::write(&path, changed).unwrap();
    }
    path
}

/// The shipped config with `[motors] max_torque_nm` set.
fn config_with_motor_limit(dir: &Path, max_torque_nm: f64) -> PathBuf {
    config_with(
        dir,
        "max_torque_nm = 3.75",
        &format!("max_torque_nm = {max_torque_nm:?}"),
    )
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(BBR).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "bbr {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bbr {args:?} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn records(path: &Path) -> Vec<LoopRecord> {
    let log = LogFile::open(path).unwrap();
    let mut recs = Vec::new();
    let recovery = log.for_each_record(|r| recs.push(*r)).unwrap();
    assert!(recovery.complete, "{}: not complete", path.display());
    recs
}

/// The first fault of a summary: (tick, kind).
fn first_fault(summary: &serde_json::Value) -> (u64, String) {
    let f = &summary["faults"][0];
    (
        f["tick"]
            .as_u64()
            .unwrap_or_else(|| panic!("no fault: {summary}")),
        f["detail"]["kind"].as_str().unwrap().to_string(),
    )
}

/// From the fault's tick on, the torque is zero and the mode is fault.
fn zero_torque_from(recs: &[LoopRecord], tick: u64) {
    assert!(
        recs.iter().any(|r| r.tick == tick),
        "no record of tick {tick}"
    );
    for r in recs.iter().filter(|r| r.tick >= tick) {
        assert_eq!(r.mode, Mode::Fault, "tick {}", r.tick);
        assert_eq!(r.command_nm, nalgebra::Vector3::zeros(), "tick {}", r.tick);
    }
    for r in recs.iter().filter(|r| r.tick < tick) {
        assert_eq!(r.mode, Mode::Balancing, "tick {}", r.tick);
    }
}

#[test]
fn a_push_beyond_the_tilt_limit_faults_at_the_same_tick_in_sim_and_run_virtual() {
    let dir = out_dir("push");
    // The push (30 N for 0.1 s at 0.6 m, at 1 s) tilts the robot by about
    // 5 degrees: beyond a 3 degree limit.
    let config = config_with_tilt_limit(&dir, 3.0);
    let cfg = config.to_str().unwrap();
    let sim_log = dir.join("sim.mcap");
    let run_log = dir.join("run.mcap");
    let sim = run_json(&[
        "sim",
        "--config",
        cfg,
        "--scenario",
        "push",
        "--noise",
        "off",
        "--estimator",
        "complementary",
        "--duration",
        "3",
        "--log",
        sim_log.to_str().unwrap(),
        "--summary-json",
        "-",
    ]);
    let run = run_json(&[
        "run",
        "--virtual",
        "--config",
        cfg,
        "--scenario",
        "push",
        "--noise",
        "off",
        "--estimator",
        "complementary",
        "--duration",
        "3",
        "--no-telemetry",
        "--log",
        run_log.to_str().unwrap(),
        "--summary-json",
        "-",
    ]);
    let (sim_tick, sim_kind) = first_fault(&sim);
    let (run_tick, run_kind) = first_fault(&run);
    assert_eq!(sim_kind, "tilt_limit");
    assert_eq!(run_kind, "tilt_limit");
    assert_eq!(sim_tick, run_tick, "sim {sim}\nrun {run}");
    // After the push starts (tick 200) and before it could have fallen far.
    assert!((200..300).contains(&sim_tick), "{sim_tick}");
    zero_torque_from(&records(&sim_log), sim_tick);
    zero_torque_from(&records(&run_log), run_tick);
    // Both faulted on the same tilt.
    let a = &sim["faults"][0]["detail"]["tilt_rad"];
    let b = &run["faults"][0]["detail"]["tilt_rad"];
    assert_eq!(a, b, "the same tick sees the same estimate");
}

#[test]
fn an_initial_tilt_beyond_the_limit_is_a_fault_in_the_first_tick() {
    let dir = out_dir("tilt");
    let config = config_with_tilt_limit(&dir, 8.0);
    let log = dir.join("sim.mcap");
    // The inverse step starts at 10 degrees.
    let sim = run_json(&[
        "sim",
        "--config",
        config.to_str().unwrap(),
        "--scenario",
        "inverse-step",
        "--duration",
        "1",
        "--log",
        log.to_str().unwrap(),
        "--summary-json",
        "-",
    ]);
    assert_eq!(first_fault(&sim), (0, "tilt_limit".to_string()));
    let recs = records(&log);
    assert_eq!(recs[0].mode, Mode::Fault);
    assert!(
        recs.iter()
            .all(|r| r.command_nm == nalgebra::Vector3::zeros())
    );
    // Without the torque it falls.
    assert_eq!(sim["fell"], true);
}

#[test]
fn a_sim_log_replays_bit_for_bit() {
    let dir = out_dir("replay");
    for (name, args) in [
        // The inverse step and the move, with noise and the Kalman filters.
        (
            "demo",
            vec![
                "--scenario",
                "demo",
                "--noise",
                "thesis",
                "--estimator",
                "kalman",
                "--duration",
                "6",
            ],
        ),
        // A disturbance on the measurement (the offset is logged).
        (
            "disturbance",
            vec!["--scenario", "disturbance", "--noise", "thesis"],
        ),
        // The SISO cascade with the FIR.
        (
            "siso",
            vec![
                "--scenario",
                "push",
                "--controller",
                "siso",
                "--torque-filter",
                "--noise",
                "thesis",
            ],
        ),
    ] {
        let log = dir.join(format!("{name}.mcap"));
        let mut a = vec!["sim", "--log", log.to_str().unwrap()];
        a.extend(args);
        let out = Command::new(BBR).args(&a).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = Command::new(BBR)
            .args(["replay", log.to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{name}: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("identical"), "{name}: {text}");
        let h = LogFile::open(&log).unwrap().header().clone();
        assert_eq!(h.clock, bbr_log::header::LogClock::Simulated);
        assert_eq!(h.seed, Some(1));
    }
}

#[test]
fn a_sim_log_is_a_pure_function_of_its_inputs() {
    let dir = out_dir("bytes");
    let mut files = Vec::new();
    // The same command line twice (the header records it, the log's path
    // included).
    for _ in 0..2 {
        let log = dir.join("push.mcap");
        let out = Command::new(BBR)
            .args([
                "sim",
                "--scenario",
                "push",
                "--noise",
                "thesis",
                "--log",
                log.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(out.status.success());
        files.push(std::fs::read(&log).unwrap());
    }
    assert_eq!(files[0], files[1], "two runs of one scenario differ");
}

/// Topic → (schema name, schema data) of a log.
fn schemas(path: &Path) -> BTreeMap<String, (String, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (c.topic.clone(), (s.name.clone(), s.data.to_vec()))
        })
        .collect()
}

#[test]
fn sim_and_run_virtual_logs_share_one_schema_and_carry_the_header() {
    let dir = out_dir("schema");
    let sim_log = dir.join("sim.mcap");
    let run_log = dir.join("run.mcap");
    let out = Command::new(BBR)
        .args(["sim", "--scenario", "station", "--duration", "1", "--log"])
        .arg(&sim_log)
        .output()
        .unwrap();
    assert!(out.status.success());
    let out = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "1",
            "--no-telemetry",
            "--log",
        ])
        .arg(&run_log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = schemas(&sim_log);
    let b = schemas(&run_log);
    let shared: Vec<&String> = a.keys().filter(|t| b.contains_key(*t)).collect();
    // Every topic of the log is in both (the virtual robot has the truth
    // too), the 3D view's among them.
    assert_eq!(
        shared.len(),
        bbr_log::messages::TOPICS.len() + bbr_foxglove::TOPICS.len(),
        "{a:?}\n{b:?}"
    );
    for topic in shared {
        assert_eq!(a[topic].0, b[topic].0, "{topic}: schema names differ");
        assert_eq!(a[topic].1, b[topic].1, "{topic}: schemas differ");
        let family = if bbr_foxglove::TOPICS.contains(&topic.as_str()) {
            "foxglove."
        } else {
            "bbr."
        };
        assert!(a[topic].0.starts_with(family), "{topic}: {}", a[topic].0);
    }
    let sim = LogFile::open(&sim_log).unwrap();
    let run = LogFile::open(&run_log).unwrap();
    assert_eq!(sim.header().clock, bbr_log::header::LogClock::Simulated);
    assert_eq!(run.header().clock, bbr_log::header::LogClock::Wall);
    for h in [sim.header(), run.header()] {
        assert_eq!(h.bbr_version, env!("CARGO_PKG_VERSION"));
        assert!(
            h.command.contains("bbr") || h.command.contains("sim"),
            "{}",
            h.command
        );
        assert!(h.config_toml.contains("[robot]"));
    }
}

#[test]
fn the_motor_limit_of_the_config_bounds_every_command() {
    let dir = out_dir("motors");
    let config = config_with_motor_limit(&dir, 2.5);
    let cfg = config.to_str().unwrap();
    let peak = |s: &serde_json::Value| {
        s["peak_torque_nm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    // The 10 degree inverse step asks for more than 2.5 N m.
    let step = [
        "--scenario",
        "inverse-step",
        "--duration",
        "3",
        "--summary-json",
        "-",
    ];
    let mut a = vec!["sim", "--config", cfg];
    a.extend(step);
    let limited = run_json(&a);
    let mut a = vec!["sim"];
    a.extend(step);
    let shipped = run_json(&a);
    assert!(peak(&shipped) > 2.5, "{shipped}");
    assert!(peak(&limited) <= 2.5 + 1e-12, "{limited}");
    // Saturation is counted against 2.5: more ticks are limited than at 3.75.
    let sat = |s: &serde_json::Value| s["saturated_fraction"].as_f64().unwrap();
    assert!(
        sat(&limited) > sat(&shipped),
        "{} vs {}",
        sat(&limited),
        sat(&shipped)
    );
    assert_eq!(limited["fell"], false);

    // The daemon on the virtual robot: every wheel command within 2.5 N m.
    let log = dir.join("run.mcap");
    let run = run_json(&[
        "run",
        "--virtual",
        "--config",
        cfg,
        "--initial-tilt-deg",
        "10",
        "--duration",
        "2",
        "--no-telemetry",
        "--log",
        log.to_str().unwrap(),
        "--summary-json",
        "-",
    ]);
    assert!(peak(&run) <= 2.5 + 1e-12, "{run}");
    let recs = records(&log);
    assert!(
        recs.iter().any(|r| r.output.saturated),
        "the step should saturate"
    );
    for r in &recs {
        assert!(
            r.command_nm.amax() <= 2.5 + 1e-12,
            "tick {}: {}",
            r.tick,
            r.command_nm
        );
    }
    assert_eq!(
        LogFile::open(&log).unwrap().header().choices.max_torque_nm,
        2.5
    );

    // The requirement check judges the peak torque against 2.5 N m.
    let out = Command::new(BBR)
        .args(["design", "check", "--config", cfg, "--json"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("<= 2.5 N m"), "{text}");
    assert!(!text.contains("<= 3.75 N m"), "{text}");
}
