//! README's "Timing" table, measured: `bbr run --virtual --duration 60`
//! with the default scheduler and with `--realtime-priority 80 --cpu 1`,
//! and `cyclictest -p 80 -a 1 -i 5000` for the machine alone when it is
//! installed. The figures are this machine's (a VM's stalls decide the
//! tails), so the run is ignored by default and made by hand:
//!
//! `cargo test --release -p bbr-daemon --test loop_timing -- --ignored --nocapture`
//!
//! It prints the table's rows and holds what README says of them: the
//! wake latency's p99 and the tick work's p99 well under 100 µs, and the
//! few missed ticks no more than the 60 s run's 5 (one in 2400).

use serde_json::Value;
use std::process::Command;

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn run(extra: &[&str], duration_s: u32) -> Value {
    let dir = std::env::temp_dir().join(format!("bbr-loop-timing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let summary = dir.join("summary.json");
    let instance = format!("timing{}", std::process::id());
    let out = Command::new(BBR)
        .args(["run", "--virtual", "--duration", &duration_s.to_string()])
        .args(["--ipc-instance", &instance])
        .args(extra)
        .arg("--summary-json")
        .arg(&summary)
        .output()
        .expect("start bbr run");
    assert!(
        out.status.success(),
        "bbr run {extra:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&summary).expect("the summary");
    std::fs::remove_dir_all(&dir).ok();
    serde_json::from_str(&text).expect("the summary's JSON")
}

fn us(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in the summary: {v}"))
}

#[test]
#[ignore = "60 s twice in real time, this machine's figures: run by hand on a release build"]
fn sixty_seconds_of_the_loop_on_the_virtual_robot() {
    for (label, extra) in [
        ("default (normal scheduler)", &[][..]),
        (
            "`--realtime-priority 80 --cpu 1`",
            &["--realtime-priority", "80", "--cpu", "1"][..],
        ),
    ] {
        let s = run(extra, 60);
        println!(
            "| {label} | {:.0} / {:.0} / {:.0} / {:.0} µs | {:.0} / {:.0} µs | {} |",
            us(&s, "wake_latency_p50_us"),
            us(&s, "wake_latency_p99_us"),
            us(&s, "wake_latency_p999_us"),
            us(&s, "wake_latency_max_us"),
            us(&s, "compute_p50_us"),
            us(&s, "compute_p99_us"),
            s["missed_ticks"],
        );
        assert!(us(&s, "wake_latency_p99_us") < 100.0, "{label}: {s}");
        assert!(us(&s, "compute_p99_us") < 100.0, "{label}: {s}");
        assert!(
            s["missed_ticks"].as_u64().unwrap_or(u64::MAX) <= 5,
            "{label}: {s}"
        );
    }
    // The machine alone, when cyclictest (rt-tests) is installed.
    match Command::new("cyclictest")
        .args(["-p", "80", "-a", "1", "-i", "5000", "-D", "60", "-q"])
        .output()
    {
        Ok(out) => println!(
            "cyclictest -p 80 -a 1 -i 5000 -D 60:\n{}",
            String::from_utf8_lossy(&out.stdout)
        ),
        Err(e) => println!("cyclictest not run ({e}): install rt-tests for the machine's own row"),
    }
}
