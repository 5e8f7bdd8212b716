//! The delay margin (issue 15, must-show 2): the largest extra delay of the
//! wheel torques before the loop turns unstable, from the implemented
//! discrete loops, checked against the nonlinear simulation with the
//! plant's drive delaying the torques by whole milliseconds (`bbr analyze
//! delay-margin`), and within the loops two ways:
//!
//! - the loop with the delay in it (`Implementation::extra_delay_s`: whole
//!   ticks in its register, a tick's fraction within the interval), the
//!   smallest delay at which its closed loop has an eigenvalue outside the
//!   unit circle: the command's figure;
//! - the phase margins over the crossovers' angular frequencies
//!   (`DiscreteLoop::delay_margin_s`), checked against the closed-loop
//!   eigenvalues with whole ticks of delay added.
//!
//! The accelerometer is in the loops (`AccelerometerModel`): the IMU's own
//! acceleration in its reading, and the estimator's model compensation,
//! which subtracts the torque as commanded. A sampled accelerometer reads
//! the torque acting at the tick, which a delay under a tick does not move:
//! the SISO cascade, whose leads close a loop through that reading, keeps
//! its balance to just under a tick and loses it at one, in the loop and in
//! the simulation alike; the phase margin, which lags that reading too, and
//! a loop that takes the accelerometer as compensated (14.7 ms) do not see
//! it. The LQR agrees within 10% either way.

use bbr_daemon::config::Config;
use bbr_plant::BallBot;
use bbr_robot::control_loop::ControllerKind;
use bbr_tools::analyze::delay_margin::loop_delay_margin;
use bbr_tools::design::implemented::Implementation;
use bbr_tools::design::implemented_check::{lqr_loops, siso_cascade_at_torque, siso_loops};
use serde_json::Value;

fn bare(delay_ticks: usize) -> Implementation {
    Implementation {
        dt_s: 1.0 / 200.0,
        delay_ticks,
        gyro_average: None,
        torque_fir: None,
        gamma: bbr_robot::estimator::COMPLEMENTARY_GAMMA,
        extra_delay_s: 0.0,
    }
}

#[test]
fn the_loop_margin_is_where_whole_ticks_of_delay_turn_the_loops_unstable() {
    let config = Config::load_or_embedded(None).unwrap();
    let model = BallBot::new(
        config.robot_params().unwrap().model,
        config.model.kinematics,
    );
    let spec = config.controller.siso_design.spec();
    for kind in [ControllerKind::Lqr, ControllerKind::Siso] {
        let dm = loop_delay_margin(&model, &config.lqr, &spec, kind, &bare(0), None)
            .unwrap()
            .unwrap();
        let ticks = (dm.margin_s / 0.005).floor() as usize;
        let loops = |d: usize| -> Vec<(String, f64)> {
            let imp = bare(d);
            let mut l: Vec<(String, f64)> = match kind {
                ControllerKind::Lqr => lqr_loops(&model, &config.lqr, &imp)
                    .unwrap()
                    .into_iter()
                    .map(|(n, l)| (n, l.spectral_radius(1.0)))
                    .collect(),
                _ => siso_loops(&model, &spec, &imp)
                    .unwrap()
                    .into_iter()
                    .filter(|(n, _, _)| !n.contains("position"))
                    .map(|(n, l, _)| (n, l.spectral_radius(1.0)))
                    .collect(),
            };
            if kind == ControllerKind::Siso {
                let c = siso_cascade_at_torque(&model, &spec, &imp).unwrap();
                l.push(("cascade".into(), c.spectral_radius(1.0)));
            }
            l
        };
        let below = loops(ticks);
        let above = loops(ticks + 1);
        println!(
            "{}: margin {:.2} ms ({}); {ticks} ticks {below:?}, {} ticks {above:?}",
            kind.name(),
            dm.margin_s * 1e3,
            dm.loop_name,
            ticks + 1
        );
        assert!(below.iter().all(|(_, r)| *r < 1.0), "{below:?}");
        assert!(above.iter().any(|(_, r)| *r >= 1.0), "{above:?}");
    }
}

fn delay_margin(args: &[&str]) -> Vec<Value> {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(["analyze", "delay-margin", "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"))
}

#[test]
fn the_lqr_margin_agrees_with_the_nonlinear_simulation() {
    for (args, within) in [
        (&[][..], 0.10),
        (&["--accel-compensation", "none"][..], 0.02),
    ] {
        let mut a = vec!["--controller", "lqr"];
        a.extend_from_slice(args);
        let v = &delay_margin(&a)[0];
        let (lm, sm) = (f(v, "loop_margin_ms"), f(v, "simulated_margin_ms"));
        println!("LQR {args:?}: loop {lm:.2} ms, simulation {sm:.2} ms");
        assert!(((sm - lm) / lm).abs() < within, "{v}");
        // Two methods on the loop agree: with the delay in it (its yaw
        // input reads no torque at the tick) and the phase margin over the
        // crossover's angular frequency.
        let pm = f(v, "phase_margin_ms");
        assert!(((lm - pm) / pm).abs() < 0.01, "{v}");
        // README's figures (bbr's own; the loops' margin is checked by the
        // eigenvalues above, the simulation's by this agreement).
        assert!((lm - 20.32).abs() < 0.05, "{v}");
        assert!((pm - 20.24).abs() < 0.05, "{v}");
        assert!((f(v, "robot_margin_ms") - 13.57).abs() < 0.05, "{v}");
        if args.is_empty() {
            assert_eq!(sm, 19.5, "{v}");
        }
        // Below the margin every run settled, from it on none.
        for r in v["runs"].as_array().unwrap() {
            let d = r["delay_ms"].as_f64().unwrap();
            assert_eq!(d < sm, r["balanced"] == true, "{r}");
        }
    }
}

/// The SISO cascade's margin agrees once the accelerometer is in its loop
/// (issue 15, must-show 2): the IMU's own acceleration in the reading and
/// the estimator's model compensation, which subtracts the torque as
/// commanded. The phase margin, the accelerometer taken as compensated,
/// said 14.70 ms; the simulation loses balance from 5 ms.
#[test]
fn the_siso_margin_agrees_with_the_simulation_once_the_accelerometer_is_in_the_loop() {
    for compensation in ["blend", "model"] {
        let v = &delay_margin(&["--controller", "siso", "--accel-compensation", compensation])[0];
        let (lm, sm) = (f(v, "loop_margin_ms"), f(v, "simulated_margin_ms"));
        println!("SISO {compensation}: loop {lm:.2} ms, simulation {sm:.2} ms");
        assert_eq!(v["accelerometer_modelled"], true);
        // The simulation steps the delay by whole milliseconds: it kept
        // its balance at sm − 0.5 and lost it at sm + 0.5; the loop's
        // margin lies between, within 10% of the first delay that fell.
        assert!(lm >= sm - 0.5 && lm <= sm + 0.5, "{v}");
        assert!(((sm + 0.5 - lm) / lm).abs() < 0.10, "{v}");
        // README's figures (bbr's own): a tick exactly, here and on the
        // robot (whose estimator knows its tick of computation delay);
        // the old figure of the loops that took the accelerometer as
        // compensated.
        assert!((lm - 5.00).abs() < 0.05, "{v}");
        assert_eq!(sm, 4.5, "{v}");
        assert!((f(v, "robot_margin_ms") - 5.00).abs() < 0.05, "{v}");
        assert!((f(v, "phase_margin_ms") - 14.70).abs() < 0.05, "{v}");
    }
    // Without compensation the loop is unstable at once, and so is the
    // simulated robot.
    let v = &delay_margin(&["--controller", "siso", "--accel-compensation", "none"])[0];
    assert!(v["loop_margin_ms"].is_null(), "{v}");
    assert_eq!(f(v, "simulated_margin_ms"), 0.0, "{v}");
}

/// The loop with its delay in it: whole ticks of `extra_delay_s` are the
/// register's ticks (the same loop, eigenvalue for eigenvalue), and a
/// fraction of a tick moves the loop continuously between them.
#[test]
fn an_extra_delay_of_whole_ticks_is_the_registers_and_a_fraction_lies_between() {
    let config = Config::load_or_embedded(None).unwrap();
    let model = BallBot::new(
        config.robot_params().unwrap().model,
        config.model.kinematics,
    );
    let radius = |imp: &Implementation| {
        lqr_loops(&model, &config.lqr, imp).unwrap()[0]
            .1
            .spectral_radius(1.0)
    };
    for d in 0..3 {
        let whole = Implementation {
            extra_delay_s: 0.005 * d as f64,
            ..bare(0)
        };
        let (a, b) = (radius(&whole), radius(&bare(d)));
        assert!((a - b).abs() < 1e-9, "{d}: {a} {b}");
    }
    let r = |s: f64| {
        radius(&Implementation {
            extra_delay_s: s,
            ..bare(0)
        })
    };
    let steps: Vec<f64> = (0..=10).map(|i| r(0.005 + 0.0005 * i as f64)).collect();
    for w in steps.windows(2) {
        assert!((w[1] - w[0]).abs() < 0.01, "{steps:?}");
    }
}
