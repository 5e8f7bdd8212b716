//! The Bode plot of a loop gain as an SVG picture and as CSV numbers.

use crate::plot::{PlotError, register_font};
use bbr_core::TransferFunction;
use bbr_core::lti::freq::{FrequencyGrid, bode};
use plotters::prelude::*;
use std::path::Path;

/// One row of the Bode table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodeRow {
    /// Frequency \[Hz\].
    pub frequency_hz: f64,
    /// |L| \[dB\].
    pub magnitude_db: f64,
    /// arg L, unwrapped \[deg\].
    pub phase_deg: f64,
}

/// The loop's frequency response on a grid that covers its poles and zeros.
pub fn bode_rows(l: &TransferFunction) -> Vec<BodeRow> {
    let grid = FrequencyGrid::covering(l);
    bode(l, &grid)
        .into_iter()
        .map(|p| BodeRow {
            frequency_hz: p.omega_rad_s / (2.0 * std::f64::consts::PI),
            magnitude_db: p.magnitude_db,
            phase_deg: p.phase_deg,
        })
        .filter(|r| r.magnitude_db.is_finite() && r.phase_deg.is_finite())
        .collect()
}

/// The rows as CSV (`frequency_hz,magnitude_db,phase_deg`).
pub fn to_csv(rows: &[BodeRow]) -> String {
    let mut s = String::from("frequency_hz,magnitude_db,phase_deg\n");
    for r in rows {
        s += &format!(
            "{:.6e},{:.6},{:.6}\n",
            r.frequency_hz, r.magnitude_db, r.phase_deg
        );
    }
    s
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes the magnitude and phase plots into one SVG file.
pub fn write_svg(rows: &[BodeRow], title: &str, path: &Path) -> Result<(), PlotError> {
    if rows.is_empty() {
        return Err(PlotError::NoRecords {
            dir: path.to_path_buf(),
        });
    }
    register_font()?;
    let root = SVGBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| draw_err(path, e))?;
    let (top, bottom) = root.split_vertically(390);
    let f_lo = rows[0].frequency_hz;
    let f_hi = rows[rows.len() - 1].frequency_hz;
    let range = |f: fn(&BodeRow) -> f64| {
        let lo = rows.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = rows.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.05).max(1.0);
        (lo - pad)..(hi + pad)
    };
    let mut mag = ChartBuilder::on(&top)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), range(|r| r.magnitude_db))
        .map_err(|e| draw_err(path, e))?;
    mag.configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("|L| [dB]")
        .draw()
        .map_err(|e| draw_err(path, e))?;
    mag.draw_series(LineSeries::new(
        rows.iter().map(|r| (r.frequency_hz, r.magnitude_db)),
        BLUE.stroke_width(2),
    ))
    .map_err(|e| draw_err(path, e))?;
    mag.draw_series(LineSeries::new([(f_lo, 0.0), (f_hi, 0.0)], BLACK.mix(0.5)))
        .map_err(|e| draw_err(path, e))?;
    let mut phase = ChartBuilder::on(&bottom)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), range(|r| r.phase_deg))
        .map_err(|e| draw_err(path, e))?;
    phase
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("arg L [deg]")
        .draw()
        .map_err(|e| draw_err(path, e))?;
    phase
        .draw_series(LineSeries::new(
            rows.iter().map(|r| (r.frequency_hz, r.phase_deg)),
            RED.stroke_width(2),
        ))
        .map_err(|e| draw_err(path, e))?;
    for line in [-180.0, 180.0] {
        phase
            .draw_series(LineSeries::new(
                [(f_lo, line), (f_hi, line)],
                BLACK.mix(0.5),
            ))
            .map_err(|e| draw_err(path, e))?;
    }
    root.present().map_err(|e| draw_err(path, e))?;
    Ok(())
}
