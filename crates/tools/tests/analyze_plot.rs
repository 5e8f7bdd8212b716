//! The pictures of `bbr analyze`: sweep axes carry their units, a
//! `--relative` sweep is drawn over the factors of the nominal value, and a
//! run that cannot be drawn is a picture that says why.

use bbr_core::siso::design::SisoSpec;
use bbr_plant::{Kinematics, RobotConfig, RobotParams};
use bbr_robot::lqr_design::LqrConfig;
use bbr_tools::analyze::plot::{Curves, GridMap, Picture, StepPicture, write_picture};
use bbr_tools::analyze::worst_case::TracePoint;
use bbr_tools::analyze::{
    Axis, BodyRule, Controller, Nominal, Parameter, Sweep, SweepSpec, run_sweep,
};

fn base() -> RobotParams {
    RobotParams::from_config(&RobotConfig::thesis()).unwrap()
}

fn sweep(axes: &[(&str, f64, f64, bool)]) -> Sweep {
    let base = base();
    let nominal = Nominal::design(
        &base.model,
        Kinematics::Thesis,
        &LqrConfig::default(),
        &SisoSpec::thesis(),
    )
    .unwrap();
    let axis = |(name, from, to, relative): (&str, f64, f64, bool)| {
        Axis::new(
            Parameter::parse(name).unwrap(),
            from,
            to,
            4,
            relative,
            &base,
        )
        .unwrap()
    };
    let spec = SweepSpec {
        axis: axis(axes[0]),
        axis2: axes.get(1).copied().map(axis),
        rules: BodyRule::Thesis.into(),
    };
    run_sweep(&base, &nominal, Controller::Lqr, &spec, None, false).unwrap()
}

fn svg_of(name: &str, picture: &impl Picture) -> String {
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}.svg"));
    write_picture(&path, picture).unwrap();
    std::fs::read_to_string(&path).unwrap()
}

#[test]
fn a_line_sweep_is_drawn_over_its_values_with_their_unit() {
    let s = sweep(&[("i_s", 0.01, 0.04, false)]);
    let curves = Curves::of_sweep(&s, "absolute");
    assert_eq!(curves.x_label, "i_s [kg m^2]");
    let x = curves.x_extent().unwrap();
    assert!(
        (x.start - 0.01).abs() < 1e-12 && (x.end - 0.04).abs() < 1e-12,
        "{x:?}"
    );
    assert!(svg_of("sweep_absolute", &curves).contains("i_s [kg m^2]"));
}

#[test]
fn a_relative_sweep_is_drawn_over_the_factors_of_the_nominal_value() {
    let s = sweep(&[("i_s", 0.5, 2.0, true)]);
    let nominal = Parameter::parse("i_s").unwrap().nominal(&base());
    // The sweep itself holds the absolute values ...
    assert!((s.spec.axis.values[3] - 2.0 * nominal).abs() < 1e-12);
    // ... the picture the factors.
    let curves = Curves::of_sweep(&s, "relative");
    let x = curves.x_extent().unwrap();
    assert!(
        (x.start - 0.5).abs() < 1e-9 && (x.end - 2.0).abs() < 1e-9,
        "{x:?}"
    );
    assert!(
        curves.x_label.starts_with("i_s / nominal"),
        "{}",
        curves.x_label
    );
    assert!(curves.x_label.contains("kg m^2"), "{}", curves.x_label);
}

#[test]
fn a_grid_is_drawn_over_its_axes_with_units_and_relative_factors() {
    let s = sweep(&[("m_b1", 0.0, 30.0, false), ("i_b_z", 0.5, 2.0, true)]);
    let map = GridMap {
        title: "grid".into(),
        sweep: &s,
    };
    let (xs, ys) = map.cells();
    assert_eq!(xs, vec![0.0, 10.0, 20.0, 30.0]);
    assert!(
        (ys[0] - 0.5).abs() < 1e-9 && (ys[3] - 2.0).abs() < 1e-9,
        "{ys:?}"
    );
    let (x_label, y_label) = map.labels();
    assert_eq!(x_label, "m_b1 [kg]");
    assert!(
        y_label.starts_with("i_b_z / nominal") && y_label.contains("kg m^2"),
        "{y_label}"
    );
    let svg = svg_of("grid_units", &map);
    assert!(svg.contains("m_b1 [kg]") && svg.contains("i_b_z / nominal"));
}

#[test]
fn a_run_that_broke_down_at_once_is_a_picture_that_says_why() {
    let trace = [TracePoint {
        t_s: 0.0,
        pitch_deg: 10.0,
        tilt_deg: 10.0,
        demanded_nm: [0.0; 3],
        applied_nm: [0.0; 3],
    }];
    let picture = StepPicture {
        title: "LQR, thesis: inverse step, nonlinear plant".into(),
        trace: &trace,
        max_torque_nm: 3.75,
        breakdown_tilt_deg: Some(10.0),
    };
    let why = picture.why_empty().expect("cannot be drawn");
    assert!(
        why.contains("broke down") && why.contains("10.00 deg"),
        "{why}"
    );
    let svg = svg_of("step_breakdown", &picture);
    assert!(
        svg.contains("Nothing to plot"),
        "no word of why in the picture"
    );
    assert!(svg.contains("broke down"));
    // A run with samples is drawn, without a notice.
    let run: Vec<TracePoint> = (0..50)
        .map(|i| TracePoint {
            t_s: i as f64 * 0.01,
            pitch_deg: 10.0 * (-(i as f64) * 0.1).exp(),
            ..trace[0]
        })
        .collect();
    let drawn = StepPicture {
        trace: &run,
        breakdown_tilt_deg: None,
        ..picture
    };
    assert_eq!(drawn.why_empty(), None);
    assert!(!svg_of("step_drawn", &drawn).contains("Nothing to plot"));
}

#[test]
fn a_sweep_without_a_stable_point_is_a_picture_that_says_why() {
    let curves = Curves {
        title: "nothing stable".into(),
        x_label: "alpha [deg]".into(),
        y_label: "phase margin [deg]".into(),
        series: vec![("loop".into(), vec![(1.0, f64::NAN), (2.0, f64::NAN)])],
        marks: vec![30.0],
    };
    assert!(curves.x_extent().is_none());
    assert!(svg_of("curves_empty", &curves).contains("Nothing to plot"));
}
