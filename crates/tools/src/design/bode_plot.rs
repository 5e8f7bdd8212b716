//! The Bode plot of a loop gain as an SVG picture and as CSV numbers.

use super::implemented::{DiscreteLoop, DiscreteMargins};
use crate::plot::{PlotError, titled_svg};
use bbr_core::TransferFunction;
use bbr_core::lti::freq::{FrequencyGrid, GainMargin, Margins, bode};
use plotters::prelude::*;
use std::f64::consts::PI;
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

/// The loop's frequency response on a grid that starts below its poles and
/// zeros and ends at `f_max_hz`, both ends included: a sampled loop's
/// response means nothing beyond its Nyquist frequency (the loop rate / 2),
/// so that is where the plot ends.
pub fn bode_rows(l: &TransferFunction, f_max_hz: f64) -> Vec<BodeRow> {
    let covering = FrequencyGrid::covering(l);
    let omega_max_rad_s = 2.0 * PI * f_max_hz;
    let grid = FrequencyGrid {
        omega_min_rad_s: covering
            .omega_min_rad_s
            .min(omega_max_rad_s * MIN_DECADES_SHOWN),
        omega_max_rad_s,
        ..covering
    };
    bode(l, &grid)
        .into_iter()
        .map(|p| BodeRow {
            frequency_hz: p.omega_rad_s / (2.0 * PI),
            magnitude_db: p.magnitude_db,
            phase_deg: p.phase_deg,
        })
        .filter(|r| r.magnitude_db.is_finite() && r.phase_deg.is_finite())
        .collect()
}

/// The lowest frequency shown is at most this fraction of the highest
/// (three decades).
const MIN_DECADES_SHOWN: f64 = 1e-3;

/// An implemented (discrete) loop's response from four decades below its
/// Nyquist frequency to 0.1% below it (at Nyquist itself a Tustin block's
/// zeros at z = −1 send |L| to 0), the phase unwrapped from the lowest
/// frequency up.
pub fn discrete_bode_rows(l: &DiscreteLoop) -> Vec<BodeRow> {
    const POINTS: usize = 800;
    let top = l.nyquist_hz() * 0.999;
    let (lo, hi) = ((top * 1e-4).ln(), top.ln());
    let mut rows: Vec<BodeRow> = Vec::with_capacity(POINTS);
    let mut last_deg: Option<f64> = None;
    for i in 0..POINTS {
        let f = (lo + (hi - lo) * i as f64 / (POINTS - 1) as f64).exp();
        let v = l.response(f);
        let mut deg = v.arg().to_degrees();
        if let Some(prev) = last_deg {
            deg += 360.0 * ((prev - deg) / 360.0).round();
        }
        last_deg = Some(deg);
        let row = BodeRow {
            frequency_hz: f,
            magnitude_db: 20.0 * v.norm().log10(),
            phase_deg: deg,
        };
        if row.magnitude_db.is_finite() && row.phase_deg.is_finite() {
            rows.push(row);
        }
    }
    rows
}

/// What a loop's Bode plot marks: the gain crossover with its phase margin,
/// and the phase crossovers with the gain margins.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodeMarkers {
    /// The gain crossover of the smallest phase margin \[Hz\].
    pub crossover_hz: Option<f64>,
    /// The phase margin there \[deg\].
    pub phase_margin_deg: f64,
    /// The upward gain margin: (phase crossover \[Hz\], margin \[dB\]).
    pub upward_gain_margin: Option<(f64, f64)>,
    /// The downward gain margin: (phase crossover \[Hz\], margin \[dB\]).
    pub downward_gain_margin: Option<(f64, f64)>,
}

impl BodeMarkers {
    /// The markers of a loop's margins (finite ones only).
    pub fn of(m: &Margins) -> Self {
        let at = |g: Option<GainMargin>| {
            g.and_then(|g| g.omega_rad_s.map(|w| (w / (2.0 * PI), g.db)))
                .filter(|(f, db)| f.is_finite() && db.is_finite())
        };
        Self {
            crossover_hz: m.crossover_hz().filter(|f| f.is_finite()),
            phase_margin_deg: m.phase_margin_deg,
            upward_gain_margin: at(m.upward_gain_margin),
            downward_gain_margin: at(m.downward_gain_margin),
        }
    }

    /// The markers of an implemented loop's margins (finite ones only).
    pub fn of_discrete(m: &DiscreteMargins) -> Self {
        let at = |f: Option<f64>, db: Option<f64>| {
            f.zip(db).filter(|(f, db)| f.is_finite() && db.is_finite())
        };
        Self {
            crossover_hz: m.crossover_hz.filter(|f| f.is_finite()),
            phase_margin_deg: m.phase_margin_deg,
            upward_gain_margin: at(m.gain_increase_hz, m.gain_increase_db()),
            downward_gain_margin: at(m.gain_decrease_hz, m.gain_decrease_db()),
        }
    }

    /// The crossover's label, as it appears in the picture.
    pub fn crossover_label(&self) -> Option<String> {
        self.crossover_hz.map(|f| {
            format!(
                "crossover {f:.3} Hz, phase margin {:.1}°",
                self.phase_margin_deg
            )
        })
    }

    /// The gain margins' labels with their frequencies \[Hz\], as they
    /// appear in the picture.
    pub fn gain_margin_labels(&self) -> Vec<(f64, String)> {
        let mut labels = Vec::new();
        if let Some((f, db)) = self.upward_gain_margin {
            labels.push((f, format!("gain margin +{db:.1} dB at {f:.3} Hz")));
        }
        if let Some((f, db)) = self.downward_gain_margin {
            labels.push((f, format!("gain margin -{db:.1} dB at {f:.3} Hz")));
        }
        labels
    }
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

/// The colour of the margin markers.
const MARKER: RGBColor = RGBColor(0, 130, 0);

fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes the magnitude and phase plots into one SVG file, the frequency
/// axis from the first row's frequency to the last's, with the `markers`
/// (those inside that range) as dashed vertical lines and their labels.
pub fn write_svg(
    rows: &[BodeRow],
    title: &str,
    markers: Option<&BodeMarkers>,
    path: &Path,
) -> Result<(), PlotError> {
    let root = titled_svg(path, (1000, 800), title, rows.is_empty())?;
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
    let markers = markers.copied().unwrap_or_default();
    let inside = |f: &f64| (f_lo..=f_hi).contains(f);
    let mag_y = mag.y_range();
    let phase_y = range(|r| r.phase_deg);
    let crossover = markers.crossover_hz.filter(inside);
    let gain_margins: Vec<(f64, String)> = markers
        .gain_margin_labels()
        .into_iter()
        .filter(|(f, _)| inside(f))
        .collect();
    for f in crossover.iter().chain(gain_margins.iter().map(|(f, _)| f)) {
        mag.draw_series(DashedLineSeries::new(
            [(*f, mag_y.start), (*f, mag_y.end)],
            6,
            4,
            MARKER.stroke_width(1),
        ))
        .map_err(|e| draw_err(path, e))?;
    }
    if let (Some(f), Some(label)) = (crossover, markers.crossover_label()) {
        mag.draw_series(std::iter::once(Text::new(
            label,
            (f, mag_y.end - 0.06 * (mag_y.end - mag_y.start)),
            ("sans-serif", 16).into_font().color(&MARKER),
        )))
        .map_err(|e| draw_err(path, e))?;
    }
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
    for f in crossover.iter().chain(gain_margins.iter().map(|(f, _)| f)) {
        phase
            .draw_series(DashedLineSeries::new(
                [(*f, phase_y.start), (*f, phase_y.end)],
                6,
                4,
                MARKER.stroke_width(1),
            ))
            .map_err(|e| draw_err(path, e))?;
    }
    for (i, (f, label)) in gain_margins.iter().enumerate() {
        let y = phase_y.end - (0.06 + 0.08 * i as f64) * (phase_y.end - phase_y.start);
        phase
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (*f, y),
                ("sans-serif", 16).into_font().color(&MARKER),
            )))
            .map_err(|e| draw_err(path, e))?;
    }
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
