//! The LQR designs of Sec. 4.3 and 5.1 (issue: control design, must-show 3 and 5).

use bbr_daemon::config::Config;
use bbr_plant::{BallBot, Kinematics};
use bbr_robot::lqr_design::{LqrConfig, Weighted, design};
use nalgebra::Complex;

fn model(kin: Kinematics) -> BallBot {
    let c = Config::load_or_embedded(None).unwrap();
    BallBot::new(c.robot_params().unwrap().model, kin)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Eq. 4.12 (ρ = 0.25, yaw 60°) and the yaw gains of Sec. 5.2.
#[test]
fn thesis_design_has_the_poles_of_eq_4_12_and_the_yaw_gains_of_sec_5_2() {
    let g = design(&model(Kinematics::Thesis), &LqrConfig::default()).unwrap();
    // Eq. 4.12 prints 9 of the 10 poles (one of the three near -3 is missing).
    let printed = [
        Complex::new(-0.9284, 0.6942),
        Complex::new(-0.9284, -0.6942),
        Complex::new(-3.0005, 0.0),
        Complex::new(-3.0023, 0.0),
        Complex::new(-45.9959, 0.0),
        Complex::new(-77.4180, 0.0),
    ];
    for p in printed {
        let nearest = g
            .poles
            .iter()
            .map(|q| (q - p).norm() / p.norm())
            .fold(f64::INFINITY, f64::min);
        // README: within 0.04%.
        assert!(
            nearest < 4e-4,
            "pole {p}: nearest relative distance {nearest:e}"
        );
    }
    assert_eq!(g.poles.len(), 10);
    assert!(g.poles.iter().all(|p| p.re < 0.0));
    // Sec. 5.2: the yaw angle and rate gains of Eq. 4.13, -4.1350 and -1.4307,
    // the same on each wheel.
    for i in 0..3 {
        assert!((g.k[(i, 4)] + 4.1350).abs() < 5e-5, "{}", g.k[(i, 4)]);
        assert!((g.k[(i, 9)] + 1.4307).abs() < 5e-5, "{}", g.k[(i, 9)]);
    }
    assert!(g.residual < 1e-10 && g.residual_discrete < 1e-10);
}

/// Eq. 5.2: the discrete design at 200 Hz with only pitch/roll angles and rates weighted.
#[test]
fn attitude_design_reproduces_eq_5_2() {
    let config = LqrConfig {
        weighted: Weighted::Attitude,
        ..LqrConfig::default()
    };
    let g = design(&model(Kinematics::Thesis), &config).unwrap();
    let eq_5_2 = [
        [0.0, 0.0, -34.3698, 0.0, 0.0, 0.0, 0.0, -11.2363, 0.0, 0.0],
        [
            0.0, 0.0, 17.1849, 29.7651, 0.0, 0.0, 0.0, 5.6182, 9.7309, 0.0,
        ],
        [
            0.0, 0.0, 17.1849, -29.7651, 0.0, 0.0, 0.0, 5.6182, -9.7309, 0.0,
        ],
    ];
    for (i, row) in eq_5_2.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let ours = g.k_discrete[(i, j)];
            if v == 0.0 {
                assert!(ours.abs() < 1e-9, "K[{i}][{j}] = {ours}");
            } else {
                // README: within 0.02%.
                assert!(rel(ours, v) < 2e-4, "K[{i}][{j}] = {ours} vs {v}");
            }
        }
    }
}

/// The same weights on the default (physical) model give a stable design.
#[test]
fn physical_model_design_is_stable() {
    for weighted in [Weighted::All, Weighted::Attitude] {
        let config = LqrConfig {
            weighted,
            ..LqrConfig::default()
        };
        let g = design(&model(Kinematics::Physical), &config).unwrap();
        assert!(g.poles.iter().all(|p| p.re < 0.0), "{weighted:?}");
        assert!(
            g.poles_discrete.iter().all(|p| p.norm() < 1.0),
            "{weighted:?}"
        );
    }
}

#[test]
fn bad_weights_are_refused_with_the_field() {
    let config = LqrConfig {
        rho: 0.0,
        ..LqrConfig::default()
    };
    let err = design(&model(Kinematics::Physical), &config).unwrap_err();
    assert_eq!(err.to_string(), "lqr.rho = 0: must be positive and finite");
}
