//! `bbr identify`'s speed on a 60 s log (issue 16: under 10 s on this
//! 2-core machine): the log of `bbr sim --scenario station --noise thesis
//! --excite 60 --plant-config config/examples/mismatched-robot.toml`, read
//! and identified with the
//! default parameters, as `bbr identify LOG` does.

use bbr_identify::{FitSettings, identify};
use bbr_log::LogFile;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::PathBuf;
use std::process::Command;

/// The excited log, written once by the `bbr` binary.
fn excited_log() -> Option<PathBuf> {
    let dir = std::env::temp_dir().join(format!("bbr-identify-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok()?;
    let plant = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/examples/mismatched-robot.toml");
    let log = dir.join("excited.mcap");
    let status = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "sim",
            "--scenario",
            "station",
            "--noise",
            "thesis",
            "--duration",
            "62",
        ])
        .args(["--excite", "60", "--plant-config"])
        .arg(&plant)
        .arg("--log")
        .arg(&log)
        .output()
        .ok()?;
    status.status.success().then_some(log)
}

fn bench(c: &mut Criterion) {
    let Some(log) = excited_log() else {
        eprintln!("cannot write the excited log");
        return;
    };
    let mut group = c.benchmark_group("identify");
    group.sample_size(10);
    group.bench_function("60s_log_default_params", |b| {
        b.iter(|| {
            let Ok(file) = LogFile::open(&log) else {
                return;
            };
            black_box(identify(&[file], None, &FitSettings::default()).is_ok());
        })
    });
    group.finish();
    if let Some(dir) = log.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
