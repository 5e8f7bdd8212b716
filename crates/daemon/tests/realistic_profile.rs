//! How the three controllers fare on `bbr sim --plant-effects realistic`
//! (issue 15, must-show 6): every effect at once, at the values of
//! `crates/plant/src/effects/` (each with its source or named an
//! assumption there), under the thesis's noise. README's table is what the
//! binary gives today: this test makes each cell from `bbr sim
//! --summary-json` and fails on a README row that differs. (The figures
//! are the simulator's own; no independent reference exists for this
//! robot with these effects.)

use serde_json::Value;
use std::process::Command;

const SCENARIOS: [&str; 4] = ["station", "inverse-step", "move", "push"];
const CONTROLLERS: [&str; 3] = ["lqr", "siso", "mpc"];

/// One run's cell: `balances (3.6 cm off)`, `slip fault at 0.02 s: wheel 3
/// spins up` (the torque is off from it, and the robot falls) or `falls:
/// the tilt limit at 1.46 s`.
fn cell(extra: &[&str], controller: &str, scenario: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["sim", "--plant-effects", "realistic", "--noise", "thesis"])
        .args(["--controller", controller, "--scenario", scenario])
        .args(extra)
        .args(["--summary-json", "-"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let v: Value = serde_json::from_str(&text[text.find('{').unwrap()..]).unwrap();
    let fault = v["faults"].as_array().and_then(|f| f.first()).cloned();
    match (v["fell"].as_bool().unwrap(), fault) {
        (false, None) => {
            let e = v["position_error_m"].as_f64().unwrap_or_else(|| {
                let p = &v["final_position_m"];
                p[0].as_f64().unwrap().hypot(p[1].as_f64().unwrap())
            });
            format!("balances ({:.1} cm off)", e * 100.0)
        }
        (_, Some(f)) => {
            let t = f["t_s"].as_f64().unwrap();
            let d = &f["detail"];
            match d["kind"].as_str().unwrap() {
                "wheel_slip" => match d["wheel"].as_u64() {
                    Some(w) => format!("slip fault at {t:.2} s: wheel {} spins up", w + 1),
                    None => format!("slip fault at {t:.2} s: a wheel slides"),
                },
                "tilt_limit" => format!("falls: the tilt limit at {t:.2} s"),
                other => format!("fault {other} at {t:.2} s"),
            }
        }
        (true, None) => "falls".to_string(),
    }
}

#[test]
fn readme_tells_how_the_controllers_fare_on_the_realistic_plant() {
    let dir = std::env::temp_dir().join(format!("bbr-realistic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The shipped config's motors limited to 1 N m (and the test signal,
    // at most half of it, with them).
    let shipped = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robot.toml"),
    )
    .unwrap();
    let gentle = shipped
        .replacen("max_torque_nm = 3.75", "max_torque_nm = 1.0", 1)
        .replacen(
            "amplitude_nm = [1.2, 1.2, 0.3]",
            "amplitude_nm = [0.5, 0.5, 0.2]",
            1,
        );
    assert_ne!(gentle, shipped);
    let gentle_path = dir.join("one-newton-metre.toml");
    std::fs::write(&gentle_path, gentle).unwrap();
    let gentle_arg = gentle_path.to_str().unwrap();
    let setups: [(&str, Vec<&str>); 3] = [
        ("the config's complementary filter", vec![]),
        ("the Kalman filter", vec!["--estimator", "kalman"]),
        (
            "the Kalman filter, motors limited to 1 N m",
            vec!["--estimator", "kalman", "--config", gentle_arg],
        ),
    ];
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .unwrap();
    let mut table = Vec::new();
    for (name, extra) in &setups {
        for c in CONTROLLERS {
            let cells: Vec<String> = SCENARIOS.iter().map(|s| cell(extra, c, s)).collect();
            table.push(format!(
                "| {} with {name} | {} |",
                c.to_uppercase(),
                cells.join(" | ")
            ));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    let missing: Vec<&String> = table
        .iter()
        .filter(|r| !readme.contains(r.as_str()))
        .collect();
    assert!(missing.is_empty(), "README lacks:\n{}", table.join("\n"));
}
