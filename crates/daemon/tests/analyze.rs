//! `bbr analyze` (issue 6): chapter 6's sensitivity analyses, with the
//! thesis's kinematics (Sec. 6.2 and 6.3 reproduced, each disagreement
//! pinned at bbr's figure) and with the physical one.

use bbr_core::siso::design::SisoSpec;
use bbr_plant::{Kinematics, RobotConfig, RobotParams};
use bbr_robot::lqr_design::LqrConfig;
use bbr_tools::analyze::sweep::evaluate_point;
use bbr_tools::analyze::thesis::{ThesisOptions, run_study, summarize_grid, summarize_line};
use bbr_tools::analyze::worst_case::{PlantForm, StepOptions, inverse_step};
use bbr_tools::analyze::{
    Axis, BodyRule, Controller, Nominal, Parameter, Rules, Sweep, SweepSpec, params, report,
    run_sweep,
};
use std::process::Command;

fn base() -> RobotParams {
    RobotParams::from_config(&RobotConfig::thesis()).unwrap()
}

fn nominal(kin: Kinematics) -> Nominal {
    Nominal::design(
        &base().model,
        kin,
        &LqrConfig::default(),
        &SisoSpec::thesis(),
    )
    .unwrap()
}

fn p(name: &str) -> Parameter {
    Parameter::parse(name).unwrap()
}

fn line(n: &Nominal, c: Controller, name: &str, range: (f64, f64, usize), rel: bool) -> Sweep {
    let b = base();
    let spec = SweepSpec {
        axis: Axis::new(p(name), range.0, range.1, range.2, rel, &b).unwrap(),
        axis2: None,
        rules: BodyRule::Thesis.into(),
    };
    run_sweep(&b, n, c, &spec, None, false).unwrap()
}

/// l from `from` to `to` in 1 cm steps at one m_B1, under the thesis's body rule.
fn l_line(n: &Nominal, c: Controller, m_b1: f64, from: f64, to: f64) -> Sweep {
    let b = base();
    let steps = ((to - from) / 0.01).round() as usize + 1;
    let spec = SweepSpec {
        axis: Axis::new(p("m_b1"), m_b1, m_b1, 1, false, &b).unwrap(),
        axis2: Some(Axis::new(p("l"), from, to, steps, false, &b).unwrap()),
        rules: BodyRule::Thesis.into(),
    };
    run_sweep(&b, n, c, &spec, None, false).unwrap()
}

fn stable_up_to(s: &Sweep, m_b1: f64) -> f64 {
    s.stable_up_to("l", Some(("m_b1", m_b1))).unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Must-show 1: the LQR of Sec. 6.2 with the thesis's kinematics.
#[test]
fn lqr_sec_6_2_with_the_thesis_kinematics() {
    let n = nominal(Kinematics::Thesis);
    let c = Controller::Lqr;
    // I_S, I_B,x, I_B,z from 20% to 500%: stable, gain margin infinite (Fig. 6.1).
    for name in ["i_s", "i_b_x", "i_b_z"] {
        let s = summarize_line(&line(&n, c, name, (0.2, 5.0, 25), true));
        assert!(s.all_stable && s.gain_margin_infinite, "{name}");
        // The thesis's "at most 2%" is the pitch PD loop's (Sec. 4.3.4).
        assert!(s.max_alternative_pm_deviation < 0.02, "{name} {s:?}");
    }
    // Disagreement pinned: the loop at the pitch input (with the position
    // feedback behind it) moves far more with I_B,x: 41%, and 3.6% with I_S.
    let ibx = summarize_line(&line(&n, c, "i_b_x", (0.2, 5.0, 25), true));
    assert!(close(ibx.max_pm_deviation, 0.412, 0.005), "{ibx:?}");
    let is = summarize_line(&line(&n, c, "i_s", (0.2, 5.0, 25), true));
    assert!(close(is.max_pm_deviation, 0.036, 0.003), "{is:?}");
    // The grid (Fig. 6.2): stable up to 0.85 m from 10 to 30 kg ...
    for m in [10.0, 20.0, 30.0] {
        let l = stable_up_to(&l_line(&n, c, m, 0.7, 1.1), m);
        assert!((0.849..0.875).contains(&l), "m_b1 {m}: {l}");
    }
    // ... and higher for a light body (pinned: 1.01 m at 0 kg; the thesis:
    // "above 85 cm quickly unstable for almost all values of the mass").
    assert!(close(
        stable_up_to(&l_line(&n, c, 0.0, 0.9, 1.1), 0.0),
        1.01,
        1e-6
    ));
    // Fig. 6.3: the PD loop's phase margin stays close to nominal (88.9°) over
    // the stable grid; the loop at the pitch input falls to almost 0 at the edge.
    let g = l_line(&n, c, 30.0, 0.1, 0.85);
    let sum = summarize_grid(&g);
    assert!(sum.alternative_phase_margin_range_deg.0 > 80.0, "{sum:?}");
    assert!(sum.phase_margin_range_deg.0 < 2.0, "{sum:?}");
    assert!(sum.gain_margin_infinite);
    // α: stable up to about 87° (Fig. 6.7); bbr's bisection: 86.86°.
    let b = base();
    let edge = bbr_tools::analyze::sweep::stability_boundary(
        &b,
        &n,
        c,
        p("alpha_deg"),
        &[],
        BodyRule::Thesis.into(),
        (85.0, 88.0),
        0.01,
    )
    .unwrap()
    .unwrap();
    assert!(close(edge, 86.86, 0.02), "{edge}");
    // m_S: stable, the PD loop's phase margin within 1% (Fig. 6.5).
    let ms = summarize_line(&line(&n, c, "m_s", (0.5, 5.0, 10), false));
    assert!(
        ms.all_stable && ms.max_alternative_pm_deviation < 0.01,
        "{ms:?}"
    );
}

/// Must-show 2: the SISO controllers of Sec. 6.3 with the thesis's kinematics.
#[test]
fn siso_sec_6_3_with_the_thesis_kinematics() {
    let n = nominal(Kinematics::Thesis);
    let c = Controller::Siso;
    for name in ["i_s", "i_b_x", "i_b_z"] {
        let s = summarize_line(&line(&n, c, name, (0.2, 5.0, 25), true));
        // Fig. 6.9: stable, gain margin infinite, phase margin within 8%.
        assert!(s.all_stable && s.gain_margin_infinite, "{name}");
        assert!(s.max_pm_deviation < 0.08, "{name} {s:?}");
    }
    // Fig. 6.10: at 30 kg stable up to 0.95 m ...
    let heavy = l_line(&n, c, 30.0, 0.1, 1.0);
    assert!(close(stable_up_to(&heavy, 30.0), 0.95, 1e-6));
    // ... where the linearized model itself ends (mass matrix not positive
    // definite from 0.96 m): the edge is the model's, not the controller's.
    let g = summarize_grid(&heavy);
    assert!(close(g.model_ends_at[0].1.unwrap(), 0.96, 1e-6), "{g:?}");
    // Fig. 6.11: the phase margin between about 30° and its nominal 62° ...
    assert!(g.phase_margin_range_deg.1 < 62.0);
    let below_edge = heavy
        .stable_rows()
        .filter(|r| r.value("l").unwrap() <= 0.91)
        .map(|r| r.phase_margin_deg())
        .fold(f64::INFINITY, f64::min);
    assert!(below_edge > 30.0, "{below_edge}");
    // ... except in the last centimetres (pinned: 5.8° at 0.95 m).
    assert!(close(g.phase_margin_range_deg.0, 5.8, 0.1), "{g:?}");
    // The balancing loop decides (0% of the unstable points have it stable).
    let tall = summarize_grid(&l_line(&n, c, 25.0, 0.9, 1.2));
    assert_eq!(tall.unstable_with_stable_balancing, 0.0);
    // α up to about 88° (Fig. 6.15); bbr: 88.39°.
    let edge = bbr_tools::analyze::sweep::stability_boundary(
        &base(),
        &n,
        c,
        p("alpha_deg"),
        &[],
        BodyRule::Thesis.into(),
        (87.0, 89.0),
        0.01,
    )
    .unwrap()
    .unwrap();
    assert!(close(edge, 88.39, 0.02), "{edge}");
    // m_S (Fig. 6.13: at most 12%): bbr keeps I_S, 2.6%; with I_S following
    // m_S (what the thesis did), 10.6%.
    let ms = summarize_line(&line(&n, c, "m_s", (0.5, 5.0, 10), false));
    assert!(
        ms.all_stable && close(ms.max_pm_deviation, 0.026, 0.003),
        "{ms:?}"
    );
    let b = base();
    let tied = run_sweep(
        &b,
        &n,
        c,
        &SweepSpec {
            axis: Axis::new(p("m_s"), 0.5, 5.0, 10, false, &b).unwrap(),
            axis2: None,
            rules: Rules {
                body: BodyRule::Thesis,
                i_s_follows_m_s: true,
            },
        },
        None,
        false,
    )
    .unwrap();
    let t = summarize_line(&tied);
    assert!(close(t.max_pm_deviation, 0.106, 0.005), "{t:?}");
}

/// Must-show 2 (Fig. 6.12) and 4: the worst cases of the grid. At 30 kg
/// the nonlinear model of these bodies breaks down (I_B,x < 0: the mass
/// matrix is not positive definite at 10° of tilt); on the linearized plant
/// with the saturated 200 Hz loop the SISO controllers balance at l = 0.92 m
/// and not at 0.95 m, as Sec. 6.3.2 says.
#[test]
fn saturation_ends_balancing_between_0_92_and_0_95_m() {
    let n = nominal(Kinematics::Thesis);
    let b = base();
    let at =
        |l: f64| params::apply(&b, &[(p("m_b1"), 30.0), (p("l"), l)], BodyRule::Thesis).unwrap();
    let linear = StepOptions {
        plant: PlantForm::Linear,
        ..StepOptions::default()
    };
    let ok = inverse_step(&n, Controller::Siso, &at(0.92), &linear).unwrap();
    assert!(ok.balances && ok.max_tilt_deg < 10.5, "{ok:?}");
    // Pinned: it balances in a chatter at full torque, not free of saturation.
    assert!(ok.saturated_s > 7.0, "{ok:?}");
    let bad = inverse_step(&n, Controller::Siso, &at(0.95), &linear).unwrap();
    assert!(!bad.balances && bad.max_tilt_deg > 20.0, "{bad:?}");
    // Both points are linearly stable: it is the saturated loop that fails.
    for l in [0.92, 0.95] {
        let r = evaluate_point(
            &b,
            &n,
            Controller::Siso,
            &[(p("m_b1"), 30.0), (p("l"), l)],
            BodyRule::Thesis.into(),
            None,
        )
        .unwrap();
        assert!(r.stable() && !r.physical, "{l}");
    }
    // The nonlinear model breaks down at once.
    let nl = inverse_step(&n, Controller::Siso, &at(0.95), &StepOptions::default()).unwrap();
    assert!(nl.breakdown_tilt_deg.is_some() && !nl.balances);
    // Pinned disagreement with Fig. 6.4: the LQR at (30 kg, 0.85 m), on the
    // edge of stability, does not balance in the sampled loop.
    let lqr = inverse_step(&n, Controller::Lqr, &at(0.85), &linear).unwrap();
    assert!(
        !lqr.balances && close(lqr.max_tilt_deg, 20.9, 0.2),
        "{lqr:?}"
    );
    // Fig. 6.6 and 6.8 (LQR, m_S = 5 kg and α = 80°): balances, nonlinear.
    for o in [(p("m_s"), 5.0), (p("alpha_deg"), 80.0)] {
        let m = params::apply(&b, &[o], BodyRule::Thesis).unwrap();
        let s = inverse_step(&n, Controller::Lqr, &m, &StepOptions::default()).unwrap();
        assert!(s.balances, "{o:?} {s:?}");
    }
}

/// Must-show 3: the same analysis on the physical model, and what changes.
#[test]
fn the_physical_model_changes_the_conclusions() {
    let n = nominal(Kinematics::Physical);
    let b = base();
    for c in [Controller::Lqr, Controller::Siso] {
        for name in ["i_s", "i_b_x", "i_b_z"] {
            let s = summarize_line(&line(&n, c, name, (0.2, 5.0, 13), true));
            assert!(s.all_stable && s.gain_margin_infinite, "{c:?} {name}");
        }
        // Under the thesis's body rule the grid ends where the body does:
        // at 30 kg stable up to 0.63 m, no linear model from 0.64 m.
        let g = l_line(&n, c, 30.0, 0.1, 0.8);
        assert!(close(stable_up_to(&g, 30.0), 0.63, 1e-6), "{c:?}");
        let ends = summarize_grid(&g).model_ends_at[0].1.unwrap();
        assert!(close(ends, 0.64, 1e-6), "{c:?} {ends}");
    }
    // With the inertia held (every point a body) the whole grid is stable,
    // and at (30 kg, 0.85 m) both controllers balance on the nonlinear robot.
    for c in [Controller::Lqr, Controller::Siso] {
        let spec = SweepSpec {
            axis: Axis::new(p("m_b1"), 0.0, 30.0, 4, false, &b).unwrap(),
            axis2: Some(Axis::new(p("l"), 0.1, 1.2, 12, false, &b).unwrap()),
            rules: BodyRule::FixedInertia.into(),
        };
        let s = run_sweep(&b, &n, c, &spec, None, false).unwrap();
        assert!(s.rows.iter().all(|r| r.stable() && r.physical), "{c:?}");
        let m = params::apply(
            &b,
            &[(p("m_b1"), 30.0), (p("l"), 0.85)],
            BodyRule::FixedInertia,
        )
        .unwrap();
        let st = inverse_step(&n, c, &m, &StepOptions::default()).unwrap();
        assert!(st.balances, "{c:?} {st:?}");
    }
    // With the inertia held, at 30 kg the LQR's saturated step balances up
    // to about 1 m, not at 1.1 m (the linear loop is still stable there).
    let at = |l: f64| {
        params::apply(
            &b,
            &[(p("m_b1"), 30.0), (p("l"), l)],
            BodyRule::FixedInertia,
        )
        .unwrap()
    };
    let ok = inverse_step(&n, Controller::Lqr, &at(1.0), &StepOptions::default()).unwrap();
    let bad = inverse_step(&n, Controller::Lqr, &at(1.1), &StepOptions::default()).unwrap();
    assert!(ok.balances && !bad.balances, "{ok:?} {bad:?}");
    // α = 80°: the thesis's "possible with the current motors" fails for the
    // LQR on the physical robot (it falls), not for SISO.
    let m = params::apply(&b, &[(p("alpha_deg"), 80.0)], BodyRule::Thesis).unwrap();
    let lqr = inverse_step(&n, Controller::Lqr, &m, &StepOptions::default()).unwrap();
    assert!(!lqr.balances && lqr.max_tilt_deg > 60.0, "{lqr:?}");
    let siso = inverse_step(&n, Controller::Siso, &m, &StepOptions::default()).unwrap();
    assert!(siso.balances, "{siso:?}");
}

/// The report sets each statement beside bbr's figure for both kinematics
/// and says how the physical model's conclusions differ.
#[test]
fn the_report_compares_and_explains() {
    let b = base();
    let opts = ThesisOptions {
        mass_step_kg: 10.0,
        l_step_m: 0.1,
        inertia_steps: 5,
        m_s_steps: 4,
        alpha_steps: 12,
        balance_scan_step_m: 0.55,
        progress: false,
    };
    let studies: Vec<_> = [Kinematics::Thesis, Kinematics::Physical]
        .into_iter()
        .map(|k| run_study(&b, k, &LqrConfig::default(), &SisoSpec::thesis(), &opts).unwrap())
        .collect();
    let md = report::markdown(&studies);
    for needle in [
        "## Sec. 6.2: the LQR",
        "## Sec. 6.3: the SISO controllers",
        "bbr, thesis kinematics | bbr, physical kinematics",
        "## Where bbr and the thesis differ, and why",
        "## What changes for the robot: the physical model",
        "I_B,x = I_B' − m_B l²",
        "Fig. 6.12",
        "idealized loop",
        "`bbr sim`",
    ] {
        assert!(md.contains(needle), "missing {needle}");
    }
    let dir = std::env::temp_dir().join(format!("bbr-analyze-{}", std::process::id()));
    let files = report::write_thesis_report(&dir, &studies).unwrap();
    assert!(files[0].ends_with("report.md"));
    for f in [
        "thesis/lqr_grid.png",
        "physical/siso_grid.svg",
        "thesis/siso_step_1_linear.png",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn bbr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_sweep_json_rows_and_errors() {
    let out = bbr(&[
        "analyze",
        "sweep",
        "--param",
        "alpha_deg",
        "--from",
        "80",
        "--to",
        "89",
        "--steps",
        "4",
        "--controller",
        "lqr",
        "--kinematics",
        "thesis",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[0]["alpha_deg"], 80.0);
    assert_eq!(rows[0]["stable"], true);
    // An infinite gain margin is null, as in `design check --json`.
    assert!(rows[0]["gain_margin_db"].is_null(), "{}", rows[0]);
    assert!(rows[0]["phase_margin_deg"].as_f64().unwrap() > 60.0);
    assert!(rows[0]["slowest_pole"][0].as_f64().unwrap() < 0.0);
    assert_eq!(rows[3]["stable"], false);
    assert!(rows[3]["phase_margin_deg"].is_null());
    // A grid with --relative, CSV on standard output and a picture.
    let png = std::env::temp_dir().join(format!("bbr-analyze-{}.png", std::process::id()));
    let out = bbr(&[
        "analyze",
        "sweep",
        "--param",
        "i_b_x",
        "--from",
        "0.2",
        "--to",
        "5",
        "--steps",
        "3",
        "--relative",
        "--param2",
        "m_b1",
        "--from2",
        "5",
        "--to2",
        "30",
        "--steps2",
        "2",
        "--controller",
        "siso",
        "--csv",
        "-",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = String::from_utf8(out.stdout).unwrap();
    assert!(
        csv.starts_with("i_b_x,m_b1,feasible,physical,stable,"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 7);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    std::fs::remove_file(&png).unwrap();
    // Errors name the parameter.
    let out = bbr(&[
        "analyze", "sweep", "--param", "mass", "--from", "1", "--to", "2",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("'mass'") && err.contains("m_b1"), "{err}");
    let out = bbr(&[
        "analyze", "sweep", "--param", "d_b1", "--from", "1", "--to", "2",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("d_b1") && err.contains("derived"),
        "{err}"
    );
}
