//! The pictures of `bbr analyze`, like the thesis's Fig. 6.1-6.16: margin
//! curves over a swept parameter, stability and phase-margin maps of a grid,
//! and the inverse step's tilt and torques. Each is written as SVG or PNG
//! (by the file's extension); PNGs through an RGB buffer encoded by `png`,
//! as `crate::plot` does, with the embedded font.

use super::AnalyzeError;
use super::sweep::{Row, Sweep};
use super::worst_case::TracePoint;
use crate::plot::{PlotError, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::BufWriter;
use std::ops::Range;
use std::path::{Path, PathBuf};

const FONT: &str = "sans-serif";
const BLUE: RGBColor = RGBColor(0, 114, 178);
const VERMILION: RGBColor = RGBColor(213, 94, 0);
const GREEN: RGBColor = RGBColor(0, 158, 115);
const PURPLE: RGBColor = RGBColor(204, 121, 167);
const LIMIT_RED: RGBColor = RGBColor(220, 0, 0);
const SKY: RGBColor = RGBColor(86, 180, 233);
const BLACK_LINE: RGBColor = RGBColor(0, 0, 0);
const PALETTE: [RGBColor; 6] = [BLUE, VERMILION, GREEN, PURPLE, SKY, BLACK_LINE];
/// Stable, with a body.
const STABLE: RGBColor = RGBColor(110, 110, 110);
/// Stable, but I_B,x ≤ 0 (no body).
const STABLE_NO_BODY: RGBColor = RGBColor(185, 185, 185);
/// Not a robot (the mass matrix is not positive definite).
const INFEASIBLE: RGBColor = RGBColor(245, 215, 215);

/// A picture that can be drawn on any backend.
pub trait Picture {
    /// Its size \[px\].
    fn size_px(&self) -> (u32, u32);
    /// Draws it; plotters' error as text.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

fn err(path: &Path, message: impl std::fmt::Display) -> AnalyzeError {
    AnalyzeError::Plot(PlotError::Draw {
        path: path.to_path_buf(),
        message: message.to_string(),
    })
}

/// Writes `picture` to `path`, SVG or PNG by its extension.
pub fn write_picture(path: &Path, picture: &impl Picture) -> Result<(), AnalyzeError> {
    register_font()?;
    let (w, h) = picture.size_px();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
                picture.draw(&root).map_err(|m| err(path, m))?;
            }
            std::fs::write(path, svg).map_err(|source| AnalyzeError::Write {
                path: path.to_path_buf(),
                source,
            })
        }
        Some("png") => {
            let mut rgb = vec![255u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                picture.draw(&root).map_err(|m| err(path, m))?;
            }
            let file = std::fs::File::create(path).map_err(|source| AnalyzeError::Write {
                path: path.to_path_buf(),
                source,
            })?;
            let png_err = |source| {
                AnalyzeError::Plot(PlotError::Png {
                    path: path.to_path_buf(),
                    source,
                })
            };
            let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().map_err(png_err)?;
            writer.write_image_data(&rgb).map_err(png_err)?;
            writer.finish().map_err(png_err)
        }
        _ => Err(err(path, "the picture's file must end in .png or .svg")),
    }
}

/// Writes `stem`.png and `stem`.svg; returns both paths.
pub fn write_both(stem: &Path, picture: &impl Picture) -> Result<Vec<PathBuf>, AnalyzeError> {
    let mut out = Vec::new();
    for ext in ["png", "svg"] {
        let p = stem.with_extension(ext);
        write_picture(&p, picture)?;
        out.push(p);
    }
    Ok(out)
}

fn span(values: impl IntoIterator<Item = f64>, min_span: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return 0.0..1.0;
    }
    let c = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo) * 1.08).max(0.5 * min_span);
    c - half..c + half
}

/// Curves y(x), e.g. the phase margin over a swept parameter (Fig. 6.1,
/// 6.5, 6.7, 6.9, 6.13, 6.15). Points with a non-finite y are gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    /// The heading.
    pub title: String,
    /// The x axis's label.
    pub x_label: String,
    /// The y axis's label.
    pub y_label: String,
    /// (legend, points).
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Dotted horizontal lines (e.g. the 30° requirement).
    pub marks: Vec<f64>,
}

impl Curves {
    /// The phase margins of a line sweep: the balancing loop and the alternative.
    pub fn phase_margins(sweep: &Sweep, x_label: &str, x_scale: f64, title: &str) -> Self {
        let key = sweep.spec.axis.parameter.key();
        let pts = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
            sweep
                .rows
                .iter()
                .map(|r| {
                    let y = if r.stable() { f(r) } else { f64::NAN };
                    (r.value(key).unwrap_or(f64::NAN) * x_scale, y)
                })
                .collect()
        };
        let (main, alt) = match sweep.controller {
            super::Controller::Lqr => (
                "loop at the pitch input (whole state feedback)",
                "pitch PD loop (Sec. 4.3.4)",
            ),
            super::Controller::Siso => (
                "pitch loop P K (Sec. 4.4.2)",
                "loop at the pitch input, position loop closed",
            ),
        };
        Self {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: "phase margin [deg]".into(),
            series: vec![
                (main.into(), pts(&|r| r.phase_margin_deg())),
                (
                    alt.into(),
                    pts(&|r| {
                        r.result
                            .as_ref()
                            .map_or(f64::NAN, |p| p.alternative.phase_margin_deg)
                    }),
                ),
            ],
            marks: vec![30.0],
        }
    }
}

impl Curves {
    /// The phase margins of a line sweep over its axis as the axis's label
    /// says: the values with their unit, or the factors of the nominal value
    /// with `--relative`.
    pub fn of_sweep(sweep: &Sweep, title: &str) -> Self {
        let axis = &sweep.spec.axis;
        let x_scale = axis.relative_to.map_or(1.0, |nominal| 1.0 / nominal);
        Self::phase_margins(sweep, &axis.label(), x_scale, title)
    }

    /// The range of the x values drawn (those with a finite y), if any.
    pub fn x_extent(&self) -> Option<Range<f64>> {
        let xs = || {
            self.series
                .iter()
                .flat_map(|(_, p)| p.iter())
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(x, _)| *x)
        };
        Some(xs().reduce(f64::min)?..xs().reduce(f64::max)?)
    }
}

/// Draws, in place of a plot that cannot be drawn, its title and why.
fn draw_notice<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    why: &str,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (w, h) = root.dim_in_pixel();
    let centred = |size: u32| {
        TextStyle::from((FONT, size).into_font()).color(&BLACK).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ),
        )
    };
    let (cx, cy) = ((w / 2) as i32, (h / 2) as i32);
    root.draw(&Text::new(title.to_string(), (cx, cy - 60), centred(22)))
        .map_err(e)?;
    // Long reasons on lines of at most ~90 characters.
    let mut lines: Vec<String> = vec![String::new()];
    for word in format!("Nothing to plot: {why}").split_whitespace() {
        let last = lines.len() - 1;
        if !lines[last].is_empty() && lines[last].len() + word.len() > 90 {
            lines.push(String::new());
        }
        let last = lines.len() - 1;
        if !lines[last].is_empty() {
            lines[last].push(' ');
        }
        lines[last].push_str(word);
    }
    for (i, line) in lines.into_iter().enumerate() {
        root.draw(&Text::new(line, (cx, cy + 28 * i as i32), centred(18)))
            .map_err(e)?;
    }
    root.present().map_err(e)
}

impl Picture for Curves {
    fn size_px(&self) -> (u32, u32) {
        (1000, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        if self.x_extent().is_none() {
            return draw_notice(
                root,
                &self.title,
                "no point of the sweep has a finite value to draw (no stable closed loop, no phase margin)",
            );
        }
        root.fill(&WHITE).map_err(e)?;
        let xs = span(
            self.series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)),
            1e-9,
        );
        let x_range = match (
            self.series
                .iter()
                .flat_map(|(_, p)| p.iter().map(|q| q.0))
                .filter(|v| v.is_finite())
                .reduce(f64::min),
            self.series
                .iter()
                .flat_map(|(_, p)| p.iter().map(|q| q.0))
                .filter(|v| v.is_finite())
                .reduce(f64::max),
        ) {
            (Some(a), Some(b)) if b > a => a..b,
            _ => xs,
        };
        let ys = span(
            self.series
                .iter()
                .flat_map(|(_, p)| p.iter().map(|q| q.1))
                .chain(self.marks.iter().copied()),
            10.0,
        );
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.clone(), ys)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for m in &self.marks {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x_range.start, *m), (x_range.end, *m)],
                    6,
                    4,
                    LIMIT_RED.stroke_width(1),
                ))
                .map_err(e)?;
        }
        for (i, (name, pts)) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            // Split at gaps.
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for &(x, y) in pts {
                if x.is_finite() && y.is_finite() {
                    if let Some(s) = segments.last_mut() {
                        s.push((x, y));
                    }
                } else if segments.last().is_some_and(|s| !s.is_empty()) {
                    segments.push(Vec::new());
                }
            }
            let mut first = true;
            for s in segments.into_iter().filter(|s| !s.is_empty()) {
                let series = chart
                    .draw_series(LineSeries::new(s, color.stroke_width(2)))
                    .map_err(e)?;
                if first {
                    series.label(name.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                    first = false;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)
    }
}

/// A grid sweep drawn as cells: the stability map (Fig. 6.2, 6.10) beside
/// the balancing loop's phase margin (Fig. 6.3, 6.11).
#[derive(Debug, Clone, PartialEq)]
pub struct GridMap<'a> {
    /// The heading.
    pub title: String,
    /// The sweep (two axes).
    pub sweep: &'a Sweep,
}

/// A colour for a phase margin of 0° (dark) to 90° (bright).
fn pm_color(pm: f64) -> RGBColor {
    let t = (pm / 90.0).clamp(0.0, 1.0);
    // From dark blue through teal to yellow.
    let stops = [
        (0.0, (48, 18, 59)),
        (0.33, (40, 120, 160)),
        (0.66, (60, 190, 110)),
        (1.0, (250, 230, 40)),
    ];
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            let f = (t - t0) / (t1 - t0);
            let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
            return RGBColor(mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2));
        }
    }
    RGBColor(250, 230, 40)
}

impl GridMap<'_> {
    /// The cells' centres as drawn: each axis's values, or with `--relative`
    /// their factors of the nominal value.
    pub fn cells(&self) -> (Vec<f64>, Vec<f64>) {
        let plotted = |a: &super::Axis| a.values.iter().map(|&v| a.plotted(v)).collect();
        let xs = plotted(&self.sweep.spec.axis);
        let ys = self
            .sweep
            .spec
            .axis2
            .as_ref()
            .map_or_else(|| vec![0.0], plotted);
        (xs, ys)
    }

    /// The axes' labels, with units.
    pub fn labels(&self) -> (String, String) {
        (
            self.sweep.spec.axis.label(),
            self.sweep
                .spec
                .axis2
                .as_ref()
                .map_or_else(String::new, super::Axis::label),
        )
    }

    fn edges(v: &[f64]) -> Vec<(f64, f64)> {
        let n = v.len();
        (0..n)
            .map(|i| {
                let lo = if i == 0 {
                    v[0] - if n > 1 { 0.5 * (v[1] - v[0]) } else { 0.5 }
                } else {
                    0.5 * (v[i - 1] + v[i])
                };
                let hi = if i + 1 == n {
                    v[n - 1]
                        + if n > 1 {
                            0.5 * (v[n - 1] - v[n - 2])
                        } else {
                            0.5
                        }
                } else {
                    0.5 * (v[i] + v[i + 1])
                };
                (lo, hi)
            })
            .collect()
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        caption: &str,
        color: &dyn Fn(&Row) -> RGBColor,
        legend: &[(&str, RGBColor)],
    ) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let (xs, ys) = self.cells();
        let (ex, ey) = (Self::edges(&xs), Self::edges(&ys));
        let (Some(x0), Some(x1), Some(y0), Some(y1)) =
            (ex.first(), ex.last(), ey.first(), ey.last())
        else {
            return Ok(());
        };
        let (x_label, y_label) = self.labels();
        let mut chart = ChartBuilder::on(area)
            .caption(caption, (FONT, 19))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(65)
            .build_cartesian_2d(x0.0..x1.1, y0.0..y1.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label.as_str())
            .y_desc(y_label.as_str())
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(e)?;
        let ny = ys.len();
        for (k, r) in self.sweep.rows.iter().enumerate() {
            let (i, j) = (k / ny, k % ny);
            let (Some(cx), Some(cy)) = (ex.get(i), ey.get(j)) else {
                continue;
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(cx.0, cy.0), (cx.1, cy.1)],
                    color(r).filled(),
                )))
                .map_err(e)?;
        }
        for (name, c) in legend {
            let c = *c;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0.0, y0.0), (x0.0, y0.0)],
                    c.filled(),
                )))
                .map_err(e)?
                .label(*name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

impl Picture for GridMap<'_> {
    fn size_px(&self) -> (u32, u32) {
        (1500, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let root = root.titled(&self.title, (FONT, 22)).map_err(e)?;
        let (left, right) = root.split_horizontally(750);
        let stability = |r: &Row| {
            if !r.feasible() {
                INFEASIBLE
            } else if r.stable() && r.physical {
                STABLE
            } else if r.stable() {
                STABLE_NO_BODY
            } else {
                WHITE
            }
        };
        self.panel(
            &left,
            "closed loop stable (grey)",
            &stability,
            &[
                ("stable", STABLE),
                ("stable, I_B,x <= 0 (no body)", STABLE_NO_BODY),
                ("unstable", WHITE),
                ("mass matrix not positive definite", INFEASIBLE),
            ],
        )?;
        let pm = |r: &Row| {
            if r.stable() {
                pm_color(r.phase_margin_deg())
            } else if r.feasible() {
                WHITE
            } else {
                INFEASIBLE
            }
        };
        self.panel(
            &right,
            "phase margin of the balancing loop",
            &pm,
            &[
                ("0 deg", pm_color(0.0)),
                ("30 deg", pm_color(30.0)),
                ("60 deg", pm_color(60.0)),
                ("90 deg", pm_color(90.0)),
            ],
        )?;
        root.present().map_err(e)
    }
}

/// The inverse step: tilt above, wheel torques below (Fig. 6.4, 6.6, 6.8,
/// 6.12, 6.14, 6.16).
#[derive(Debug, Clone, PartialEq)]
pub struct StepPicture<'a> {
    /// The heading.
    pub title: String,
    /// The run (one sample per control period).
    pub trace: &'a [TracePoint],
    /// Each wheel's torque limit \[N m\].
    pub max_torque_nm: f64,
    /// The tilt \[deg\] at which the model broke down, if it did
    /// ([`super::StepOutcome::breakdown_tilt_deg`]).
    pub breakdown_tilt_deg: Option<f64>,
}

impl StepPicture<'_> {
    /// Why the run cannot be drawn (fewer than two samples with a finite
    /// pitch: no line), if it cannot.
    pub fn why_empty(&self) -> Option<String> {
        let finite = self
            .trace
            .iter()
            .filter(|p| p.t_s.is_finite() && p.pitch_deg.is_finite())
            .count();
        if finite >= 2 {
            return None;
        }
        let t_s = self.trace.last().map_or(0.0, |p| p.t_s);
        Some(match self.breakdown_tilt_deg {
            Some(tilt) => format!(
                "the model broke down at t = {t_s:.3} s, at a tilt of {tilt:.2} deg: its mass matrix \
                 ceased to be positive definite, so these parameters describe no body and there is no run to show"
            ),
            None => format!(
                "the run has {finite} sample(s) with a finite pitch, fewer than the two a line needs"
            ),
        })
    }
}

impl Picture for StepPicture<'_> {
    fn size_px(&self) -> (u32, u32) {
        (1100, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        if let Some(why) = self.why_empty() {
            return draw_notice(root, &self.title, &why);
        }
        root.fill(&WHITE).map_err(e)?;
        let root = root.titled(&self.title, (FONT, 21)).map_err(e)?;
        let (top, bottom) = root.split_vertically(370);
        let t_end = self.trace.last().map_or(1.0, |p| p.t_s).max(0.01);
        let finite = |v: f64| v.is_finite();
        let mut chart = ChartBuilder::on(&top)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(65)
            .build_cartesian_2d(
                0.0..t_end,
                span(self.trace.iter().map(|p| p.pitch_deg), 5.0),
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .y_desc("pitch [deg]")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                self.trace
                    .iter()
                    .filter(|p| finite(p.pitch_deg))
                    .map(|p| (p.t_s, p.pitch_deg)),
                BLUE.stroke_width(2),
            ))
            .map_err(e)?;
        let lim = self.max_torque_nm;
        let mut chart = ChartBuilder::on(&bottom)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(0.0..t_end, -1.6 * lim..1.6 * lim)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("wheel torque [N m]")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for v in [lim, -lim] {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, v), (t_end, v)],
                    6,
                    4,
                    LIMIT_RED.stroke_width(1),
                ))
                .map_err(e)?;
        }
        for (w, &color) in PALETTE.iter().enumerate().take(3) {
            chart
                .draw_series(LineSeries::new(
                    self.trace
                        .iter()
                        .filter(|p| finite(p.applied_nm[w]))
                        .map(|p| (p.t_s, p.applied_nm[w])),
                    color.stroke_width(2),
                ))
                .map_err(e)?
                .label(format!("wheel {} (applied)", w + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)
    }
}
