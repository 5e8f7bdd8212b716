//! The table of what the thesis's model leaves out (issue 15, must-show 3):
//! the committed `docs/robustness/effects.md`, and the table README quotes,
//! are what `bbr analyze effects --estimator kalman` writes today. The
//! figures are the simulator's own (no independent reference exists for a
//! slipping, lagging, misaligned robot of these parameters); what the test
//! holds is that the documents say what the binary gives. A change that
//! moves one fails here until the table is made again:
//!
//!     cargo run --release --bin bbr -- analyze effects --estimator kalman > docs/robustness/effects.md
//!
//! and README's table is replaced by its lines.

use std::process::Command;

#[test]
fn the_committed_effects_table_is_the_one_bbr_analyze_effects_writes() {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["analyze", "effects", "--estimator", "kalman"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fresh = String::from_utf8(out.stdout).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let committed = std::fs::read_to_string(root.join("docs/robustness/effects.md")).unwrap();
    // The file is an introduction and the output, whole.
    assert!(
        committed.contains(&fresh),
        "docs/robustness/effects.md is not what the binary writes today:\n{fresh}"
    );
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let rows: Vec<&str> = fresh.lines().filter(|l| l.starts_with('|')).collect();
    assert_eq!(
        rows.len(),
        20,
        "a header, its rule and ten effects; a header, its rule and six station keepings"
    );
    for row in rows {
        assert!(readme.contains(row), "README lacks the row {row}");
    }
}

/// Why the table is made with the Kalman filter: with the config's
/// complementary filter the LQR's inverse step settles in 4.015 s on the
/// ideal plant, 15 ms beyond requirement 4, so its column would read the
/// first value of every row. (The simulator's own figure.)
#[test]
fn with_the_complementary_filter_the_lqr_misses_requirement_4_on_the_ideal_plant() {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "sim",
            "--scenario",
            "inverse-step",
            "--estimator",
            "complementary",
            "--summary-json",
            "-",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let start = text.find('{').unwrap();
    let v: serde_json::Value = serde_json::from_str(&text[start..]).unwrap();
    let settling = v["settling_time_s"].as_f64().unwrap();
    assert!((settling - 4.015).abs() < 1e-9, "{settling}");
}

/// Bad input at the command's edge: an unknown effect is named with the
/// ones there are; the truth estimator (which the sensors' errors cannot
/// reach) and the controller `none` are refused.
#[test]
fn an_unknown_effect_or_a_controller_that_cannot_judge_is_refused() {
    for (args, needle) in [
        (
            &["--effect", "friction"][..],
            "--effect \"friction\": not an effect; one of mu, rolling-resistance",
        ),
        (&["--estimator", "truth"][..], "--estimator truth"),
        (&["--controller", "none"][..], "--controller none"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
            .args(["analyze", "effects"])
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
