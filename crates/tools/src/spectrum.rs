//! Power spectra of recorded signals (the chapter 5 analysis of the torques).

/// One-sided power spectrum of `x` sampled at `fs_hz`, with a Hann window:
/// `(frequency_hz, power)` for the bins 0..n/2. A plain DFT (the records are
/// short): O(n²).
pub fn power_spectrum(x: &[f64], fs_hz: f64) -> Vec<(f64, f64)> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n)
        .map(|i| {
            let h = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
            h * (x[i] - mean)
        })
        .collect();
    let norm: f64 = (0..n)
        .map(|i| {
            (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos()).powi(2)
        })
        .sum();
    (0..=n / 2)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            let step = -2.0 * std::f64::consts::PI * k as f64 / n as f64;
            for (i, v) in w.iter().enumerate() {
                let (s, c) = (step * i as f64).sin_cos();
                re += v * c;
                im += v * s;
            }
            let scale = if k == 0 || 2 * k == n { 1.0 } else { 2.0 };
            (
                k as f64 * fs_hz / n as f64,
                scale * (re * re + im * im) / (norm * fs_hz),
            )
        })
        .collect()
}

/// The power of a spectrum above `f_hz` (the sum of its bins times the bin width).
pub fn band_power_above(spectrum: &[(f64, f64)], f_hz: f64) -> f64 {
    let df = if spectrum.len() > 1 {
        spectrum[1].0 - spectrum[0].0
    } else {
        0.0
    };
    spectrum
        .iter()
        .filter(|(f, _)| *f > f_hz)
        .map(|(_, p)| p * df)
        .sum()
}

/// Writes power spectra (log power against frequency) as an SVG picture.
pub fn write_spectra_svg(
    series: &[(&str, &[(f64, f64)])],
    title: &str,
    path: &std::path::Path,
) -> Result<(), super::plot::PlotError> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| super::plot::PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    super::plot::register_font()?;
    let db = |p: f64| 10.0 * p.max(1e-30).log10();
    let points: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, s)| {
            s.iter()
                .filter(|(f, _)| *f > 0.0)
                .map(|(f, p)| (*f, db(*p)))
                .collect()
        })
        .collect();
    let lo = points
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .max(-120.0);
    let hi = points
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let root = SVGBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..100.0, lo..hi + 3.0)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("torque power [dB re 1 N^2 m^2/Hz]")
        .draw()
        .map_err(|e| err(&e))?;
    let colours = [
        RGBColor(213, 94, 0),
        RGBColor(0, 114, 178),
        RGBColor(0, 158, 115),
    ];
    for (i, ((name, _), pts)) in series.iter().zip(&points).enumerate() {
        let c = colours[i % colours.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE)
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_shows_at_its_frequency_with_its_power() {
        let fs = 200.0;
        let x: Vec<f64> = (0..2000)
            .map(|i| 2.0 * (2.0 * std::f64::consts::PI * 30.0 * i as f64 / fs).sin())
            .collect();
        let s = power_spectrum(&x, fs);
        let peak = s
            .iter()
            .cloned()
            .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        assert!((peak.0 - 30.0).abs() < 0.2, "{peak:?}");
        // A sine of amplitude 2 has power 2; all of it lies above 20 Hz.
        let p = band_power_above(&s, 20.0);
        assert!((p - 2.0).abs() < 0.05, "{p}");
        assert!(band_power_above(&s, 40.0) < 0.01);
    }
}
