//! |S| and |T| of a loop with the bounds of requirements 2 and 3 (the
//! thesis's Fig. 4.3-4.5, 4.13-4.14, 4.16-4.18): S = 1/(1 + L) at most
//! −14 dB up to 2 Hz, T = L/(1 + L) at most −14 dB above 100 Hz, as SVG
//! and CSV numbers, for the continuous loop or the loop as implemented.

use super::implemented::DiscreteLoop;
use crate::plot::{PlotError, titled_svg};
use bbr_core::TransferFunction;
use bbr_core::siso::design::Requirements;
use nalgebra::Complex;
use plotters::prelude::*;
use std::path::Path;

/// One row: |S| and |T| at a frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensitivityRow {
    /// Frequency \[Hz\].
    pub frequency_hz: f64,
    /// |S| \[dB\].
    pub s_db: f64,
    /// |T| \[dB\].
    pub t_db: f64,
}

const POINTS: usize = 800;

/// The grid: log-spaced from `f_lo_hz` to `f_hi_hz`, with the
/// requirements' band edges (2 Hz, 100 Hz) on it when inside, so that a
/// band's maximum read from the rows is the one at its edge.
fn rows_of(f_lo_hz: f64, f_hi_hz: f64, l: impl Fn(f64) -> Complex<f64>) -> Vec<SensitivityRow> {
    let (lo, hi) = (f_lo_hz.ln(), f_hi_hz.ln());
    let req = Requirements::attitude();
    let mut grid: Vec<f64> = (0..POINTS)
        .map(|i| (lo + (hi - lo) * i as f64 / (POINTS - 1) as f64).exp())
        .chain(
            [req.disturbance_band_hz, req.noise_band_hz]
                .into_iter()
                .filter(|f| (f_lo_hz..=f_hi_hz).contains(f)),
        )
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.into_iter()
        .map(|f| {
            let v = l(f);
            let one_plus = Complex::new(1.0, 0.0) + v;
            SensitivityRow {
                frequency_hz: f,
                s_db: -20.0 * one_plus.norm().log10(),
                t_db: 20.0 * (v.norm() / one_plus.norm()).log10(),
            }
        })
        .filter(|r| r.s_db.is_finite() && r.t_db.is_finite())
        .collect()
}

/// The continuous loop's |S| and |T| from 1 mHz to `f_max_hz`.
pub fn continuous_rows(l: &TransferFunction, f_max_hz: f64) -> Vec<SensitivityRow> {
    rows_of(1e-3, f_max_hz, |f| l.eval_hz(f))
}

/// The implemented loop's |S| and |T| from 1 mHz to 0.1% below Nyquist.
pub fn discrete_rows(l: &DiscreteLoop) -> Vec<SensitivityRow> {
    rows_of(1e-3, 0.999 * l.nyquist_hz(), |f| l.response(f))
}

/// The largest |S| at or below `f_hz` \[dB\] (`None` without rows there).
pub fn max_s_db_up_to(rows: &[SensitivityRow], f_hz: f64) -> Option<f64> {
    rows.iter()
        .filter(|r| r.frequency_hz <= f_hz)
        .map(|r| r.s_db)
        .reduce(f64::max)
}

/// The rows as CSV (`frequency_hz,s_db,t_db`).
pub fn to_csv(rows: &[SensitivityRow]) -> String {
    let mut s = String::from("frequency_hz,s_db,t_db\n");
    for r in rows {
        s += &format!("{:.6e},{:.6},{:.6}\n", r.frequency_hz, r.s_db, r.t_db);
    }
    s
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The bound lines of requirements 2 and 3 as drawn: `(from Hz, to Hz,
/// dB)`, each cut to the plotted range (requirement 3's is absent when the
/// plot ends below its band, as a loop at 200 Hz does).
pub fn bound_lines(req: &Requirements, f_lo_hz: f64, f_hi_hz: f64) -> Vec<(f64, f64, f64)> {
    let mut v = vec![(
        f_lo_hz,
        req.disturbance_band_hz.min(f_hi_hz),
        req.max_sensitivity_db,
    )];
    if req.noise_band_hz < f_hi_hz {
        v.push((req.noise_band_hz, f_hi_hz, req.max_complementary_db));
    }
    v
}

/// Writes |S| (blue) and |T| (red) with the requirement bounds (dashed).
pub fn write_svg(
    rows: &[SensitivityRow],
    req: &Requirements,
    title: &str,
    path: &Path,
) -> Result<(), PlotError> {
    let root = titled_svg(path, (1000, 560), title, rows.is_empty())?;
    let f_lo = rows[0].frequency_hz;
    let f_hi = rows[rows.len() - 1].frequency_hz;
    let lo = rows
        .iter()
        .map(|r| r.s_db.min(r.t_db))
        .fold(f64::INFINITY, f64::min)
        .max(-80.0);
    let hi = rows
        .iter()
        .map(|r| r.s_db.max(r.t_db))
        .fold(f64::NEG_INFINITY, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), (lo - 3.0)..(hi + 3.0))
        .map_err(|e| draw_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("|S|, |T| [dB]")
        .draw()
        .map_err(|e| draw_err(path, e))?;
    for (pick, colour, label) in [
        (
            (|r: &SensitivityRow| r.s_db) as fn(&SensitivityRow) -> f64,
            BLUE,
            "|S|",
        ),
        (|r: &SensitivityRow| r.t_db, RED, "|T|"),
    ] {
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.frequency_hz, pick(r).max(lo - 3.0))),
                colour.stroke_width(2),
            ))
            .map_err(|e| draw_err(path, e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    }
    for (a, b, db) in bound_lines(req, f_lo, f_hi) {
        chart
            .draw_series(DashedLineSeries::new(
                [(a, db), (b, db)],
                6,
                4,
                BLACK.stroke_width(2),
            ))
            .map_err(|e| draw_err(path, e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| draw_err(path, e))?;
    root.present().map_err(|e| draw_err(path, e))?;
    Ok(())
}
