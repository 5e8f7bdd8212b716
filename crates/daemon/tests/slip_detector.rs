//! The slip detector (issue 15, must-show 4) in the robot's supervised tick
//! against the simulated robot, whose plant knows which wheel slips
//! (`[plant.contact]`; the log's `/truth` `slipping_1..3`):
//!
//! - with μ lowered until a wheel slips during the push, the detector
//!   faults within its hold (15 ms) of the slipping wheel's acceleration
//!   passing the limit, names that wheel, and the wheel is slipping then;
//! - on the ideal contact, a 30 s station keeping and the move to (3, 1)
//!   under the thesis's noise raise nothing, with each controller; and a
//!   rolling wheel's acceleration stays below 300 rad/s² in every scenario
//!   (the margin to Kugle's 500 that the module's doc quotes);
//! - `warn` keeps balancing and puts the slip in the record.

use bbr_core::estimate::SlipCause;
use bbr_daemon::config::Config;
use bbr_plant::Kinematics;
use bbr_plant::effects::PlantEffects;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::safety::{FaultReason, Mode, SafetyLimits, SlipAction};
use bbr_sim::run::{SimSetup, run_records};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use clap::ValueEnum as _;
use nalgebra::Vector3;

const DT: f64 = 0.005;

/// What a run showed, tick by tick.
struct Run {
    fell: bool,
    /// The truth's slipping wheels per tick.
    slipping: Vec<[bool; 3]>,
    /// The wheels' accelerations from the encoders per tick \[rad/s²\]
    /// (zero for the first two).
    accel: Vec<Vector3<f64>>,
    /// The ticks with a slip finding, and it.
    findings: Vec<(usize, bbr_core::estimate::WheelSlip)>,
    /// The first fault: its tick and reason.
    fault: Option<(usize, FaultReason)>,
    /// Whether the loop was balancing at the end.
    balancing_at_end: bool,
}

struct Case {
    kind: ScenarioKind,
    controller: ControllerKind,
    /// The slip model's μ (static; kinetic 5/7 of it, as `realistic`), or
    /// the ideal contact.
    mu: Option<f64>,
    noise: bool,
    duration_s: Option<f64>,
    action: SlipAction,
}

impl Case {
    fn new(kind: ScenarioKind, controller: ControllerKind) -> Self {
        Self {
            kind,
            controller,
            mu: None,
            noise: true,
            duration_s: None,
            action: SlipAction::Fault,
        }
    }

    fn run(&self) -> Run {
        let config = Config::load_or_embedded(None).unwrap();
        let mut effects = PlantEffects::off();
        if let Some(mu) = self.mu {
            effects.contact.enabled = true;
            effects.contact.mu_static = mu;
            effects.contact.mu_kinetic = mu * 5.0 / 7.0;
        }
        let setup = SimSetup {
            params: config.robot_params().unwrap().model,
            kinematics: Kinematics::Physical,
            lqr: config.lqr.clone(),
            choices: LoopChoices {
                controller: self.controller,
                estimator: EstimatorKind::Kalman,
                ..LoopChoices::default()
            },
            profile: if self.noise {
                SensorProfile::thesis()
            } else {
                SensorProfile::off()
            },
            noise_name: if self.noise { "thesis" } else { "off" }.into(),
            seed: 1,
            safety: SafetyLimits {
                slip_action: self.action,
                ..config.safety.limits()
            },
            reference: config.reference.limits().unwrap(),
            effects,
            plant_params: None,
        };
        let sc = Scenario::new(
            self.kind,
            self.duration_s,
            None,
            None,
            &config.reference.limits().unwrap(),
        )
        .unwrap();
        let mut run = Run {
            fell: false,
            slipping: Vec::new(),
            accel: Vec::new(),
            findings: Vec::new(),
            fault: None,
            balancing_at_end: false,
        };
        let mut angles: Vec<Vector3<f64>> = Vec::new();
        let summary = run_records(&setup, &sc, |rec, _| {
            let k = rec.tick as usize;
            run.slipping.push(rec.frame.truth.unwrap().wheel_slipping);
            angles.push(rec.frame.wheel_angle_rad);
            run.accel.push(if k >= 2 {
                (angles[k] - 2.0 * angles[k - 1] + angles[k - 2]) / (DT * DT)
            } else {
                Vector3::zeros()
            });
            if let Some(s) = rec.slip {
                run.findings.push((k, s));
            }
            if run.fault.is_none()
                && let Some(f) = rec.fault
            {
                run.fault = Some((k, f));
            }
            run.balancing_at_end = rec.mode == Mode::Balancing;
        })
        .unwrap();
        run.fell = summary.fell;
        run
    }
}

/// The slip episodes of the truth: (wheel, first tick, ticks) of every run
/// of ticks in which that wheel slips, from tick `from` on.
fn episodes(run: &Run, from: usize) -> Vec<(usize, usize, usize)> {
    let mut out = Vec::new();
    for w in 0..3 {
        let mut k = from;
        while k < run.slipping.len() {
            if run.slipping[k][w] {
                let n = run.slipping[k..].iter().take_while(|s| s[w]).count();
                out.push((w, k, n));
                k += n;
            } else {
                k += 1;
            }
        }
    }
    out.sort_by_key(|e| e.1);
    out
}

#[test]
fn a_wheel_slipping_in_the_push_is_found_within_the_hold_and_named() {
    let push_tick = 200; // the push starts at t = 1 s
    let hold = 3; // 15 ms at 200 Hz, the default
    // Without noise: with the thesis's, the push unloads a wheel to zero
    // normal force at any μ (it lifts off the ball and slips even at
    // μ = 100, which the ideal plant, whose contact also pulls, cannot
    // show), so no μ is "lowered until" it slips.
    {
        let noise = false;
        let case = |mu: f64, action: SlipAction| Case {
            mu: Some(mu),
            noise,
            action,
            ..Case::new(ScenarioKind::Push, ControllerKind::Lqr)
        };
        // μ lowered in steps of 0.25 from 5 until a wheel slips for 50 ms
        // or longer in the push's second. The detector only warns here, so
        // that the run is the plant's, not the fault's.
        let (mu, run, slip) = (0..=18)
            .map(|i| 5.0 - 0.25 * i as f64)
            .find_map(|mu| {
                let run = case(mu, SlipAction::Warn).run();
                let slip = episodes(&run, push_tick)
                    .into_iter()
                    .find(|e| e.2 >= 10 && e.1 < push_tick + 200)?;
                Some((mu, run, slip))
            })
            .expect("some μ down to 0.5 makes a wheel slip in the push");
        assert!(mu < 5.0, "noise {noise}: the push slips at μ = 5");
        let (k, found) = *run.findings.first().expect("the slip is found");
        let wheel = found.wheel.expect("a spin-up names the wheel");
        assert_eq!(found.cause, SlipCause::SpinUp);
        // Not before a slip: the named wheel slips at the finding, in an
        // episode that began at most 40 ms before it (the wheel's spin-up
        // takes two to three ticks to pass the limit, then the hold).
        let (_, onset, _) = episodes(&run, 0)
            .into_iter()
            .find(|&(w, start, n)| w == wheel && start <= k && k < start + n)
            .unwrap_or_else(|| {
                panic!(
                    "noise {noise}, μ {mu}: wheel {} named at tick {k} does not slip",
                    wheel + 1
                )
            });
        let latency_s = (k - onset) as f64 * DT;
        assert!(
            latency_s <= 0.040,
            "noise {noise}, μ {mu}: {latency_s} s after the slip began at tick {onset}"
        );
        // The hold: the named wheel's acceleration has been beyond the
        // limit for exactly the last three ticks, not for a fourth.
        let over = |j: usize| run.accel[j][wheel].abs() > 500.0;
        assert!((k + 1 - hold..=k).all(over), "noise {noise}, μ {mu}");
        assert!(!over(k - hold), "noise {noise}, μ {mu}: fired late");
        // As a fault (the default): the same tick, the same wheel, and the
        // torque is off from it.
        let faulted = case(mu, SlipAction::Fault).run();
        let (fk, reason) = faulted.fault.expect("the slip is a fault");
        assert_eq!(fk, k, "noise {noise}, μ {mu}");
        assert!(
            matches!(reason, FaultReason::WheelSlip { wheel: Some(w), .. } if w == wheel),
            "{reason:?}"
        );
        // README's figures, pinned from bbr's own plant (no independent
        // reference): the largest μ at which the push slips, and 25 ms.
        assert_eq!((mu, k - onset), (2.25, 5), "noise {noise}");
        eprintln!(
            "noise {noise}: μ {mu:.2}: the push's slip {slip:?} (wheel, tick, ticks); wheel {} found at tick {k}, {:.0} ms after its slip began",
            wheel + 1,
            latency_s * 1e3,
        );
    }
}

#[test]
fn with_the_thesis_noise_the_push_slips_a_wheel_even_at_mu_100() {
    // μ = 100 holds any force a loaded wheel can pass (the motor's 3.75 N m
    // over the wheel's 5 cm radius is 75 N): only a wheel unloaded to below
    // 1 N of normal force slips. The ideal plant's contact also pulls.
    let run = Case {
        mu: Some(100.0),
        action: SlipAction::Warn,
        ..Case::new(ScenarioKind::Push, ControllerKind::Lqr)
    }
    .run();
    let long = episodes(&run, 200).into_iter().find(|e| e.2 >= 10);
    assert!(long.is_some(), "{:?}", episodes(&run, 0));
    let ideal = Case::new(ScenarioKind::Push, ControllerKind::Lqr).run();
    assert!(!ideal.fell && ideal.findings.is_empty());
}

#[test]
fn on_the_ideal_contact_station_keeping_and_the_move_raise_nothing() {
    for controller in [
        ControllerKind::Lqr,
        ControllerKind::Siso,
        ControllerKind::Mpc,
    ] {
        for (kind, duration_s) in [
            (ScenarioKind::Station, Some(30.0)),
            (ScenarioKind::Move, None),
        ] {
            let run = Case {
                duration_s,
                ..Case::new(kind, controller)
            }
            .run();
            assert!(
                !run.fell && run.fault.is_none() && run.balancing_at_end,
                "{controller:?} {kind:?}: {:?}",
                run.fault
            );
            assert!(
                run.findings.is_empty(),
                "{controller:?} {kind:?}: {:?}",
                run.findings.first()
            );
        }
    }
}

#[test]
fn a_rolling_wheel_stays_below_300_rad_s2_in_every_scenario() {
    let mut worst: f64 = 0.0;
    for controller in [
        ControllerKind::Lqr,
        ControllerKind::Siso,
        ControllerKind::Mpc,
    ] {
        for &kind in ScenarioKind::value_variants() {
            let run = Case::new(kind, controller).run();
            assert!(run.findings.is_empty(), "{controller:?} {kind:?}");
            let peak = run.accel.iter().map(|a| a.amax()).fold(0.0, f64::max);
            assert!(peak < 300.0, "{controller:?} {kind:?}: {peak} rad/s^2");
            worst = worst.max(peak);
        }
    }
    eprintln!("the rolling wheels' largest acceleration: {worst:.0} rad/s^2");
    // README's figure, pinned from bbr's own plant (no independent
    // reference): the SISO's inverse step under the thesis's noise.
    assert!((worst - 272.0).abs() < 1.0, "{worst}");
}

#[test]
fn warn_keeps_balancing_and_records_the_slip() {
    // The push at a μ that slips, with the slip a warning.
    let run = Case {
        mu: Some(1.0),
        noise: false,
        action: SlipAction::Warn,
        ..Case::new(ScenarioKind::Push, ControllerKind::Lqr)
    }
    .run();
    assert!(!run.findings.is_empty());
    assert!(
        !matches!(run.fault, Some((_, FaultReason::WheelSlip { .. }))),
        "{:?}",
        run.fault
    );
    // Until the tilt limit, if it comes, the loop balanced through the slip.
    let first = run.findings[0].0;
    let end = run.fault.map_or(run.slipping.len(), |(k, _)| k);
    assert!(end > first, "{first} {end}");
}
