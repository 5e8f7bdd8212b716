#![allow(dead_code)] // each test binary uses a part of it
//! The shipped configuration with one value changed, for the config tests.

/// The loader's refusal of `text` (named `robot.toml`); panics if it is
/// taken.
pub fn refusal(text: &str) -> String {
    match bbr_daemon::config::Config::from_toml(text, "robot.toml") {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

/// The shipped `config/robot.toml`.
pub const SHIPPED: &str = include_str!("../../../../config/robot.toml");

/// The shipped config with the line of `field` set to `value` (the first
/// line whose key is `field`); panics if it has no such line.
pub fn with(field: &str, value: &str) -> String {
    let mut found = false;
    let text: Vec<String> = SHIPPED
        .lines()
        .map(|l| {
            if !found && l.split('=').next().map(str::trim) == Some(field) {
                found = true;
                format!("{field} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "no field {field} in the shipped config");
    text.join("\n")
}

/// A `[serial]` section with ports that do not exist.
pub const SERIAL: &str = r#"
[serial.imu]
timeout_ms = 50
port = { path = "/no/such/imu", baud = 460800 }

[serial.motors.board]
timeout_ms = 50
counts_per_rev = 56463
port = { path = "/no/such/motors", baud = 460800 }
"#;
