//! The committed `docs/robustness/report.md` is what `bbr analyze thesis`
//! writes today (issue 21: it had gone stale: three rows of the nonlinear
//! model's saturation runs no longer matched). Any change that moves a
//! figure of chapter 6 (a sweep's range, the model, a controller) fails
//! this test until the report is made again:
//!
//!     cargo run --release --bin bbr -- analyze thesis --out /tmp/robustness
//!     cp /tmp/robustness/report.md docs/robustness/report.md

use std::process::Command;

#[test]
fn the_committed_robustness_report_is_the_one_bbr_analyze_thesis_writes() {
    let dir = std::env::temp_dir().join(format!("bbr-report-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["analyze", "thesis", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fresh = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let committed_path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/robustness/report.md");
    let committed = std::fs::read_to_string(&committed_path).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    if fresh != committed {
        let (line, (want, got)) = fresh
            .lines()
            .zip(committed.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(i, p)| (i + 1, p))
            .unwrap_or((
                fresh.lines().count().min(committed.lines().count()) + 1,
                ("", ""),
            ));
        panic!(
            "docs/robustness/report.md is stale from line {line}:\n  committed: {got}\n  bbr today: {want}\n\
             make it again (see this file's header)"
        );
    }
}
