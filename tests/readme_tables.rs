//! README's tables that come from runs of `bbr sim` are what a fresh run
//! gives (issue 21): a change that moves a figure fails here until
//! `cargo run --release --example readme_tables` writes the table again.

#[path = "support/readme_tables.rs"]
mod readme_tables;

#[test]
fn readmes_generated_tables_are_what_the_runs_give() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let tables = readme_tables::tables().unwrap();
    assert_eq!(tables.len(), 3);
    for t in &tables {
        let committed = readme_tables::current(&readme, t.name).unwrap();
        assert_eq!(
            committed, t.markdown,
            "README's table {} differs from a fresh run's: \
             cargo run --release --example readme_tables",
            t.name
        );
    }
}

#[test]
fn splice_replaces_only_between_the_markers() {
    let readme = "a\n<!-- table x: made by cargo run --example readme_tables -->\n| old |\n<!-- end table x -->\nb\n";
    let t = readme_tables::Table {
        name: "x",
        markdown: "| new |".into(),
    };
    let out = readme_tables::splice(readme, &[t]).unwrap();
    assert_eq!(
        out,
        "a\n<!-- table x: made by cargo run --example readme_tables -->\n| new |\n<!-- end table x -->\nb\n"
    );
    assert!(readme_tables::current("no markers", "x").is_err());
}

/// Issue 14, must-show 2, as far as it holds today: under the thesis's
/// noise nobody falls in any of the 42 runs, every controller saturates on
/// under 5% of the ticks, and every move settles but the SISO cascade's
/// with the complementary filter (9 cm off: the accelerometer's bias leans
/// it, and its position loop has no integral; the open point,
/// asserted as it stands so that a fix shows here).
#[test]
fn under_the_thesis_noise_nobody_falls_and_every_controller_saturates_under_5_percent() {
    use bbr_robot::control_loop::ControllerKind;
    use bbr_robot::estimator::EstimatorKind;
    use bbr_sim::scenario::ScenarioKind;
    let config = bbr_daemon::config::Config::load_or_embedded(None).unwrap();
    let runs = readme_tables::noise_matrix_runs(&config).unwrap();
    assert_eq!(runs.len(), 42);
    for r in &runs {
        let s = &r.summary;
        let what = format!(
            "{} {} {}",
            r.scenario.name(),
            r.controller.name(),
            r.estimator.name()
        );
        assert!(!s.fell, "{what} fell at {:?} s", s.fell_at_s);
        assert!(
            s.saturated_fraction < 0.05,
            "{what}: {}",
            s.saturated_fraction
        );
        if r.scenario == ScenarioKind::Move {
            let open_point =
                r.controller == ControllerKind::Siso && r.estimator == EstimatorKind::Complementary;
            assert_eq!(
                s.position_settling_time_s.is_some(),
                !open_point,
                "{what}: settling {:?}, {:?} m off",
                s.position_settling_time_s,
                s.position_error_m
            );
        }
    }
}
