//! The pictures of `bbr sim`: written from synthetic ticks, PNGs decoded and
//! looked into, SVGs searched for their labels.

use std::path::{Path, PathBuf};

use bbr_sim::record::TickRecord;
use bbr_tools::plot::{PlotError, write_plots};

/// `n` ticks at 200 Hz of a made-up step to (0.5, 0.3) m: the ball
/// approaches the set point while the body tilts and settles.
fn records(n: u64) -> Vec<TickRecord> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.005;
            let settle = 1.0 - (-1.5 * t).exp() * (1.0 + 1.5 * t);
            let wobble = (-1.2 * t).exp() * (4.0 * t).sin();
            let mut truth = [0.0; 10];
            truth[0] = 0.5 * settle;
            truth[1] = 0.3 * settle + 0.02 * wobble;
            truth[2] = (-2.0f64).to_radians() * wobble;
            truth[3] = 3.0f64.to_radians() * wobble;
            let mut estimate = truth;
            estimate[2] += 0.2f64.to_radians() * (9.0 * t).sin();
            estimate[3] += 0.2f64.to_radians() * (7.0 * t).cos();
            let mut reference = [0.0; 10];
            reference[0] = 0.5 * (t / 2.0).min(1.0);
            reference[1] = 0.3 * (t / 2.0).min(1.0);
            TickRecord {
                t_ns: k * 5_000_000,
                tick: k,
                truth,
                estimate,
                reference,
                tau_command_nm: [
                    3.0 * wobble,
                    -2.0 * wobble + 0.2,
                    1.2 * (-t).exp() * (6.0 * t).cos(),
                ],
                tilt_rad: (truth[2].cos() * truth[3].cos()).acos(),
                ..TickRecord::default()
            }
        })
        .collect()
}

fn out_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("plot")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A decoded 8-bit RGB picture.
struct Picture {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Picture {
    fn read(path: &Path) -> Picture {
        let bytes = std::fs::read(path).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{}: no PNG signature",
            path.display()
        );
        assert!(
            bytes.len() > 10_000,
            "{}: {} bytes",
            path.display(),
            bytes.len()
        );
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        rgb.truncate(info.buffer_size());
        Picture {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        }
    }

    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// The number of pixels in the rectangle for which `f` holds.
    fn count(
        &self,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
        f: impl Fn([u8; 3]) -> bool,
    ) -> usize {
        ys.flat_map(|y| xs.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| f(self.pixel(x, y)))
            .count()
    }
}

fn dark(p: [u8; 3]) -> bool {
    p.iter().all(|&c| c < 110)
}

fn not_white(p: [u8; 3]) -> bool {
    p.iter().any(|&c| c < 245)
}

/// Near one of the series' colours.
fn near(colour: [u8; 3]) -> impl Fn([u8; 3]) -> bool {
    move |p| p.iter().zip(colour).all(|(&a, b)| a.abs_diff(b) < 30)
}

#[test]
fn the_three_pictures_are_written_as_png_and_svg() {
    let recs = records(1200);
    let dir = out_dir("step");
    let files = write_plots(&recs, Some([0.5, 0.3]), 3.75, &dir, "step to (0.5, 0.3) m").unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "tilt.png",
            "tilt.svg",
            "path.png",
            "path.svg",
            "torques.png",
            "torques.svg"
        ]
    );
    for f in &files {
        assert_eq!(f.parent(), Some(dir.as_path()));
        assert!(f.is_file(), "{}", f.display());
    }

    let blue = near([0, 114, 178]);
    let vermilion = near([213, 94, 0]);
    let green = near([0, 158, 115]);
    let limit_red = near([220, 0, 0]);
    for stem in ["tilt", "path", "torques"] {
        let pic = Picture::read(&dir.join(format!("{stem}.png")));
        let (w, h) = (pic.width, pic.height);
        let all = pic.count(0..w, 0..h, not_white);
        assert!(all > w * h / 100, "{stem}.png: {all} non-white pixels");
        assert!(all < w * h / 2, "{stem}.png: {all} non-white pixels");
        // Text drawn with the embedded font: the caption at the top, the
        // y axis's description at the left edge, the x axis's at the bottom.
        assert!(pic.count(0..w, 0..45, dark) > 200, "{stem}.png: no caption");
        assert!(
            pic.count(0..40, h / 4..3 * h / 4, dark) > 50,
            "{stem}.png: no y label"
        );
        assert!(
            pic.count(w / 4..3 * w / 4, h - 45..h, dark) > 50,
            "{stem}.png: no x label"
        );
        // The series, in their colours.
        assert!(
            pic.count(0..w, 0..h, &blue) > 300,
            "{stem}.png: no blue series"
        );
        match stem {
            "tilt" => assert!(pic.count(0..w, 0..h, &vermilion) > 300, "no ψy"),
            "path" => assert!(pic.count(0..w, 0..h, &vermilion) > 20, "no set point"),
            _ => {
                assert!(pic.count(0..w, 0..h, &green) > 300, "no τ3");
                assert!(
                    pic.count(0..w, 0..h, &limit_red) > 200,
                    "no ±3.75 N m lines"
                );
            }
        }
    }
    let tilt = Picture::read(&dir.join("tilt.png"));
    assert_eq!((tilt.width, tilt.height), (1200, 700));
    let path = Picture::read(&dir.join("path.png"));
    assert_eq!((path.width, path.height), (900, 900));

    let svg = |stem: &str| std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
    let tilt = svg("tilt");
    for text in [
        "<svg",
        "step to (0.5, 0.3) m: body tilt",
        "time [s]",
        "angle [°]",
        "ψx true",
        "ψx estimate",
        "ψy true",
        "ψy estimate",
    ] {
        assert!(tilt.contains(text), "tilt.svg lacks {text:?}");
    }
    let path = svg("path");
    for text in [
        "x_S [m]",
        "y_S [m]",
        "reference",
        "ball (true)",
        "set point",
        "start",
    ] {
        assert!(path.contains(text), "path.svg lacks {text:?}");
    }
    let torques = svg("torques");
    for text in [
        "time [s]",
        "torque [N m]",
        "τ1",
        "τ2",
        "τ3",
        "nominal ±1.74 N m",
        "maximum ±3.75 N m",
    ] {
        assert!(torques.contains(text), "torques.svg lacks {text:?}");
    }
}

#[test]
fn the_same_records_give_the_same_pictures() {
    let recs = records(400);
    let (a, b) = (out_dir("same_a"), out_dir("same_b"));
    let fa = write_plots(&recs, None, 3.75, &a, "").unwrap();
    let fb = write_plots(&recs, None, 3.75, &b, "").unwrap();
    for (x, y) in fa.iter().zip(&fb) {
        assert!(
            std::fs::read(x).unwrap() == std::fs::read(y).unwrap(),
            "{} differs",
            x.display()
        );
    }
    // Without a set point, the path has no marker for it.
    let path = std::fs::read_to_string(a.join("path.svg")).unwrap();
    assert!(!path.contains("set point"));
}

#[test]
fn a_diverged_run_still_plots() {
    let mut recs = records(400);
    for r in &mut recs[300..] {
        r.truth = [f64::NAN; 10];
        r.estimate[2] = f64::INFINITY;
        r.tau_command_nm = [f64::NAN; 3];
    }
    let dir = out_dir("diverged");
    let files = write_plots(&recs, Some([f64::NAN, 0.0]), 3.75, &dir, "diverged").unwrap();
    assert_eq!(files.len(), 6);
    Picture::read(&dir.join("tilt.png"));
}

#[test]
fn a_single_record_plots() {
    let recs = records(1);
    let dir = out_dir("single");
    assert_eq!(
        write_plots(&recs, Some([0.0, 0.0]), 3.75, &dir, "one")
            .unwrap()
            .len(),
        6
    );
}

#[test]
fn no_records_is_an_error_naming_the_directory() {
    let dir = out_dir("empty");
    let err = write_plots(&[], None, 3.75, &dir, "").unwrap_err();
    assert!(matches!(err, PlotError::NoRecords { .. }), "{err:?}");
    assert!(err.to_string().contains("empty"), "{err}");
}

#[test]
fn an_unwritable_directory_is_an_error_naming_it() {
    let file = out_dir("blocker");
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(&file, "a file, not a directory").unwrap();
    let err = write_plots(&records(10), None, 3.75, &file.join("sub"), "").unwrap_err();
    assert!(matches!(err, PlotError::CreateDir { .. }), "{err:?}");
    assert!(err.to_string().contains("blocker"), "{err}");
}

/// The y axis's tick labels of an SVG (right-aligned numbers): (y px, value).
fn y_ticks(svg: &str) -> Vec<(f64, f64)> {
    svg.split("<text ")
        .skip(1)
        .filter(|t| t.contains("text-anchor=\"end\""))
        .filter_map(|t| {
            let y: f64 = t.split("y=\"").nth(1)?.split('"').next()?.parse().ok()?;
            let body = t.split('>').nth(1)?.split('<').next()?.trim();
            Some((y, body.parse().ok()?))
        })
        .collect()
}

/// The y px of the horizontal dashes of `colour` that run across the chart
/// (at least 20 dashes at one height: the legend's sample has a few).
fn dashed_levels_px(svg: &str, colour: &str) -> Vec<f64> {
    let mut count = std::collections::BTreeMap::<i64, usize>::new();
    for p in svg.split("<polyline ").skip(1) {
        if !p.contains(&format!("stroke=\"{colour}\"")) {
            continue;
        }
        let Some(points) = p
            .split("points=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
        else {
            continue;
        };
        let ys: Vec<i64> = points
            .split_whitespace()
            .filter_map(|xy| xy.split(',').nth(1)?.parse().ok())
            .collect();
        if ys.len() >= 2 && ys.iter().all(|&y| y == ys[0]) {
            *count.entry(ys[0]).or_default() += 1;
        }
    }
    count
        .into_iter()
        .filter(|&(_, n)| n >= 20)
        .map(|(y, _)| y as f64)
        .collect()
}

/// Issue 21: the pictures' data, not only that they are drawn: the torque
/// plot's limit lines sit at the configured `[motors] max_torque_nm` and at
/// the nominal 1.74 N m, read back through the y axis's own labels; the
/// axis covers the limits and the torques.
#[test]
fn the_limit_lines_are_drawn_at_the_configured_torques() {
    let recs = records(1200);
    for max_torque_nm in [2.5, 3.75, 6.0] {
        let dir = out_dir(&format!("limits_{max_torque_nm}"));
        write_plots(&recs, None, max_torque_nm, &dir, "limits").unwrap();
        let svg = std::fs::read_to_string(dir.join("torques.svg")).unwrap();
        let ticks = y_ticks(&svg);
        assert!(ticks.len() >= 4, "{ticks:?}");
        // The axis's map from pixels to N m, from its first and last labels;
        // every label between lies on it.
        let (a, b) = (ticks[0], ticks[ticks.len() - 1]);
        let nm_at = |y_px: f64| a.1 + (y_px - a.0) * (b.1 - a.1) / (b.0 - a.0);
        let px_per_nm = ((b.0 - a.0) / (b.1 - a.1)).abs();
        for (y, v) in &ticks {
            assert!(
                (nm_at(*y) - v).abs() < 1.0 / px_per_nm,
                "label {v} at {y} px"
            );
        }
        let tolerance_nm = 1.5 / px_per_nm;
        for (colour, level) in [("#DC0000", max_torque_nm), ("#787878", 1.74)] {
            let levels: Vec<f64> = dashed_levels_px(&svg, colour)
                .into_iter()
                .map(nm_at)
                .collect();
            assert_eq!(levels.len(), 2, "{colour}: {levels:?}");
            assert!(
                levels.iter().any(|l| (l - level).abs() < tolerance_nm)
                    && levels.iter().any(|l| (l + level).abs() < tolerance_nm),
                "{colour} at {levels:?}, configured ±{level} N m"
            );
        }
        // The axis spans the limit (and the largest torque, 3 N m here)
        // with its 10% of room.
        let span = 1.1 * max_torque_nm.max(3.0);
        let top = ticks.iter().map(|t| t.1).fold(f64::NEG_INFINITY, f64::max);
        assert!(
            top <= span + 1e-9 && top > 0.5 * span,
            "top label {top}, span {span}"
        );
    }
}
