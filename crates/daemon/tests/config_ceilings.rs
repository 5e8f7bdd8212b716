//! Every config value and flag that weakens a safety check has a ceiling,
//! and `bbr config check` refuses what `bbr sim` or `bbr run` would
//! (issue 19: `max_tilt_deg = 89`, `overrun_streak = 4000000000`,
//! `current_mismatch_a = 1e308`, reference speeds of 1e6 m/s,
//! `loop_rate_hz = 1e6`, `--link-timeout-ms 100000000` were taken; a gear
//! ratio of 1e308 was met as "mass matrix is not positive definite"; a
//! gains file with every sign flipped passed on its header).

use bbr_daemon::config::Config;
use std::process::Command;

mod config_common;
use config_common::{SERIAL, SHIPPED, refusal, with};

/// The values of the issue, each refused with the field and the bound.
#[test]
fn each_value_that_switched_a_check_off_is_refused_with_its_bound() {
    for (field, value, needle) in [
        (
            "max_tilt_deg",
            "89",
            "safety.max_tilt_deg = 89: must be in (0, 30] deg",
        ),
        ("max_tilt_deg", "nan", "safety.max_tilt_deg = NaN"),
        (
            "overrun_streak",
            "4000000000",
            "safety.overrun_streak = 4000000000: must be 1 to 40",
        ),
        ("current_mismatch_a", "1e308", "must be in (0, 4] A"),
        (
            "current_mismatch_ticks",
            "41",
            "safety.current_mismatch_ticks = 41: must be 1 to 40",
        ),
        (
            "arm_tilt_deg",
            "15",
            "safety.arm_tilt_deg = 15: must be in (0, 10] deg",
        ),
        (
            "arm_tilt_rate_deg_s",
            "inf",
            "safety.arm_tilt_rate_deg_s = inf: must be in (0, 60] deg/s",
        ),
        (
            "arm_settle_s",
            "0",
            "safety.arm_settle_s = 0: must be in [0.05, 10] s",
        ),
        (
            "workspace_radius_m",
            "1e6",
            "safety.workspace_radius_m = 1000000: must be in (0, 100] m",
        ),
        (
            "max_trajectory_m",
            "1e9",
            "safety.max_trajectory_m = 1000000000: must be in (0, 1000] m",
        ),
        (
            "max_commands_per_s",
            "0",
            "safety.max_commands_per_s = 0: must be 1 to 100",
        ),
        (
            "slip_accel_limit_rad_s2",
            "1e9",
            "safety.slip_accel_limit_rad_s2 = 1000000000: must be in (0, 1000] rad/s^2",
        ),
        (
            "slip_spin_limit_rad_s",
            "inf",
            "safety.slip_spin_limit_rad_s = inf: must be in (0, 5] rad/s",
        ),
        (
            "slip_hold_s",
            "10",
            "safety.slip_hold_s = 10: must be in (0, 0.1] s",
        ),
        ("slip_hold_s", "nan", "safety.slip_hold_s = NaN"),
        (
            "loop_rate_hz",
            "1e6",
            "lqr.loop_rate_hz = 1000000: must be in [50, 1000] Hz",
        ),
        ("gear_ratio", "1e308", "the gear ratio must be in (0, 1000]"),
        ("m_s_kg", "1e308", "a mass must be in (0, 1000] kg"),
    ] {
        let msg = refusal(&with(field, value));
        assert!(msg.starts_with("robot.toml: "), "{field}: {msg}");
        assert!(msg.contains(&format!(".{field} = ")), "{field}: {msg}");
        assert!(msg.contains(needle), "{field} = {value}: {msg}");
    }
    // The arm tilt must lie below the fault's.
    let text = with("max_tilt_deg", "2.5");
    assert!(
        refusal(&text).contains("safety.arm_tilt_deg = 3: must be below max_tilt_deg (2.5)"),
        "{}",
        refusal(&text)
    );
    for (key, value, needle) in [
        (
            "velocity_m_s",
            "1e6",
            "reference.velocity_m_s = 1000000: must be in (0, 2] m/s",
        ),
        (
            "acceleration_m_s2",
            "5",
            "reference.acceleration_m_s2 = 5: must be in (0, 4] m/s^2",
        ),
        ("jerk_m_s3", "1e9", "reference.jerk_m_s3 = 1000000000"),
        ("snap_m_s4", "1e9", "reference.snap_m_s4 = 1000000000"),
    ] {
        let defaults = [
            ("velocity_m_s", "1.0"),
            ("acceleration_m_s2", "0.8"),
            ("jerk_m_s3", "50.0"),
            ("snap_m_s4", "1000.0"),
        ];
        let section: String = defaults
            .iter()
            .map(|(k, v)| format!("{k} = {}\n", if *k == key { value } else { v }))
            .collect();
        let msg = refusal(&format!("{SHIPPED}\n[reference]\n{section}"));
        assert!(msg.contains(needle), "{key}: {msg}");
    }
    // A serial link's timeout: at most 1000 ms.
    let slow = SERIAL.replacen("timeout_ms = 50", "timeout_ms = 100000000", 1);
    let msg = refusal(&format!("{SHIPPED}\n{slow}"));
    assert!(
        msg.contains("imu.timeout_ms") && msg.contains("must be 1 to 1000 ms, is 100000000"),
        "{msg}"
    );
    // The slip detector's limit against the motor board's encoders: 512
    // counts a turn read a steady wheel 982 rad/s^2 off at 200 Hz (two
    // counts a tick squared), so the default 500 would fire on the counts.
    let coarse = SERIAL.replacen("counts_per_rev = 56463", "counts_per_rev = 512", 1);
    let msg = refusal(&format!("{SHIPPED}\n{coarse}"));
    assert!(
        msg.contains("safety.slip_accel_limit_rad_s2 = 500: must be at least 982 rad/s^2")
            && msg.contains("serial.motors.board.counts_per_rev = 512 at 200 Hz"),
        "{msg}"
    );
    Config::from_toml(&format!("{SHIPPED}\n{SERIAL}"), "robot.toml").unwrap();
    // The same for the encoders given on the command line, before a port
    // is opened.
    each_refused(
        &[vec![
            "run",
            "--imu",
            "/no/such/imu",
            "--motors",
            "/no/such/motors",
            "--counts-per-rev",
            "512",
            "--no-telemetry",
        ]],
        &[
            "--counts-per-rev 512",
            "982 rad/s^2",
            "[safety] slip_accel_limit_rad_s2 = 500",
        ],
    );
    // The defaults sit inside every bound.
    Config::from_toml(SHIPPED, "robot.toml").unwrap();
}

/// Runs `bbr` with each of `runs`: each exits 1 with all of `needles` on
/// standard error.
fn each_refused(runs: &[Vec<&str>], needles: &[&str]) {
    for args in runs {
        let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: {err}");
        }
    }
}

/// `bbr config check` refuses what the daemon would: the same loader, and
/// the gains file's closed loop.
#[test]
fn config_check_refuses_what_run_refuses_and_a_tampered_gains_file() {
    let bbr = env!("CARGO_BIN_EXE_bbr");
    let dir = std::env::temp_dir().join(format!("bbr-ceilings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, with("max_tilt_deg", "89")).unwrap();
    let bad = bad.to_str().unwrap();
    each_refused(
        &[
            vec!["config", "check", bad],
            vec!["sim", "--duration", "0.1", "--config", bad],
            vec![
                "run",
                "--virtual",
                "--duration",
                "0.1",
                "--no-telemetry",
                "--config",
                bad,
            ],
        ],
        &["safety.max_tilt_deg = 89: must be in (0, 30] deg"],
    );
    // A gains file with every sign flipped: finite, well formed, the
    // header right; the closed loop is unstable and it is refused.
    let gains = dir.join("gains.toml");
    let out = Command::new(bbr)
        .args(["gains", "--out"])
        .arg(&gains)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&gains).unwrap();
    let mut file: toml::Table = toml::from_str(&text).unwrap();
    let flip = |v: &mut toml::Value| {
        for row in v.as_array_mut().unwrap() {
            for x in row.as_array_mut().unwrap() {
                *x = toml::Value::Float(-x.as_float().unwrap());
            }
        }
    };
    let g = file.get_mut("gains").unwrap().as_table_mut().unwrap();
    flip(g.get_mut("k").unwrap());
    flip(g.get_mut("k_discrete").unwrap());
    let flipped = dir.join("flipped.toml");
    std::fs::write(&flipped, toml::to_string(&file).unwrap()).unwrap();
    let cfg = dir.join("with-flipped.toml");
    std::fs::write(
        &cfg,
        SHIPPED.replace(
            "[controller]",
            "[controller]\ngains_file = \"flipped.toml\"",
        ),
    )
    .unwrap();
    let cfg = cfg.to_str().unwrap();
    each_refused(
        &[
            vec!["config", "check", cfg],
            vec![
                "run",
                "--virtual",
                "--duration",
                "0.1",
                "--no-telemetry",
                "--config",
                cfg,
            ],
        ],
        &["flipped.toml: gains.k_discrete refused", "unstable"],
    );
    let out = Command::new(bbr)
        .args(["sim", "--duration", "0.1", "--gains"])
        .arg(&flipped)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unstable"), "sim --gains: {err}");
    // The file as written passes.
    let ok = dir.join("with-gains.toml");
    std::fs::write(
        &ok,
        SHIPPED.replace("[controller]", "[controller]\ngains_file = \"gains.toml\""),
    )
    .unwrap();
    let out = Command::new(bbr)
        .args(["config", "check"])
        .arg(&ok)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}
