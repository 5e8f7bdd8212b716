//! Each refused configuration, with its message (issue: plant, must-show 5).

use bbr_daemon::config::{Config, LoadError};
use std::path::Path;

mod config_common;
use config_common::{SERIAL, SHIPPED, refusal as message, with};

#[test]
fn the_shipped_file_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robot.toml");
    Config::load(&path).expect("config/robot.toml is valid");
}

#[test]
fn a_missing_file_is_named() {
    let err = Config::load(Path::new("/no/such/robot.toml")).unwrap_err();
    assert!(matches!(err, LoadError::Read { .. }));
    assert_eq!(
        err.to_string(),
        "cannot read config file /no/such/robot.toml"
    );
    let chain = format!("{:#}", anyhow::Error::from(err));
    assert!(chain.contains("No such file"), "{chain}");
}

#[test]
fn a_syntax_error_has_line_and_column() {
    let text = SHIPPED.replacen("m_s_kg = 3.2", "m_s_kg = = 3.2", 1);
    let line = SHIPPED
        .lines()
        .position(|l| l.starts_with("m_s_kg"))
        .unwrap()
        + 1;
    let err = Config::from_toml(&text, "robot.toml").unwrap_err();
    match &err {
        LoadError::Parse {
            line: l, column, ..
        } => {
            assert_eq!(*l, line);
            assert_eq!(*column, 10);
        }
        other => panic!("{other:?}"),
    }
    assert!(
        err.to_string()
            .starts_with(&format!("robot.toml:{line}:10: ")),
        "{err}"
    );
}

#[test]
fn an_unknown_key_is_named() {
    let text = SHIPPED.replacen("[robot]\n", "[robot]\nm_z_kg = 1.0\n", 1);
    let msg = message(&text);
    assert!(msg.contains("unknown field `m_z_kg`"), "{msg}");
    assert!(msg.starts_with("robot.toml:"), "{msg}");
    let text = format!("{SHIPPED}\n[motor]\nx = 1\n");
    assert!(message(&text).contains("unknown field `motor`"));
    let text = SHIPPED.replacen("[motors]\n", "[motors]\nmax_current_a = 4.0\n", 1);
    assert!(message(&text).contains("unknown field `max_current_a`"));
}

#[test]
fn a_missing_field_is_named() {
    let text: String = SHIPPED
        .lines()
        .filter(|l| !l.starts_with("r_s_m"))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(message(&text).contains("missing field `r_s_m`"));
}

#[test]
fn zero_or_negative_masses_and_lengths_are_refused() {
    assert_eq!(
        message(&with("m_s_kg", "0.0")),
        "robot.toml: robot.m_s_kg = 0: a mass must be in (0, 1000] kg"
    );
    assert_eq!(
        message(&with("m_b1_kg", "-6.2")),
        "robot.toml: robot.m_b1_kg = -6.2: a mass must be in (0, 1000] kg"
    );
    assert_eq!(
        message(&with("r_w_m", "-0.05")),
        "robot.toml: robot.r_w_m = -0.05: a length must be in (0, 10] m"
    );
    assert_eq!(
        message(&with("l_measured_m", "0.0")),
        "robot.toml: robot.l_measured_m = 0: a length must be in (0, 10] m"
    );
    assert_eq!(
        message(&with("h_m", "0.5")),
        "robot.toml: robot.h1_m = 0.66: the upper and lower parts (h1_m + h2_m) must fit in the body's height h_m"
    );
}

#[test]
fn alpha_outside_0_to_90_degrees_is_refused() {
    for v in ["0.0", "90.0", "-10.0", "120.0"] {
        let msg = message(&with("alpha_deg", v));
        assert!(
            msg.ends_with("the wheel angle alpha must lie strictly between 0 and 90 degrees"),
            "{msg}"
        );
        assert!(msg.contains("robot.alpha_deg"));
    }
    assert!(Config::from_toml(&with("alpha_deg", "89.0"), "x").is_ok());
}

#[test]
fn a_wrong_kinematics_is_refused() {
    let msg = message(&SHIPPED.replace("kinematics = \"physical\"", "kinematics = \"magic\""));
    assert!(msg.contains("unknown variant `magic`"), "{msg}");
}

#[test]
fn a_serial_section_is_read_and_checked() {
    let c = Config::from_toml(&format!("{SHIPPED}\n{SERIAL}"), "robot.toml").unwrap();
    let serial = c.serial.expect("the [serial] section");
    assert_eq!(serial.imu.port.path, "/no/such/imu");
    let bad = format!(
        "{SHIPPED}\n{}",
        SERIAL.replace(
            "baud = 460800 }\n\n[serial.motors",
            "baud = 0 }\n\n[serial.motors"
        )
    );
    let msg = message(&bad);
    assert!(
        msg.starts_with("robot.toml: serial.") && msg.contains("imu.port.baud"),
        "{msg}"
    );
}

#[test]
fn bbr_run_names_a_missing_port_from_the_config_and_needs_ports() {
    let dir = std::env::temp_dir().join(format!("bbr-serial-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.toml");
    std::fs::write(&path, format!("{SHIPPED}\n{SERIAL}")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["run", "--duration", "1", "--config"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("the IMU port /no/such/imu does not exist"),
        "{err}"
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["run", "--duration", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no robot: give --virtual"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_daemon_sections_are_checked_field_by_field() {
    for (field, value, needle) in [
        (
            "max_tilt_deg",
            "95.0",
            "safety.max_tilt_deg = 95: must be in (0, 30] deg",
        ),
        ("ramp_s", "-1.0", "safety.ramp_s = -1: must be in [0, 10] s"),
        (
            "overrun_streak",
            "0",
            "safety.overrun_streak = 0: must be 1 to 40",
        ),
        (
            "current_mismatch_ticks",
            "0",
            "safety.current_mismatch_ticks = 0",
        ),
        (
            "estimator",
            "\"truth\"",
            "controller.estimator = truth: the true state exists only in simulation",
        ),
        (
            "priority",
            "120",
            "realtime.priority = 120: must be 0 (off) to 99",
        ),
        ("spin_us", "5000", "realtime.spin_us = 5000"),
        (
            "flush_interval_ms",
            "5000",
            "logging.flush_interval_ms = 5000: must be 10 to 1000",
        ),
        ("queue_len", "1", "logging.queue_len = 1"),
        ("instance", "\"a b\"", "telemetry.instance = a b"),
        ("kind", "\"pid\"", "unknown variant `pid`"),
    ] {
        let msg = message(&with(field, value));
        assert!(msg.contains(needle), "{field}: {msg}");
    }
    let yaw = with("allocation", "\"clip\"\nyaw_weight = 3.0");
    assert!(message(&yaw).contains("controller.yaw_weight = 3: needs allocation = \"qp\""));
    let unknown = SHIPPED.replace("[safety]", "[safety]\nmax_tilt = 3");
    let msg = message(&unknown);
    assert!(msg.contains("unknown field `max_tilt`"), "{msg}");
}

#[test]
fn bbr_config_check_validates_a_file_without_running() {
    let dir = std::env::temp_dir().join(format!("bbr-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.toml");
    std::fs::write(&good, SHIPPED).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["config", "check"])
        .arg(&good)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("good.toml: ok"));
    // A gains file designed for other parameters is refused by name.
    let gains = dir.join("gains.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["gains", "--out"])
        .arg(&gains)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let with_gains = SHIPPED.replace("[controller]", "[controller]\ngains_file = \"gains.toml\"");
    let ok = dir.join("with-gains.toml");
    std::fs::write(&ok, &with_gains).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["config", "check"])
        .arg(&ok)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let heavier = dir.join("heavier.toml");
    std::fs::write(
        &heavier,
        with_gains.replace("m_b1_kg = 6.2", "m_b1_kg = 7.0"),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["config", "check"])
        .arg(&heavier)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gains.toml: the gains were designed for other parameters"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
