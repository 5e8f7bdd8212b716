//! The requirement check (issue: control design, must-show 4 and 5).

use bbr_core::siso::design::SisoSpec;
use bbr_daemon::config::Config;
use bbr_plant::{BallBot, Kinematics};
use bbr_robot::lqr_design::LqrConfig;
use bbr_tools::design::check::{Report, check_lqr, check_siso};
use std::process::Command;

fn model(kin: Kinematics) -> BallBot {
    let c = Config::load_or_embedded(None).unwrap();
    BallBot::new(c.robot_params().unwrap().model, kin)
}

fn value(r: &Report, req: u8, subject: &str, quantity: &str) -> f64 {
    r.find(req, subject, quantity)
        .unwrap_or_else(|| panic!("no row {req} {subject} {quantity}"))
        .value
        .unwrap_or(f64::INFINITY)
}

/// The thesis's figures with its kinematics: the SISO loops' phase margins
/// (62°, 62°, 44°), the LQR's inverse step (about 3.5 s, Fig. 4.2), the SISO
/// cascade's (just above 2 s, Fig. 4.30), and the disturbance torques
/// (Fig. 4.6-4.7: far below the nominal and the maximum torque with the LQR;
/// Fig. 4.31-4.32: near 2.6 N m at 5° and saturating at 15° with SISO).
#[test]
fn thesis_kinematics_figures() {
    let m = model(Kinematics::Thesis);
    let (lqr, _) = check_lqr(&m, &LqrConfig::default(), 3.75).unwrap();
    let (siso, _) = check_siso(&m, &SisoSpec::thesis(), 3.75).unwrap();
    assert!((value(&siso, 1, "SISO pitch", "phase margin") - 62.0).abs() < 1.0);
    assert!((value(&siso, 1, "SISO yaw", "phase margin") - 62.0).abs() < 1.0);
    assert!((value(&siso, 1, "SISO position", "phase margin") - 44.0).abs() < 1.0);
    // The position loop's gain margin is finite (about 8 dB), not infinite.
    let gm = value(&siso, 1, "SISO position", "gain margin (gain increase)");
    assert!((gm - 8.1).abs() < 0.2, "{gm}");
    let t_lqr = value(&lqr, 4, "inverse step", "settling");
    assert!((3.0..4.0).contains(&t_lqr), "{t_lqr}");
    let t_siso = value(&siso, 4, "inverse step", "settling");
    assert!((2.0..3.0).contains(&t_siso), "{t_siso}");
    // docs/thesis-errata.md, E27: the linear cascade's 2.7 s.
    assert!((t_siso - 2.7).abs() < 0.05, "{t_siso}");
    let lqr5 = value(&lqr, 5, "roll disturbance 5", "peak");
    let lqr15 = value(&lqr, 5, "roll disturbance 15", "peak");
    assert!(lqr5 < 1.74 && lqr15 < 3.75, "{lqr5} {lqr15}");
    let siso5 = value(&siso, 5, "roll disturbance 5", "peak");
    let siso15 = value(&siso, 5, "roll disturbance 15", "peak");
    assert!((2.0..3.75).contains(&siso5), "{siso5}");
    assert!(siso15 > 3.75, "{siso15}");
    // README's figures of `bbr design check --kinematics thesis`, to the
    // digits it prints them with (pinned from bbr; the thesis's are the
    // ranges above).
    let printed = [t_lqr, t_siso, lqr5, lqr15, siso5, siso15].map(|v| format!("{v:.2}"));
    assert_eq!(printed, ["3.61", "2.72", "0.60", "1.80", "3.29", "9.87"]);
    // Requirement 2 of the LQR: the thesis's per-coordinate PD loop passes
    // it, the loop broken at the plant input (the whole state feedback) does not.
    let s_pd = value(&lqr, 2, "LQR, pitch PD", "max |S|");
    assert!(s_pd <= -14.0, "{s_pd}");
    // docs/thesis-errata.md, E16: -18.9 dB (pinned from bbr).
    assert!((s_pd - -18.9).abs() < 0.05, "{s_pd}");
    let s_input = value(&lqr, 2, "LQR, loop at the pitch input", "max |S|");
    assert!((s_input - -11.24).abs() < 0.05, "{s_input}");
    // The LQR's guaranteed margins at the plant input: PM ≥ 60°, GM infinite upward.
    let pm = value(&lqr, 1, "LQR, loop at the pitch input", "phase margin");
    assert!(pm >= 60.0, "{pm}");
    // docs/thesis-errata.md, E13: 84.6° (pinned from bbr; the thesis gives
    // only the bound).
    assert!((pm - 84.6).abs() < 0.05, "{pm}");
    assert!(
        value(
            &lqr,
            1,
            "LQR, loop at the pitch input",
            "gain margin (gain increase)"
        )
        .is_infinite()
    );
}

/// On the default (physical) model: the same weights give a stable design,
/// and the thesis's SISO controllers still stabilize it.
#[test]
fn physical_model_figures() {
    let m = model(Kinematics::Physical);
    let (lqr, gains) = check_lqr(&m, &LqrConfig::default(), 3.75).unwrap();
    assert!(gains.poles.iter().all(|p| p.re < 0.0));
    assert!(
        lqr.find(1, "LQR, loop at the pitch input", "closed loop")
            .unwrap()
            .pass
    );
    let (siso, _) = check_siso(&m, &SisoSpec::thesis(), 3.75).unwrap();
    for subject in ["SISO pitch", "SISO yaw", "SISO position"] {
        assert!(
            siso.find(1, subject, "closed loop stable").unwrap().pass,
            "{subject}"
        );
    }
    // It settles faster than the 2 s lower bound: the physical plant is faster.
    let t = value(&siso, 4, "inverse step", "settling");
    assert!(t < 2.0, "{t}");
    assert_eq!(format!("{t:.2}"), "1.54", "README's figure");
    assert!(!siso.pass());
}

/// The implementable cascade's position loop, with its integral (0.02 Hz):
/// requirement 1 and the modulus margin hold, continuous and as it runs;
/// the integral costs 4.7° of phase margin and adds a downward gain margin
/// (the loop gain now falls as 1/s³ at low frequency, conditionally
/// stable). The implemented figures agree with the continuous ones within
/// 0.1 (the loop's discrete parts act far above 0.24 Hz). Pinned from bbr
/// (no thesis figure: the thesis has no integral).
#[test]
fn the_implementable_position_loop_s_margins() {
    use bbr_tools::design::implemented::{GyroAverage, Implementation};
    let m = model(Kinematics::Physical);
    let figures = |spec: &SisoSpec| {
        let (r, _) = check_siso(&m, spec, 3.75).unwrap();
        let pm = value(&r, 1, "SISO position loop", "phase margin");
        let mm = value(&r, 1, "SISO position loop", "modulus margin");
        let down = value(&r, 1, "SISO position loop", "gain margin (gain decrease)");
        for row in r.rows.iter().filter(|r| r.subject == "SISO position loop") {
            assert!(row.pass, "{} {:?}", row.quantity, row.value);
        }
        (pm, mm, down)
    };
    let (pm, mm, down) = figures(&SisoSpec::implementable());
    let (pm_thesis, _, down_thesis) = figures(&SisoSpec::thesis());
    assert!(down_thesis.is_infinite());
    assert_eq!(
        [
            format!("{pm:.1}"),
            format!("{pm_thesis:.1}"),
            format!("{mm:.3}"),
            format!("{down:.1}")
        ],
        ["43.9", "48.6", "0.548", "22.3"]
    );
    let imp = Implementation {
        dt_s: 0.005,
        delay_ticks: 1,
        gyro_average: Some(GyroAverage {
            raw_rate_hz: 760.0,
            samples: 4,
        }),
        torque_fir: None,
        gamma: 0.99,
        extra_delay_s: 0.0,
    };
    let rows =
        bbr_tools::design::implemented_check::check_siso(&m, &SisoSpec::implementable(), &imp)
            .unwrap();
    let at = |q: &str| {
        rows.iter()
            .find(|r| r.subject.starts_with("SISO position") && r.quantity.starts_with(q))
            .unwrap()
            .value
            .unwrap()
    };
    assert!((at("phase margin") - pm).abs() < 0.1);
    assert!((at("modulus margin") - mm).abs() < 0.01);
    assert!((at("gain margin (gain decrease)") - down).abs() < 0.1);
}

#[test]
fn design_check_prints_both_and_exits_1_when_one_fails() {
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["design", "check"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("LQR controller, physical kinematics"));
    assert!(text.contains("SISO controller (implementable design), physical kinematics"));
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "design",
            "check",
            "--controller",
            "siso",
            "--kinematics",
            "thesis",
            "--json",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v[0]["controller"], "siso");
    assert_eq!(v[0]["design"], "implementable");
    assert!(v[0]["rows"].as_array().unwrap().len() > 10);
    // The thesis's cascade as printed, on request; a name that is none is
    // refused naming the flag.
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_bbr"))
            .args(["design", "check", "--controller", "siso", "--json"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&["--siso-design", "thesis"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v[0]["design"], "thesis");
    let out = run(&["--siso-design", "printed"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--siso-design"));
}

#[test]
fn gains_command_writes_a_loadable_file_and_json() {
    let dir = std::env::temp_dir().join(format!("bbr-gains-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gains.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["gains", "--kinematics", "thesis", "--json", "--out"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["k"].as_array().unwrap().len(), 3);
    assert_eq!(v["k"][0].as_array().unwrap().len(), 10);
    assert_eq!(v["k_discrete"].as_array().unwrap().len(), 3);
    assert_eq!(v["poles"].as_array().unwrap().len(), 10);
    assert!(v["residual"].as_f64().unwrap() < 1e-10);
    assert!((v["k"][0][4].as_f64().unwrap() + 4.1350).abs() < 1e-4);
    let text = std::fs::read_to_string(&path).unwrap();
    let file: bbr_tools::design::gains_file::GainsFile = toml::from_str(&text).unwrap();
    assert_eq!(file.design.kinematics, Kinematics::Thesis);
    assert_eq!(file.design.lqr.rho, 0.25);
    assert!(file.design.params_hash.starts_with("sha256:"));
    assert_eq!(file.gains.k[0][4], v["k"][0][4].as_f64().unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bode_writes_svg_and_csv_and_refuses_an_lqr_position_loop() {
    let dir = std::env::temp_dir().join(format!("bbr-bode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("pitch.svg");
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "design",
            "bode",
            "--loop",
            "pitch",
            "--kinematics",
            "thesis",
            "--continuous",
            "--csv",
            "-",
            "--svg",
        ])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = String::from_utf8_lossy(&out.stdout);
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("frequency_hz,magnitude_db,phase_deg"));
    // The crossover of the thesis's pitch loop is at 9 Hz: |L| changes sign there.
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            (c[0], c[1])
        })
        .collect();
    let cross = rows
        .windows(2)
        .find(|w| w[0].1 > 0.0 && w[1].1 <= 0.0)
        .unwrap();
    assert!((cross[0].0 - 9.0).abs() < 0.2, "{cross:?}");
    // The frequency axis ends at the Nyquist frequency of the 200 Hz loop.
    let last_hz = rows.last().unwrap().0;
    assert!((last_hz - 100.0).abs() < 1e-6, "last row at {last_hz} Hz");
    assert!(rows.iter().all(|r| r.0 <= 100.0 + 1e-6));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.contains("frequency [Hz]"));
    // The crossover is marked, labelled with its frequency and phase margin.
    let marker = text
        .split("crossover ")
        .nth(1)
        .and_then(|t| t.split(" Hz").next())
        .and_then(|f| f.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no crossover label in the SVG"));
    assert!((marker - cross[0].0).abs() < 0.2, "marked at {marker} Hz");
    assert!(text.contains("phase margin"), "no phase margin label");
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "design",
            "bode",
            "--loop",
            "position",
            "--controller",
            "lqr",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no separate position loop"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sim_refuses_gains_for_another_robot_or_kinematics() {
    let dir = std::env::temp_dir().join(format!("bbr-gains-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gains = dir.join("gains.toml");
    let ok = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["gains", "--out"])
        .arg(&gains)
        .output()
        .unwrap();
    assert!(ok.status.success());
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_bbr"))
            .args([
                "sim",
                "--scenario",
                "inverse-step",
                "--duration",
                "1",
                "--gains",
            ])
            .arg(&gains)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(run(&[]).status.success());
    let other = run(&["--kinematics", "thesis"]);
    assert!(!other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("designed on the physical kinematics"));
    let cfg = dir.join("heavier.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/robot.toml"
    ))
    .unwrap()
    .replace("m_b1_kg = 6.2", "m_b1_kg = 8.0");
    std::fs::write(&cfg, text).unwrap();
    let heavier = run(&["--config", cfg.to_str().unwrap()]);
    assert!(!heavier.status.success());
    assert!(String::from_utf8_lossy(&heavier.stderr).contains("designed for other parameters"));
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 14, must-show 4: `bbr design sensitivity` draws |S| and |T| with
/// the requirement bounds (the thesis's Fig. 4.3-4.5, 4.13-4.14,
/// 4.16-4.18); the largest |S| up to 2 Hz read from its CSV is the
/// requirement row of `bbr design check`, continuous and as implemented.
#[test]
fn the_sensitivity_curve_s_maximum_below_2_hz_is_the_requirement_row() {
    let bbr = env!("CARGO_BIN_EXE_bbr");
    let out = Command::new(bbr)
        .args(["design", "check", "--json"])
        .output()
        .unwrap();
    let reports: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let row = |subject: &str| {
        reports
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r["rows"].as_array().unwrap())
            .find(|r| r["subject"] == subject && r["quantity"] == "max |S| up to 2 Hz")
            .unwrap_or_else(|| panic!("no row for {subject}"))["value"]
            .as_f64()
            .unwrap()
    };
    let dir = std::env::temp_dir().join(format!("bbr-sensitivity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (controller, continuous, subject) in [
        ("lqr", true, "LQR, loop at the pitch input"),
        ("lqr", false, "LQR pitch input, implemented"),
        ("siso", true, "SISO pitch loop"),
        ("siso", false, "SISO pitch loop, implemented"),
    ] {
        let svg = dir.join(format!("{controller}-{continuous}.svg"));
        let mut cmd = Command::new(bbr);
        cmd.args([
            "design",
            "sensitivity",
            "--loop",
            "pitch",
            "--controller",
            controller,
        ])
        .args(["--csv", "-", "--svg"])
        .arg(&svg);
        if continuous {
            cmd.arg("--continuous");
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let csv = String::from_utf8(out.stdout).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some("frequency_hz,s_db,t_db"));
        let rows: Vec<[f64; 3]> = lines
            .map(|l| {
                let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                [c[0], c[1], c[2]]
            })
            .collect();
        let s_max = rows
            .iter()
            .filter(|r| r[0] <= 2.0)
            .map(|r| r[1])
            .fold(f64::NEG_INFINITY, f64::max);
        let want = row(subject);
        println!(
            "{subject}: max |S| up to 2 Hz {s_max:.3} dB from the CSV, {want:.3} dB in the check"
        );
        assert!((s_max - want).abs() < 0.01, "{subject}: {s_max} vs {want}");
        // S + T = 1: at low frequency |T| → 0 dB, |S| small; at the top
        // of the plot the other way round.
        assert!(
            rows[0][2].abs() < 0.5 && rows[0][1] < -20.0,
            "{:?}",
            rows[0]
        );
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("|S|") && text.contains("|T|"));
    }
    // The bounds drawn: requirement 2 to 2 Hz at −14 dB; requirement 3
    // from 100 Hz only where the plot goes beyond it (the continuous loop).
    let req = bbr_core::siso::design::Requirements::attitude();
    use bbr_tools::design::sensitivity_plot::bound_lines;
    assert_eq!(bound_lines(&req, 1e-3, 99.9), vec![(1e-3, 2.0, -14.0)]);
    assert_eq!(
        bound_lines(&req, 1e-3, 1000.0),
        vec![(1e-3, 2.0, -14.0), (100.0, 1000.0, -14.0)]
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 14's pictures: the ρ sweep of Fig. 4.2. On the thesis's
/// kinematics "only for ρ = 100 and ρ = 10 the settling time does not
/// satisfy controller requirement 4)" (Sec. 4.3.2): the other three settle
/// in 2-4 s; a larger ρ settles later with less torque. The sweep's
/// ρ = 0.25 is the check's own inverse step.
#[test]
fn the_rho_sweep_reproduces_fig_4_2_s_verdicts() {
    use bbr_tools::design::rho_sweep::{THESIS_RHOS, sweep};
    let runs = sweep(
        &model(Kinematics::Thesis),
        &LqrConfig::default(),
        &THESIS_RHOS,
        3.75,
    )
    .unwrap();
    for r in &runs {
        println!(
            "rho {}: settles {:?} s, peak wheel torque {:.2} N m",
            r.rho, r.settling_s, r.peak_wheel_nm
        );
        let r4 = r.settling_s.is_some_and(|t| (2.0..=4.0).contains(&t));
        assert_eq!(r4, r.rho < 10.0, "rho {}", r.rho);
        assert_eq!(
            r.failed.iter().any(|f| f.starts_with("R4")),
            !r4,
            "rho {}",
            r.rho
        );
    }
    // README: ρ = 10 and 100 settle in 4.14 s and 5.16 s (pinned from bbr;
    // the thesis's figure shows them past 4 s without a number).
    let late: Vec<String> = runs[3..]
        .iter()
        .map(|r| format!("{:.2}", r.settling_s.unwrap()))
        .collect();
    assert_eq!(late, ["4.14", "5.16"]);
    for w in runs.windows(2) {
        assert!(w[1].settling_s.unwrap() > w[0].settling_s.unwrap());
        assert!(w[1].peak_wheel_nm < w[0].peak_wheel_nm);
    }
    let m = model(Kinematics::Physical);
    let one = sweep(&m, &LqrConfig::default(), &[0.25], 3.75).unwrap();
    let (lqr, _) = check_lqr(&m, &LqrConfig::default(), 3.75).unwrap();
    let t = value(&lqr, 4, "inverse step", "settling");
    assert!((one[0].settling_s.unwrap() - t).abs() < 1e-12, "{t}");
    // The command: the CSV's columns, one per ρ, every 10 ms for 15 s; the
    // picture's legend; a ρ that is no weight refused naming the flag.
    let bbr = env!("CARGO_BIN_EXE_bbr");
    let out = Command::new(bbr)
        .args([
            "design",
            "rho-sweep",
            "--kinematics",
            "thesis",
            "--csv",
            "-",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let csv = String::from_utf8(out.stdout).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,rho_0.01,rho_0.1,rho_1,rho_10,rho_100")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 1501, "0 to 15 s");
    assert!(rows[0].starts_with("0.000,10.000000,10.000000"));
    let dir = std::env::temp_dir().join(format!("bbr-rho-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("rho.svg");
    let out = Command::new(bbr)
        .args(["design", "rho-sweep", "--kinematics", "thesis", "--svg"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("ρ = 10: settles in 4.14 s (R4 !!)"), "legend");
    for bad in ["0", "nan", "-1"] {
        let out = Command::new(bbr)
            .args(["design", "rho-sweep", "--rho", bad])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--rho"),
            "{bad}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
