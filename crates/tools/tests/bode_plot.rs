//! The Bode plot of a loop: its frequency axis ends at the given Nyquist
//! frequency, and its margins are marked where the margins are.

use bbr_core::TransferFunction;
use bbr_core::lti::freq::{FrequencyGrid, margins};
use bbr_tools::design::bode_plot::{BodeMarkers, bode_rows, write_svg};

/// L(s) = 10 / ((s + 1)(s + 2)(s + 3)): a gain crossover near 0.25 Hz, a
/// phase crossover at sqrt(11) rad/s (0.528 Hz) with a gain margin of
/// 20 log10(6) = 15.56 dB; poles up to 3 rad/s, so that the grid that
/// covers them would run to 3000 rad/s (477 Hz).
fn loop_gain() -> TransferFunction {
    TransferFunction::from_coeffs(&[10.0], &[1.0, 6.0, 11.0, 6.0]).unwrap()
}

#[test]
fn the_rows_end_at_the_nyquist_frequency() {
    let rows = bode_rows(&loop_gain(), 100.0);
    let last = rows.last().unwrap().frequency_hz;
    assert!((last - 100.0).abs() < 1e-9, "last row at {last} Hz");
    assert!(rows.iter().all(|r| r.frequency_hz <= 100.0 + 1e-9));
    // And it still starts three decades below the slowest pole.
    assert!(rows[0].frequency_hz < 1e-3 / (2.0 * std::f64::consts::PI) * 1.01);
}

#[test]
fn the_crossover_and_the_gain_margin_are_marked_in_the_picture() {
    let l = loop_gain();
    let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
    let markers = BodeMarkers::of(&m);
    let crossover_hz = markers.crossover_hz.unwrap();
    assert_eq!(Some(crossover_hz), m.crossover_hz());
    let (pc_hz, gm_db) = markers.upward_gain_margin.unwrap();
    assert!((pc_hz - 11f64.sqrt() / (2.0 * std::f64::consts::PI)).abs() < 1e-3);
    assert!((gm_db - 20.0 * 6f64.log10()).abs() < 0.01, "{gm_db}");

    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bode_markers.svg");
    write_svg(&bode_rows(&l, 100.0), "test loop", Some(&markers), &path).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    let label = markers.crossover_label().unwrap();
    assert!(label.contains(&format!("{crossover_hz:.3} Hz")), "{label}");
    assert!(svg.contains(&label), "no label {label:?} in the SVG");
    for (_, label) in markers.gain_margin_labels() {
        assert!(svg.contains(&label), "no label {label:?} in the SVG");
    }
    // Without markers there is no label.
    write_svg(&bode_rows(&l, 100.0), "test loop", None, &path).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(!svg.contains("crossover"));
}
