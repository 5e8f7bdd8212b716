use bbr_daemon::analyze::*;
use bbr_plant::{Kinematics, RobotConfig, RobotParams};

fn sweep1(
    base: &RobotParams,
    n: &Nominal,
    c: Controller,
    name: &str,
    from: f64,
    to: f64,
    steps: usize,
    rel: bool,
) -> Sweep {
    let spec = SweepSpec {
        axis: Axis::new(Parameter::parse(name).unwrap(), from, to, steps, rel, base).unwrap(),
        axis2: None,
        body: BodyRule::Thesis,
    };
    run_sweep(base, n, c, &spec, None, false).unwrap()
}

#[test]
#[ignore]
fn explore() {
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let n = Nominal::design(
            &base.model,
            kin,
            &Default::default(),
            &bbr_core::siso::design::SisoSpec::thesis(),
        )
        .unwrap();
        for c in [Controller::Lqr, Controller::Siso] {
            println!("=== {kin:?} {c:?}");
            for (name, from, to, steps, rel) in [
                ("i_s", 0.2, 5.0, 25, true),
                ("i_b_x", 0.2, 5.0, 25, true),
                ("i_b_z", 0.2, 5.0, 25, true),
                ("m_s", 0.5, 5.0, 10, false),
                ("alpha_deg", 1.0, 89.0, 89, false),
            ] {
                let s = sweep1(&base, &n, c, name, from, to, steps, rel);
                let nom = s.nominal.balancing.phase_margin_deg;
                let nom_alt = s.nominal.alternative.phase_margin_deg;
                let dev = s
                    .rows
                    .iter()
                    .filter(|r| r.stable())
                    .map(|r| ((r.phase_margin_deg() - nom) / nom).abs())
                    .fold(0.0, f64::max);
                let dev_alt = s
                    .rows
                    .iter()
                    .filter(|r| r.stable())
                    .map(|r| {
                        ((r.result.as_ref().unwrap().alternative.phase_margin_deg - nom_alt)
                            / nom_alt)
                            .abs()
                    })
                    .fold(0.0, f64::max);
                let line: String = s
                    .rows
                    .iter()
                    .map(|r| {
                        if !r.feasible() {
                            'x'
                        } else if r.stable() {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect();
                let gm: Vec<String> = s
                    .rows
                    .iter()
                    .map(|r| {
                        r.result
                            .as_ref()
                            .map_or("-".into(), |p| format!("{:.0}", p.balancing.gain_margin_db))
                    })
                    .collect();
                println!(
                    "{name}: {line} up to {:?} maxdev {:.1}% alt {:.1}% gm {}",
                    s.stable_up_to(name, None),
                    dev * 100.0,
                    dev_alt * 100.0,
                    gm.join(" ")
                );
                if name == "alpha_deg" {
                    let pms: Vec<String> = s
                        .rows
                        .iter()
                        .map(|r| format!("{:.0}", r.phase_margin_deg()))
                        .collect();
                    println!("   PM {}", pms.join(" "));
                }
            }
        }
    }
}

#[test]
#[ignore]
fn explore_steps() {
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    let pos = std::env::var("POS").is_ok();
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let n = Nominal::design(
            &base.model,
            kin,
            &Default::default(),
            &bbr_core::siso::design::SisoSpec::thesis(),
        )
        .unwrap();
        for c in [Controller::Lqr, Controller::Siso] {
            for pts in [
                vec![("m_b1", 30.0), ("l", 0.85)],
                vec![("m_b1", 30.0), ("l", 0.9)],
                vec![("m_b1", 30.0), ("l", 0.92)],
                vec![("m_b1", 30.0), ("l", 0.95)],
                vec![("m_s", 5.0)],
                vec![("alpha_deg", 80.0)],
                vec![("m_s", 3.2)],
            ] {
                let o: Vec<_> = pts
                    .iter()
                    .map(|(k, v)| (Parameter::parse(k).unwrap(), *v))
                    .collect();
                let opts = StepOptions {
                    siso_position_control: pos,
                    ..Default::default()
                };
                let r = bbr_daemon::analyze::sweep::evaluate_point(
                    &base,
                    &n,
                    c,
                    &o,
                    BodyRule::Thesis,
                    Some(&opts),
                )
                .unwrap();
                let st = r.step.as_ref();
                println!(
                    "{kin:?} {c:?} {pts:?}: stable {} PM {:.1} step {:?}",
                    r.stable(),
                    r.phase_margin_deg(),
                    st.map(|s| (
                        s.balances,
                        s.max_tilt_deg,
                        s.final_tilt_deg,
                        s.peak_demanded_nm,
                        s.saturated_s
                    ))
                );
            }
        }
    }
}

#[test]
#[ignore]
fn explore_sat() {
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    let pos = std::env::var("POS").is_ok();
    let rule = if std::env::var("FIXED").is_ok() {
        BodyRule::FixedInertia
    } else {
        BodyRule::Thesis
    };
    let m1: f64 = std::env::var("M1")
        .map(|s| s.parse().unwrap())
        .unwrap_or(30.0);
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let n = Nominal::design(
            &base.model,
            kin,
            &Default::default(),
            &bbr_core::siso::design::SisoSpec::thesis(),
        )
        .unwrap();
        for c in [Controller::Lqr, Controller::Siso] {
            let mut line = String::new();
            let l0: f64 = std::env::var("L0")
                .map(|s| s.parse().unwrap())
                .unwrap_or(0.8);
            let dl: f64 = std::env::var("DL")
                .map(|s| s.parse().unwrap())
                .unwrap_or(0.01);
            let tmax: f64 = std::env::var("TMAX")
                .map(|s| s.parse().unwrap())
                .unwrap_or(3.75);
            for i in 0..21 {
                let l = l0 + dl * i as f64;
                let o = vec![
                    (Parameter::parse("m_b1").unwrap(), m1),
                    (Parameter::parse("l").unwrap(), l),
                ];
                let opts = StepOptions {
                    siso_position_control: pos,
                    plant: if std::env::var("LIN").is_ok() {
                        bbr_daemon::analyze::worst_case::PlantForm::Linear
                    } else {
                        Default::default()
                    },
                    max_torque_nm: tmax,
                    ..Default::default()
                };
                let r = match bbr_daemon::analyze::sweep::evaluate_point(
                    &base,
                    &n,
                    c,
                    &o,
                    rule,
                    Some(&opts),
                ) {
                    Ok(r) => r,
                    Err(_) => {
                        line.push('x');
                        continue;
                    }
                };
                let ch = match (r.stable(), r.step.as_ref().map(|s| s.balances)) {
                    (false, _) => '.',
                    (true, Some(true)) => 'B',
                    (true, _) => 'f',
                };
                line.push(ch);
                if i % 5 == 0 {
                    line.push('|');
                }
            }
            println!("{kin:?} {c:?} m1 {m1} {rule:?} l {l0}+{dl}: {line}");
        }
    }
    // PD-ness along a tilt at (30, 0.95) under the thesis rule.
    let o = vec![
        (Parameter::parse("m_b1").unwrap(), 30.0),
        (Parameter::parse("l").unwrap(), 0.95),
    ];
    let mp = bbr_daemon::analyze::params::apply(&base, &o, BodyRule::Thesis).unwrap();
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let m = bbr_plant::BallBot::new(mp, kin);
        for deg in [0.0, 0.5, 1.0, 2.0, 5.0, 10.0] {
            let mut q = bbr_plant::model3d::Coords::zeros();
            q[2] = f64::to_radians(deg);
            let e = m.mass_matrix(&q).symmetric_eigenvalues();
            println!("{kin:?} psi_x {deg}: min eig {:.4}", e.min());
        }
    }
}

#[test]
#[ignore]
fn explore_singular() {
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    for l in [
        0.7, 0.75, 0.78, 0.8, 0.85, 0.88, 0.9, 0.92, 0.93, 0.94, 0.95,
    ] {
        let o = vec![
            (Parameter::parse("m_b1").unwrap(), 30.0),
            (Parameter::parse("l").unwrap(), l),
        ];
        let mp = bbr_daemon::analyze::params::apply(&base, &o, BodyRule::Thesis).unwrap();
        let m = bbr_plant::BallBot::new(mp, Kinematics::Thesis);
        let mut first_neg = None;
        let mut first_sing = None;
        let mut prev_det = f64::NAN;
        for i in 0..=400 {
            let deg = i as f64 * 0.05;
            let mut q = bbr_plant::model3d::Coords::zeros();
            q[2] = deg.to_radians();
            let mm = m.mass_matrix(&q);
            let e = mm.symmetric_eigenvalues().min();
            let d = mm.determinant();
            if e < 0.0 && first_neg.is_none() {
                first_neg = Some(deg);
            }
            if i > 0 && d.signum() != prev_det.signum() && first_sing.is_none() {
                first_sing = Some(deg);
            }
            prev_det = d;
        }
        println!(
            "l {l}: I_Bx {:.2} not PD from {first_neg:?} deg, det sign change at {first_sing:?} deg",
            mp.i_b_x
        );
    }
}

#[test]
#[ignore]
fn explore_detail() {
    use bbr_daemon::analyze::worst_case::*;
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    let n = Nominal::design(
        &base.model,
        Kinematics::Thesis,
        &Default::default(),
        &bbr_core::siso::design::SisoSpec::thesis(),
    )
    .unwrap();
    for c in [Controller::Lqr, Controller::Siso] {
        for l in [0.80, 0.85, 0.9, 0.92, 0.94, 0.95] {
            for tmax in [3.75, 1e6] {
                for pos in [false, true] {
                    let o = vec![
                        (Parameter::parse("m_b1").unwrap(), 30.0),
                        (Parameter::parse("l").unwrap(), l),
                    ];
                    let mp =
                        bbr_daemon::analyze::params::apply(&base, &o, BodyRule::Thesis).unwrap();
                    let opts = StepOptions {
                        plant: PlantForm::Linear,
                        max_torque_nm: tmax,
                        siso_position_control: pos,
                        record: true,
                        ..Default::default()
                    };
                    let s = inverse_step(&n, c, &mp, &opts).unwrap();
                    let pk_late = s
                        .trace
                        .iter()
                        .filter(|p| p.t_s > 0.05)
                        .map(|p| p.demanded_nm.iter().fold(0.0f64, |a, b| a.max(b.abs())))
                        .fold(0.0, f64::max);
                    println!(
                        "{c:?} l {l} tmax {tmax} pos {pos}: balances {} max {:.2} final {:.3} peak {:.1} peak after 50ms {:.2} sat {:.3}s",
                        s.balances,
                        s.max_tilt_deg,
                        s.final_tilt_deg,
                        s.peak_demanded_nm,
                        pk_late,
                        s.saturated_s
                    );
                }
            }
        }
    }
}

#[test]
#[ignore]
fn explore_ms() {
    let base = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
    let n = Nominal::design(
        &base.model,
        Kinematics::Thesis,
        &Default::default(),
        &bbr_core::siso::design::SisoSpec::thesis(),
    )
    .unwrap();
    for c in [Controller::Lqr, Controller::Siso] {
        let mut out = vec![];
        for i in 0..10 {
            let m = 0.5 + 0.5 * i as f64;
            let o = vec![
                (Parameter::parse("m_s").unwrap(), m),
                (
                    Parameter::parse("i_s").unwrap(),
                    2.0 / 3.0 * m * 0.115 * 0.115,
                ),
            ];
            let r = bbr_daemon::analyze::sweep::evaluate_point(
                &base,
                &n,
                c,
                &o,
                BodyRule::Thesis,
                None,
            )
            .unwrap();
            let p = r.result.unwrap();
            out.push(format!(
                "{:.1}/{:.1}",
                p.balancing.phase_margin_deg, p.alternative.phase_margin_deg
            ));
        }
        println!("{c:?} m_s with I_S: {}", out.join(" "));
    }
}
