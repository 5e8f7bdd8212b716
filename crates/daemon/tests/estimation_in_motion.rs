//! The attitude estimators in motion: the accelerometer compensated for the
//! IMU's own acceleration (ball and lever arm) against the thesis's Eq. 5.1,
//! which takes the specific force for gravity.

use bbr_daemon::config::Config;
use bbr_plant::Kinematics;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::estimator::{AccelCompensation, EstimatorKind};
use bbr_sim::run::{SimSetup, run};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use bbr_sim::summary::Summary;

fn simulate(
    estimator: EstimatorKind,
    accel_compensation: AccelCompensation,
    noise: &str,
    kind: ScenarioKind,
    duration_s: f64,
    to: Option<[f64; 2]>,
    yaw_deg: f64,
) -> Summary {
    let config = Config::load_or_embedded(None).unwrap();
    let mut sc = Scenario::new(
        kind,
        Some(duration_s),
        to,
        None,
        &config.reference.limits().unwrap(),
    )
    .unwrap();
    sc.yaw_target_rad = yaw_deg.to_radians();
    let setup = SimSetup {
        params: config.robot_params().unwrap().model,
        kinematics: Kinematics::Physical,
        lqr: config.lqr.clone(),
        choices: LoopChoices {
            estimator,
            accel_compensation,
            ..LoopChoices::default()
        },
        profile: SensorProfile::named(noise).unwrap(),
        noise_name: noise.into(),
        seed: 1,
        safety: bbr_robot::safety::SafetyLimits::default(),
        reference: bbr_robot::settings::ReferenceConfig::default()
            .limits()
            .expect("the default reference limits"),
    };
    run(&setup, &sc, |_| {}).unwrap()
}

const ESTIMATORS: [EstimatorKind; 2] = [EstimatorKind::Complementary, EstimatorKind::Kalman];

#[test]
fn the_default_compensation_is_the_blend() {
    assert_eq!(
        LoopChoices::default().accel_compensation,
        AccelCompensation::Blend
    );
}

/// The move (0, 0) → (0.5, 0.2) with ideal sensors: uncompensated, the
/// estimators lean by the IMU's acceleration (2.85° RMS complementary,
/// 2.06° Kalman); compensated, the error is below a tenth of that and the
/// move settles like the truth estimator's.
#[test]
fn compensation_cuts_the_tilt_error_during_a_move() {
    let truth = simulate(
        EstimatorKind::Truth,
        AccelCompensation::None,
        "off",
        ScenarioKind::Move,
        15.0,
        Some([0.5, 0.2]),
        0.0,
    );
    let t_truth = truth.settling_time_s.unwrap();
    for est in ESTIMATORS {
        let go = |c| {
            simulate(
                est,
                c,
                "off",
                ScenarioKind::Move,
                15.0,
                Some([0.5, 0.2]),
                0.0,
            )
        };
        let plain = go(AccelCompensation::None);
        let comp = go(AccelCompensation::Blend);
        println!(
            "{}: RMS tilt estimation error {:.4} deg uncompensated, {:.4} deg compensated; \
             settling {:?} s / {:?} s (truth {t_truth:.2} s); peak tilt {:.2} / {:.2} deg (truth {:.2})",
            est.name(),
            plain.rms_tilt_estimation_error_deg,
            comp.rms_tilt_estimation_error_deg,
            plain.settling_time_s,
            comp.settling_time_s,
            plain.peak_tilt_deg,
            comp.peak_tilt_deg,
            truth.peak_tilt_deg
        );
        assert!(!comp.fell && !plain.fell);
        assert!(plain.rms_tilt_estimation_error_deg > 1.5, "{}", est.name());
        assert!(
            comp.rms_tilt_estimation_error_deg < 0.1 * plain.rms_tilt_estimation_error_deg,
            "{}: {} vs {}",
            est.name(),
            comp.rms_tilt_estimation_error_deg,
            plain.rms_tilt_estimation_error_deg
        );
        let t = comp.settling_time_s.unwrap();
        assert!((t - t_truth).abs() < 0.5, "{}: {t} s", est.name());
        assert!((comp.peak_tilt_deg - truth.peak_tilt_deg).abs() < 0.5);
    }
}

/// The move (0, 0) → (3, 1) with the `thesis` noise settles for both
/// estimators, with a peak tilt within 0.5° of the truth estimator's
/// (uncompensated: 12.6° and 12.2° against 8.55°).
#[test]
fn the_move_to_3_1_with_thesis_noise_settles_with_the_truths_peak_tilt() {
    let go = |est, c| {
        simulate(
            est,
            c,
            "thesis",
            ScenarioKind::Move,
            15.0,
            Some([3.0, 1.0]),
            0.0,
        )
    };
    let truth = go(EstimatorKind::Truth, AccelCompensation::None);
    let t_truth = truth.settling_time_s.unwrap();
    for est in ESTIMATORS {
        let plain = go(est, AccelCompensation::None);
        let comp = go(est, AccelCompensation::Blend);
        println!(
            "{}: settling {:?} s uncompensated, {:?} s compensated (truth {t_truth:.2} s); \
             peak tilt {:.2} / {:.2} deg (truth {:.2}); RMS estimation error {:.4} / {:.4} deg",
            est.name(),
            plain.settling_time_s,
            comp.settling_time_s,
            plain.peak_tilt_deg,
            comp.peak_tilt_deg,
            truth.peak_tilt_deg,
            plain.rms_tilt_estimation_error_deg,
            comp.rms_tilt_estimation_error_deg
        );
        assert!(!comp.fell);
        let t = comp.settling_time_s.unwrap();
        assert!(t < t_truth + 1.0, "{}: {t} s", est.name());
        assert!(
            (comp.peak_tilt_deg - truth.peak_tilt_deg).abs() < 0.5,
            "{}: {} deg",
            est.name(),
            comp.peak_tilt_deg
        );
        assert!(plain.peak_tilt_deg > truth.peak_tilt_deg + 3.0);
        assert!(comp.rms_tilt_estimation_error_deg < 0.2 * plain.rms_tilt_estimation_error_deg);
    }
}

/// The compensation is made in the heading frame and turned into the body's
/// by the estimated yaw: a move that turns the heading by 90° on its way is
/// estimated as well as one that does not (complementary filter; the ball
/// filter's model is written at zero yaw, which limits the Kalman path here).
#[test]
fn the_compensation_follows_the_heading() {
    let go = |c| {
        simulate(
            EstimatorKind::Complementary,
            c,
            "off",
            ScenarioKind::Move,
            15.0,
            Some([3.0, 1.0]),
            90.0,
        )
    };
    let plain = go(AccelCompensation::None);
    let comp = go(AccelCompensation::Blend);
    println!(
        "turning 90 deg: RMS tilt estimation error {:.4} deg uncompensated, {:.4} deg compensated",
        plain.rms_tilt_estimation_error_deg, comp.rms_tilt_estimation_error_deg
    );
    assert!(comp.rms_tilt_estimation_error_deg < 0.15, "{comp:?}");
    assert!(plain.rms_tilt_estimation_error_deg > 1.5);
}

/// Station keeping with the `thesis` noise is not worse with the
/// compensation (the blend's low-pass takes the slow acceleration from the
/// ball's velocity, so the accelerometer's bias is not amplified); the model
/// alone amplifies it.
#[test]
fn station_keeping_is_not_worse() {
    for est in ESTIMATORS {
        let go = |c| simulate(est, c, "thesis", ScenarioKind::Station, 30.0, None, 0.0);
        let plain = go(AccelCompensation::None);
        let comp = go(AccelCompensation::Blend);
        let model = go(AccelCompensation::Model);
        println!(
            "{} station keeping: RMS tilt estimation error {:.4} deg uncompensated, {:.4} deg blend, {:.4} deg model alone",
            est.name(),
            plain.rms_tilt_estimation_error_deg,
            comp.rms_tilt_estimation_error_deg,
            model.rms_tilt_estimation_error_deg
        );
        assert!(!comp.fell);
        assert!(
            comp.rms_tilt_estimation_error_deg < plain.rms_tilt_estimation_error_deg * 1.05,
            "{}",
            est.name()
        );
        assert!(model.rms_tilt_estimation_error_deg > comp.rms_tilt_estimation_error_deg);
    }
}
