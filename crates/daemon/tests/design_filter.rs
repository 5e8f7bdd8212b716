//! `bbr design filter` (issue 21: it had no test): its printed figures and
//! its CSV against the FIR's response computed here from the printed taps,
//! H(f) = Σ h_k e^{−j2πfk/fs}, independently of bbr's `response`; and
//! README's claims on the filter (−3.0 dB at 17 Hz, at most −10.0 dB from
//! 28 to 100 Hz, −12.3 dB over 30-40 Hz, zeros at 37.0 and 77.5 Hz, 10 ms).

use std::process::Command;

fn bbr(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// |H(f)| in dB and its phase in degrees, from the taps at `fs_hz`.
fn response(taps: &[f64], f_hz: f64, fs_hz: f64) -> (f64, f64) {
    let w = 2.0 * std::f64::consts::PI * f_hz / fs_hz;
    let (re, im) = taps
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(re, im), (k, h)| {
            (re + h * (w * k as f64).cos(), im - h * (w * k as f64).sin())
        });
    (20.0 * re.hypot(im).log10(), im.atan2(re).to_degrees())
}

#[test]
fn the_printed_figures_and_the_csv_are_the_filters_response() {
    let text = bbr(&["design", "filter"]);
    let taps_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("taps:"))
        .unwrap();
    let inner = taps_line.split('[').nth(1).unwrap().trim_end_matches(']');
    let taps: Vec<f64> = inner
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    assert_eq!(taps.len(), 5, "{taps:?}");
    // Symmetric (linear phase: a delay of 2 samples, 10 ms) with unit DC gain.
    for k in 0..5 {
        assert!((taps[k] - taps[4 - k]).abs() < 1e-15, "{taps:?}");
    }
    assert!((taps.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(
        text.contains("group delay: 2.0 samples = 10.0 ms"),
        "{text}"
    );
    assert!(text.contains("at 17 Hz -3.00 dB"), "{text}");
    assert!(
        text.contains("stop band (28-100 Hz): at most -10.00 dB"),
        "{text}"
    );

    let csv = bbr(&["design", "filter", "--csv", "-"]);
    let rows: Vec<[f64; 3]> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert_eq!(rows.len(), 1000);
    assert_eq!(rows[0][0], 0.1);
    assert_eq!(rows[999][0], 100.0);
    for [f, db, phase] in &rows {
        let (want_db, _) = response(&taps, *f, 200.0);
        // The CSV clamps at -120 dB and prints 6 decimals.
        assert!(
            (db - want_db.max(-120.0)).abs() < 2e-6,
            "{f} Hz: {db} vs {want_db}"
        );
        // Linear phase, unwrapped: -2 samples of delay, plus 180 deg past
        // each zero of the magnitude.
        if [37.0, 77.5].iter().any(|z: &f64| (f - z).abs() < 0.15) {
            continue; // at a zero the phase is not defined
        }
        let zeros_below = [37.0, 77.5].iter().filter(|z| f > z).count() as f64;
        let want_phase = -360.0 * f * 2.0 / 200.0 + 180.0 * zeros_below;
        assert!(
            (phase - want_phase).abs() < 0.5,
            "{f} Hz: phase {phase} vs {want_phase}"
        );
    }
    let at = |f: f64| rows.iter().find(|r| (r[0] - f).abs() < 1e-9).unwrap()[1];
    assert!((at(17.0) + 3.0).abs() < 0.005, "{}", at(17.0));
    let max_in = |lo: f64, hi: f64| {
        rows.iter()
            .filter(|r| r[0] >= lo && r[0] <= hi)
            .map(|r| r[1])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    assert!(
        max_in(28.0, 100.0) <= -10.0 + 0.005,
        "{}",
        max_in(28.0, 100.0)
    );
    assert!(
        (max_in(30.0, 40.0) + 12.3).abs() < 0.05,
        "{}",
        max_in(30.0, 40.0)
    );
    // The zeros (README: 37.0 and 77.5 Hz): the deepest points of the grid
    // around them, each below -40 dB.
    for zero_hz in [37.0, 77.5] {
        let (f, db) = rows
            .iter()
            .filter(|r| (r[0] - zero_hz).abs() < 3.0)
            .map(|r| (r[0], r[1]))
            .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        assert!(
            (f - zero_hz).abs() < 0.06 && db < -40.0,
            "{zero_hz} Hz: {f} Hz {db} dB"
        );
    }
}
