//! The test signal of `--excite` (issue 16): bounded by its amplitude, on
//! from `[excite] start_s` for the seconds asked, logged in `/torques`
//! (`excitation_x..z`), replayed bit for bit, ended for good by a fault;
//! its settings and the calibration's beyond their ceilings are refused,
//! naming the field.

use bbr_daemon::config::EMBEDDED_CONFIG;
use bbr_daemon::runtime::replay::{ReplayVerdict, replay_file};
use bbr_log::LogFile;
use bbr_robot::safety::Mode;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bbr(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(args)
        .output()
        .expect("bbr runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bbr-excitation-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// (t [s], excitation, mode) of every tick of `log`.
fn ticks(log: &Path) -> Vec<(f64, [f64; 3], Mode)> {
    let file = LogFile::open(log).unwrap();
    let mut out = Vec::new();
    file.for_each_record(|r| {
        let e = r.output.excitation_nm;
        out.push((r.t_ns as f64 * 1e-9, [e[0], e[1], e[2]], r.mode));
    })
    .unwrap();
    out
}

#[test]
fn the_signal_is_bounded_on_time_logged_and_replayed_bit_for_bit() {
    let dir = out_dir("window");
    let log = dir.join("excited.mcap");
    let (code, _, err) = bbr(&[
        "sim",
        "--scenario",
        "station",
        "--noise",
        "thesis",
        "--duration",
        "15",
        "--excite",
        "10",
        "--log",
        path(&log),
    ]);
    assert_eq!(code, 0, "{err}");
    let amplitude = [1.2, 1.2, 0.3];
    let mut on = 0;
    for (t, e, _) in ticks(&log) {
        for k in 0..3 {
            assert!(e[k].abs() <= amplitude[k] + 1e-12, "t {t}: {e:?}");
        }
        let inside = (2.0..12.0).contains(&t);
        if inside {
            // A PRBS is ± its amplitude on every axis.
            for k in 0..3 {
                assert!((e[k].abs() - amplitude[k]).abs() < 1e-12, "t {t}: {e:?}");
            }
            on += 1;
        } else {
            assert_eq!(e, [0.0; 3], "t {t}: the signal is off outside [2, 12) s");
        }
    }
    assert_eq!(on, 2000, "10 s at 200 Hz");
    // The replayed loop adds what was logged and gives the same commands.
    let replay = replay_file(&log).unwrap();
    assert_eq!(
        replay.verdict(),
        ReplayVerdict::Identical,
        "{:?}",
        replay.report
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_fault_ends_the_signal_for_good() {
    let dir = out_dir("fault");
    let log = dir.join("fault.mcap");
    // A config whose signal starts at once, with a broken controller.
    let config = dir.join("at-once.toml");
    std::fs::write(
        &config,
        EMBEDDED_CONFIG.replace("start_s = 2.0", "start_s = 0.0"),
    )
    .unwrap();
    let _ = bbr(&[
        "sim",
        "--scenario",
        "station",
        "--duration",
        "5",
        "--excite",
        "5",
        "--flip-sign",
        "--config",
        path(&config),
        "--log",
        path(&log),
    ]);
    let t = ticks(&log);
    let first_fault = t
        .iter()
        .position(|(_, _, m)| *m == Mode::Fault)
        .expect("the robot faults");
    assert!(
        t[..first_fault].iter().any(|(_, e, _)| *e != [0.0; 3]),
        "the signal ran"
    );
    // The fault's own tick computed its torques (the signal among them)
    // before the safety state machine zeroed them; from the next tick the
    // signal is gone.
    for (time, e, _) in &t[first_fault + 1..] {
        assert_eq!(*e, [0.0; 3], "t {time}: the signal ends with balancing");
    }
    assert!(
        t.len() > first_fault + 1,
        "ticks after the fault were logged"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn settings_beyond_their_ceilings_are_refused_naming_the_field() {
    let dir = out_dir("ceilings");
    for (from, to, field) in [
        (
            "amplitude_nm = [1.2, 1.2, 0.3]",
            "amplitude_nm = [1.2, 1.9, 0.3]",
            "excite.amplitude_nm[1]",
        ),
        (
            "band_hz = [0.1, 5.0]",
            "band_hz = [0.1, 80.0]",
            "excite.band_hz[1]",
        ),
        ("start_s = 2.0", "start_s = -1.0", "excite.start_s"),
        (
            "torque_scale = [1.0, 1.0, 1.0]",
            "torque_scale = [1.0, 1.0, 2.0]",
            "motors.torque_scale[2]",
        ),
        (
            "imu_level_offset_deg = [0.0, 0.0]",
            "imu_level_offset_deg = [12.0, 0.0]",
            "controller.imu_level_offset_deg[0]",
        ),
    ] {
        let text = EMBEDDED_CONFIG.replace(from, to);
        assert_ne!(text, EMBEDDED_CONFIG, "{from}");
        let file = dir.join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let (code, out, err) = bbr(&["config", "check", path(&file)]);
        assert_ne!(code, 0, "{to}: {out}");
        assert!(err.contains(field), "{to}: {err}");
    }
    // The signal's duration has a ceiling too.
    let (code, _, err) = bbr(&[
        "sim",
        "--scenario",
        "station",
        "--duration",
        "1",
        "--excite",
        "601",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("--excite 601") && err.contains("600"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
