//! The pictures of a run, as PNG and SVG, in the style of the thesis's
//! figures:
//!
//! - `tilt`: ψx and ψy \[°\] against time, true (solid) and estimated
//!   (dashed), like Fig. 4.2;
//! - `path`: the ball's path in the x-y plane at equal scale, with the
//!   reference path, the start and the set point, like Fig. 4.8 and 4.33;
//! - `torques`: the three commanded wheel torques \[N m\] against time with
//!   the motors' nominal (±1.74 N m, grey dotted) and maximum (`[motors] max_torque_nm`, ±3.75 N m by default,
//!   red dotted) torques, like Fig. 4.6, 4.7, 4.31 and 4.32.
//!
//! Text is set in DejaVu Sans, embedded in the binary (`assets/`), so PNGs
//! render the same on a machine without any system font; SVGs name the
//! `sans-serif` family and leave the glyphs to the viewer. Points with a
//! non-finite value (a diverged run) are left out.

use std::io::BufWriter;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use bbr_sim::record::TickRecord;

/// An omni-wheel's nominal torque \[N m\] (the grey dotted lines of Fig. 4.6).
pub const NOMINAL_TORQUE_NM: f64 = 1.74;
/// The embedded font (DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`).
static FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family the embedded font is registered as, and the SVGs name.
pub(crate) const FONT: &str = "sans-serif";

/// Size of the time plots \[px\].
const TIME_PLOT_PX: (u32, u32) = (1200, 700);
/// Size of the path plot \[px\].
const PATH_PLOT_PX: (u32, u32) = (900, 900);
/// Margin around a chart \[px\].
const MARGIN_PX: u32 = 20;
/// Height of the x axis's labels \[px\].
const X_LABEL_PX: u32 = 60;
/// Width of the y axis's labels \[px\].
const Y_LABEL_PX: u32 = 90;

/// Line colours (a colour-blind-safe palette).
const BLUE: RGBColor = RGBColor(0, 114, 178);
const VERMILION: RGBColor = RGBColor(213, 94, 0);
const GREEN: RGBColor = RGBColor(0, 158, 115);
const GREY: RGBColor = RGBColor(120, 120, 120);
const LIMIT_RED: RGBColor = RGBColor(220, 0, 0);

/// What can go wrong while drawing; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// There was nothing to plot.
    #[error("no records to plot into {dir}")]
    NoRecords {
        /// The output directory.
        dir: PathBuf,
    },
    /// The output directory could not be created.
    #[error("cannot create the plot directory {dir}: {source}")]
    CreateDir {
        /// The output directory.
        dir: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The embedded font was refused.
    #[error("the embedded font assets/DejaVuSans.ttf is not a valid font")]
    Font,
    /// Plotters failed to draw.
    #[error("cannot draw the plot {path}: {message}")]
    Draw {
        /// The picture's file.
        path: PathBuf,
        /// Plotters' message.
        message: String,
    },
    /// The file could not be written.
    #[error("cannot write the plot {path}: {source}")]
    Write {
        /// The picture's file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("cannot encode the PNG {path}: {source}")]
    Png {
        /// The picture's file.
        path: PathBuf,
        /// The cause.
        source: png::EncodingError,
    },
}

/// Registers the embedded font with plotters, once per process.
pub(crate) fn register_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_TTF).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

/// A white, titled SVG picture of `size_px` at `path` (the font
/// registered), for the design pictures; `empty` refuses a picture with
/// no data.
pub(crate) fn titled_svg<'a>(
    path: &'a Path,
    size_px: (u32, u32),
    title: &str,
    empty: bool,
) -> Result<DrawingArea<SVGBackend<'a>, Shift>, PlotError> {
    if empty {
        return Err(PlotError::NoRecords {
            dir: path.to_path_buf(),
        });
    }
    register_font()?;
    let draw = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let root = SVGBackend::new(path, size_px).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw(&e))?;
    root.titled(title, ("sans-serif", 22)).map_err(|e| draw(&e))
}

/// Writes `tilt`, `path` and `torques`, each as PNG and SVG, into `dir`
/// (created if missing), and returns the files written, PNG before SVG.
/// `setpoint_m` is the ball's set point (x, y) \[m\], marked on the path;
/// `title` heads every picture.
pub fn write_plots(
    records: &[TickRecord],
    setpoint_m: Option<[f64; 2]>,
    max_torque_nm: f64,
    dir: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    if records.is_empty() {
        return Err(PlotError::NoRecords {
            dir: dir.to_path_buf(),
        });
    }
    register_font()?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        dir: dir.to_path_buf(),
        source,
    })?;
    let plot = Plot {
        records,
        setpoint_m,
        max_torque_nm,
        title,
    };
    let mut written = Vec::new();
    for figure in [Figure::Tilt, Figure::Path, Figure::Torques] {
        let png = dir.join(format!("{}.png", figure.stem()));
        write_png(&png, figure, &plot)?;
        written.push(png);
        let svg = dir.join(format!("{}.svg", figure.stem()));
        write_svg(&svg, figure, &plot)?;
        written.push(svg);
    }
    Ok(written)
}

/// The input of every picture.
struct Plot<'a> {
    records: &'a [TickRecord],
    setpoint_m: Option<[f64; 2]>,
    /// The motors' limit (`[motors] max_torque_nm`) \[N m\].
    max_torque_nm: f64,
    title: &'a str,
}

impl Plot<'_> {
    /// The picture's heading: the run's title, then what it shows.
    fn caption(&self, what: &str) -> String {
        if self.title.is_empty() {
            what.to_string()
        } else {
            format!("{}: {what}", self.title)
        }
    }

    /// (time \[s\], `f(record)`) of every record where both are finite.
    fn over_time(&self, f: impl Fn(&TickRecord) -> f64) -> Vec<(f64, f64)> {
        self.records
            .iter()
            .map(|r| (r.t_ns as f64 * 1e-9, f(r)))
            .filter(|(t, y)| t.is_finite() && y.is_finite())
            .collect()
    }

    /// The time axis's range \[s\].
    fn time_range(&self) -> Range<f64> {
        let first = self.records.first().map_or(0, |r| r.t_ns) as f64 * 1e-9;
        let last = self.records.last().map_or(0, |r| r.t_ns) as f64 * 1e-9;
        if last > first {
            first..last
        } else {
            first..first + 1.0
        }
    }
}

/// The three pictures.
#[derive(Debug, Clone, Copy)]
enum Figure {
    Tilt,
    Path,
    Torques,
}

impl Figure {
    fn stem(self) -> &'static str {
        match self {
            Figure::Tilt => "tilt",
            Figure::Path => "path",
            Figure::Torques => "torques",
        }
    }

    fn size_px(self) -> (u32, u32) {
        match self {
            Figure::Tilt | Figure::Torques => TIME_PLOT_PX,
            Figure::Path => PATH_PLOT_PX,
        }
    }

    /// Draws the picture on any backend; plotters' error as text.
    fn draw<DB: DrawingBackend>(
        self,
        root: &DrawingArea<DB, Shift>,
        plot: &Plot,
    ) -> Result<(), String> {
        let result = match self {
            Figure::Tilt => draw_tilt(root, plot),
            Figure::Path => draw_path(root, plot),
            Figure::Torques => draw_torques(root, plot),
        };
        result
            .and_then(|()| root.present())
            .map_err(|e| e.to_string())
    }
}

fn write_png(path: &Path, figure: Figure, plot: &Plot) -> Result<(), PlotError> {
    let (w, h) = figure.size_px();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        figure
            .draw(&root, plot)
            .map_err(|message| PlotError::Draw {
                path: path.to_path_buf(),
                message,
            })?;
    }
    let file = std::fs::File::create(path).map_err(|source| PlotError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let png_err = |source| PlotError::Png {
        path: path.to_path_buf(),
        source,
    };
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(png_err)?;
    writer.write_image_data(&rgb).map_err(png_err)?;
    writer.finish().map_err(png_err)
}

fn write_svg(path: &Path, figure: Figure, plot: &Plot) -> Result<(), PlotError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, figure.size_px()).into_drawing_area();
        figure
            .draw(&root, plot)
            .map_err(|message| PlotError::Draw {
                path: path.to_path_buf(),
                message,
            })?;
    }
    std::fs::write(path, svg).map_err(|source| PlotError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// A range around `values` padded by 8% on each side, at least
/// `min_span` wide, or `fallback` when there is no finite value.
fn padded_range(
    values: impl IntoIterator<Item = f64>,
    min_span: f64,
    fallback: Range<f64>,
) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return fallback;
    }
    let centre = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo) * 1.08).max(0.5 * min_span);
    centre - half..centre + half
}

/// A style of legend sample: a solid or dashed line.
fn legend_line<DB: DrawingBackend>(
    style: ShapeStyle,
    dashed: bool,
) -> impl Fn((i32, i32)) -> DynElement<'static, DB, (i32, i32)> {
    move |(x, y)| {
        if dashed {
            DashedPathElement::new(vec![(x, y), (x + 30, y)], 8, 5, style).into_dyn()
        } else {
            PathElement::new(vec![(x, y), (x + 30, y)], style).into_dyn()
        }
    }
}

/// A chart of f64 against f64.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The mesh's look, with the axes' descriptions.
fn style_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x, y) = (chart.x_range(), chart.y_range());
    let x_label = |v: &f64| tick_label(*v, x.end - x.start);
    let y_label = |v: &f64| tick_label(*v, y.end - y.start);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .draw()
}

/// A tick's label as plotters prints it, but with the rounding error of a
/// tick at zero dropped ("0.0", not "-0.0"); `span` is the axis's range.
fn tick_label(v: f64, span: f64) -> String {
    let v = if v.abs() < 1e-9 * span.abs() { 0.0 } else { v };
    plotters::data::float::FloatPrettyPrinter {
        allow_scientific: false,
        min_decimal: 1,
        max_decimal: 5,
    }
    .print(v)
}

/// The legend's look.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .margin(12)
        .legend_area_size(40)
        .label_font((FONT, 18))
        .background_style(WHITE)
        .border_style(BLACK.mix(0.4))
        .draw()
}

/// A line of a time plot.
struct Line {
    label: String,
    /// (time \[s\], value).
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    dashed: bool,
}

/// ψx and ψy \[°\] against time, true and estimated.
fn draw_tilt<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &Plot,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let mut series = Vec::new();
    for (name, i, colour) in [("ψx", 2, BLUE), ("ψy", 3, VERMILION)] {
        series.push(Line {
            label: format!("{name} true"),
            points: plot.over_time(|r| r.truth[i].to_degrees()),
            colour,
            dashed: false,
        });
        series.push(Line {
            label: format!("{name} estimate"),
            points: plot.over_time(|r| r.estimate[i].to_degrees()),
            colour,
            dashed: true,
        });
    }
    let y_range = padded_range(
        series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
        0.2,
        -1.0..1.0,
    );
    let mut chart = ChartBuilder::on(root)
        .caption(plot.caption("body tilt"), (FONT, 28))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(plot.time_range(), y_range)?;
    style_mesh(&mut chart, "time [s]", "angle [°]")?;
    for line in series {
        let style = line.colour.stroke_width(2);
        let drawn = if line.dashed {
            chart.draw_series(DashedLineSeries::new(line.points, 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(line.points, style))?
        };
        drawn
            .label(line.label)
            .legend(legend_line(style, line.dashed));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The ball's x-y path at equal scale, with the reference path, the start
/// and the set point.
fn draw_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &Plot,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let truth: Vec<(f64, f64)> = plot
        .records
        .iter()
        .map(|r| (r.truth[0], r.truth[1]))
        .filter(finite)
        .collect();
    let reference: Vec<(f64, f64)> = plot
        .records
        .iter()
        .map(|r| (r.reference[0], r.reference[1]))
        .filter(finite)
        .collect();
    let setpoint = plot.setpoint_m.map(|[x, y]| (x, y)).filter(|p| finite(p));
    let all = || truth.iter().chain(&reference).chain(setpoint.iter());
    let x = padded_range(all().map(|p| p.0), 0.1, -0.05..0.05);
    let y = padded_range(all().map(|p| p.1), 0.1, -0.05..0.05);

    // Equal scale: widen the narrower range to the plotting area's aspect.
    let area = root.titled(&plot.caption("ball path"), (FONT, 28))?;
    let (w, h) = area.dim_in_pixel();
    let plot_w = f64::from(w.saturating_sub(2 * MARGIN_PX + Y_LABEL_PX).max(1));
    let plot_h = f64::from(h.saturating_sub(2 * MARGIN_PX + X_LABEL_PX).max(1));
    let m_per_px = ((x.end - x.start) / plot_w).max((y.end - y.start) / plot_h);
    let (cx, cy) = (0.5 * (x.start + x.end), 0.5 * (y.start + y.end));
    let (hx, hy) = (0.5 * m_per_px * plot_w, 0.5 * m_per_px * plot_h);

    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(cx - hx..cx + hx, cy - hy..cy + hy)?;
    style_mesh(&mut chart, "x_S [m]", "y_S [m]")?;

    let ref_style = GREY.stroke_width(2);
    chart
        .draw_series(DashedLineSeries::new(reference, 8, 5, ref_style))?
        .label("reference")
        .legend(legend_line(ref_style, true));
    let ball_style = BLUE.stroke_width(2);
    let start = truth.first().copied();
    chart
        .draw_series(LineSeries::new(truth, ball_style))?
        .label("ball (true)")
        .legend(legend_line(ball_style, false));
    if let Some(p) = start {
        chart
            .draw_series(std::iter::once(Circle::new(p, 6, BLUE.filled())))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 15, y), 6, BLUE.filled()));
    }
    if let Some(p) = setpoint {
        let style = VERMILION.stroke_width(3);
        chart
            .draw_series(std::iter::once(Cross::new(p, 9, style)))?
            .label("set point")
            .legend(move |(x, y)| Cross::new((x + 15, y), 9, style));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The three commanded wheel torques \[N m\] against time, with the nominal
/// and maximum torques.
fn draw_torques<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &Plot,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let wheels: Vec<Vec<(f64, f64)>> = (0..3)
        .map(|i| plot.over_time(|r| r.tau_command_nm[i]))
        .collect();
    let peak = wheels
        .iter()
        .flatten()
        .map(|p| p.1.abs())
        .fold(plot.max_torque_nm, f64::max);
    let time = plot.time_range();
    let mut chart = ChartBuilder::on(root)
        .caption(plot.caption("commanded wheel torques"), (FONT, 28))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(time.clone(), -1.1 * peak..1.1 * peak)?;
    style_mesh(&mut chart, "time [s]", "torque [N m]")?;

    for (label, level, colour) in [
        ("nominal", NOMINAL_TORQUE_NM, GREY),
        ("maximum", plot.max_torque_nm, LIMIT_RED),
    ] {
        let label = format!("{label} ±{level} N m");
        let style = colour.stroke_width(2);
        for sign in [1.0, -1.0] {
            let line = vec![(time.start, sign * level), (time.end, sign * level)];
            let drawn = chart.draw_series(DashedLineSeries::new(line, 3, 5, style))?;
            if sign > 0.0 {
                drawn.label(label.clone()).legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 30, y)], 3, 5, style)
                });
            }
        }
    }
    for (i, (points, colour)) in wheels.into_iter().zip([BLUE, VERMILION, GREEN]).enumerate() {
        let style = colour.stroke_width(2);
        chart
            .draw_series(LineSeries::new(points, style))?
            .label(format!("τ{}", i + 1))
            .legend(legend_line(style, false));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_range_pads_and_falls_back() {
        let r = padded_range([1.0, 3.0], 0.1, 0.0..1.0);
        assert!(r.start < 1.0 && r.end > 3.0);
        let r = padded_range([2.0, 2.0], 0.5, 0.0..1.0);
        assert!((r.end - r.start - 0.5).abs() < 1e-12);
        let r = padded_range([f64::NAN], 0.5, -3.0..3.0);
        assert_eq!(r, -3.0..3.0);
    }

    #[test]
    fn a_tick_at_zero_has_no_sign() {
        assert_eq!(tick_label(-1e-17, 0.5), "0.0");
        assert_eq!(tick_label(0.05, 0.5), "0.05");
        assert_eq!(tick_label(-1.5, 4.0), "-1.5");
    }

    #[test]
    fn the_embedded_font_registers() {
        register_font().unwrap();
    }
}
