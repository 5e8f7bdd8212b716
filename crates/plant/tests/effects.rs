//! The plant's unmodelled effects (issue 15, must-show of the plant part):
//! friction only takes energy out, the slip model with a large μ is the
//! ideal plant, and a wheel slips exactly when its demanded tangential force
//! exceeds μN.

use bbr_plant::effects::{
    ContactSettings, DeformationSettings, EffectPlant, LossSettings, PlantEffects,
};
use bbr_plant::model3d::{ExternalForce, State, Torques};
use bbr_plant::pose_model::{PoseBallBot, PoseState};
use bbr_plant::{BallBot, Kinematics, ModelParams, RobotConfig, RobotParams, rk4_step};
use nalgebra::Vector3;

const DT_S: f64 = 1e-3;
/// The comparison runs: 1.5 s of the falling robot under varying torques.
const STEPS: usize = 350;

fn params() -> ModelParams {
    RobotParams::from_config(&RobotConfig::thesis())
        .expect("valid")
        .model
}

fn pose_at(v: [f64; 10]) -> PoseState {
    let euler = BallBot::new(params(), Kinematics::Physical);
    PoseBallBot::from_euler(&euler, &State::from_row_slice(&v))
}

fn no_push() -> ExternalForce {
    ExternalForce::default()
}

fn torque_at(k: usize) -> Torques {
    let t = k as f64 * DT_S;
    Torques::new(0.5 * (3.0 * t).sin(), -0.3 * (2.0 * t).cos(), 0.2 + 0.1 * t)
}

/// The largest relative difference of the pose states over a run of the
/// ideal pose form and of `effects`' plant, with the torques of `torque_at`.
fn run_against_ideal(effects: &PlantEffects, steps: usize) -> (f64, EffectPlant, f64) {
    let x0 = pose_at([0.1, -0.2, 0.08, -0.05, 0.3, 0.2, -0.1, 0.4, -0.3, 1.0]);
    let ideal = PoseBallBot::new(params());
    let mut plant = EffectPlant::new(params(), effects, &x0, DT_S).expect("valid");
    let mut x = x0;
    let mut worst: f64 = 0.0;
    let mut min_normal = f64::INFINITY;
    for k in 0..steps {
        let tau = torque_at(k);
        let f = plant.contact_forces(&tau, &no_push());
        min_normal = min_normal.min(f.normal_n.min());
        x = rk4_step(&ideal, &x, &tau, DT_S);
        plant.step(&tau, &no_push());
        let diff = (plant.pose() - x).norm() / x.norm();
        worst = worst.max(diff);
    }
    (worst, plant, min_normal)
}

#[test]
fn slip_model_with_a_large_mu_equals_the_ideal_plant() {
    let effects = PlantEffects {
        contact: ContactSettings::with_mu(bbr_plant::effects::contact::MAX_MU),
        ..PlantEffects::off()
    };
    let (worst, plant, min_normal) = run_against_ideal(&effects, STEPS);
    println!(
        "mu = 100: largest relative state difference over {STEPS} steps: {worst:e}; smallest normal force {min_normal:.2} N"
    );
    assert!(worst < 1e-9, "{worst:e}");
    // The wheels pressed on the ball throughout (a wheel that lifts slips
    // whatever μ).
    assert!(min_normal > 0.0);
    assert_eq!(plant.slipping(), [false; 3]);
    // The robot did move: this is not a comparison of two resting states.
    assert!(PoseBallBot::tilt_rad(&plant.pose()) > 0.3);
    // Every effect off: the same.
    let (worst_off, _, _) = run_against_ideal(&PlantEffects::off(), STEPS);
    assert!(worst_off < 1e-9, "{worst_off:e}");
}

#[test]
fn with_a_small_mu_the_same_run_slips_and_differs() {
    let effects = PlantEffects {
        contact: ContactSettings::with_mu(0.05),
        ..PlantEffects::off()
    };
    let (worst, _, _) = run_against_ideal(&effects, STEPS);
    assert!(worst > 1e-3, "{worst:e}");
}

/// The energy runs' step \[s\]: small, so that RK4's own energy error (about
/// h⁴; 1e-15 of E0 per step here) stays far below the bound.
const ENERGY_DT_S: f64 = 1e-4;

fn energy_only_decreases(effects: &PlantEffects, label: &str, dt_s: f64, bound: f64) {
    let x0 = pose_at([0.0, 0.0, 0.15, -0.1, 0.0, 0.3, -0.2, 0.5, 0.8, 2.0]);
    let mut plant = EffectPlant::new(params(), effects, &x0, dt_s).expect("valid");
    // The wheels spin against the ball: they slip from the start.
    let spin = plant.wheel_rates_rad_s() + Vector3::new(40.0, -25.0, 10.0);
    plant.set_wheel_rates(&spin);
    assert_eq!(plant.slipping(), [true; 3]);
    let e0 = plant.energy();
    let mut last = e0;
    let mut worst_rise: f64 = 0.0;
    let mut ever_stuck = false;
    for _ in 0..(3.0 / dt_s).round() as usize {
        plant.step(&Torques::zeros(), &no_push());
        let e = plant.energy();
        worst_rise = worst_rise.max((e - last) / e0);
        last = e;
        ever_stuck |= plant.slipping().iter().any(|s| !s);
    }
    println!(
        "{label}: energy {e0:.4} J -> {last:.4} J over 3 s, largest one-step rise {worst_rise:e} of E0"
    );
    // Integration error only: no step gains energy.
    assert!(
        worst_rise < bound,
        "{label}: energy rose by {worst_rise:e} of E0"
    );
    assert!(last < e0 * 0.99, "{label}: {last} of {e0}");
    assert!(ever_stuck, "{label}: the wheels never stuck again");
}

#[test]
fn with_friction_on_and_no_torque_energy_only_decreases() {
    let contact = ContactSettings {
        enabled: true,
        mu_static: 0.4,
        mu_kinetic: 0.3,
    };
    energy_only_decreases(
        &PlantEffects {
            contact,
            ..PlantEffects::off()
        },
        "slip",
        ENERGY_DT_S,
        1e-12,
    );
    // At the simulator's 1 ms the ideal plant's own RK4 error in this fall
    // reaches 1.2e-11 of E0 in a step; the slipping plant's stays there.
    energy_only_decreases(
        &PlantEffects {
            contact,
            ..PlantEffects::off()
        },
        "slip at 1 ms",
        1e-3,
        1e-10,
    );
    energy_only_decreases(
        &PlantEffects {
            contact,
            losses: LossSettings::realistic(),
            deformation: DeformationSettings::realistic(),
            ..PlantEffects::off()
        },
        "slip, losses, deformation",
        ENERGY_DT_S,
        1e-12,
    );
    // The realistic profile without its drive: the cogging torque is a
    // torque of the wheel angle (stored energy not counted in `energy`), so
    // with it on the wheels are not torque-free.
    energy_only_decreases(
        &PlantEffects {
            motor: bbr_plant::effects::DriveSettings::default(),
            ..PlantEffects::realistic()
        },
        "realistic without the drive",
        ENERGY_DT_S,
        1e-12,
    );
}

#[test]
fn a_wheel_slips_exactly_when_its_demanded_force_exceeds_mu_n() {
    let mu = 0.3;
    let effects = PlantEffects {
        contact: ContactSettings::with_mu(mu),
        ..PlantEffects::off()
    };
    let mut plant = EffectPlant::new(params(), &effects, &pose_at([0.0; 10]), DT_S).expect("valid");
    // Wheel 1 alone, its torque ramping at 10 N m/s.
    let mut slipped_at = None;
    let mut ratio_before = 0.0;
    for k in 0..1000 {
        let tau = Torques::new(10.0 * k as f64 * DT_S, 0.0, 0.0);
        let f = plant.contact_forces(&tau, &no_push());
        let demanded_ratio = f.tangential_n[0].abs() / f.normal_n[0];
        let predicted = demanded_ratio > mu;
        plant.step(&tau, &no_push());
        assert_eq!(
            plant.slipping()[0],
            predicted,
            "step {k}: ratio {demanded_ratio}"
        );
        assert!(!plant.slipping()[1] && !plant.slipping()[2]);
        if predicted {
            slipped_at = Some((k, tau[0], f, demanded_ratio));
            break;
        }
        ratio_before = demanded_ratio;
    }
    let (k, tau, f, ratio) = slipped_at.expect("the ramp makes wheel 1 slip");
    println!(
        "wheel 1 slips at step {k}, tau = {tau:.3} N m: F = {:.3} N, N = {:.3} N, F/N = {ratio:.5} (previous step {ratio_before:.5})",
        f.tangential_n[0], f.normal_n[0]
    );
    assert!(ratio_before <= mu && ratio > mu);
    // The normal force carries the weight's share and the torque's effect.
    let p = params();
    let share = p.m_b * p.g / (3.0 * p.alpha_rad.cos());
    assert!(
        (f.normal_n[0] - share).abs() > 1e-3,
        "N = {}",
        f.normal_n[0]
    );
    assert!((f.normal_n[0] - share).abs() < 0.3 * share);
    // Slipping, the wheel turns faster than the ball lets a rolling one.
    for j in 1..=30 {
        plant.step(
            &Torques::new(tau + 10.0 * j as f64 * DT_S, 0.0, 0.0),
            &no_push(),
        );
    }
    assert!(plant.slipping()[0]);
    let rolling = {
        let stuck =
            EffectPlant::new(params(), &PlantEffects::off(), &plant.pose(), DT_S).expect("valid");
        stuck.state()[14]
    };
    assert!(
        plant.wheel_rates_rad_s()[0] > rolling + 0.1,
        "{} vs rolling {rolling}",
        plant.wheel_rates_rad_s()[0]
    );
}

#[test]
fn at_rest_the_normal_forces_share_the_weight() {
    let plant =
        EffectPlant::new(params(), &PlantEffects::off(), &pose_at([0.0; 10]), DT_S).expect("valid");
    let f = plant.contact_forces(&Torques::zeros(), &no_push());
    let p = params();
    let share = p.m_b * p.g / (3.0 * p.alpha_rad.cos());
    for i in 0..3 {
        assert!(
            (f.normal_n[i] - share).abs() < 1e-9 * share,
            "{}",
            f.normal_n[i]
        );
        assert!(f.tangential_n[i].abs() < 1e-9);
    }
}

#[test]
fn losses_slow_a_rolling_robot_down() {
    let x0 = pose_at([0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]);
    let mut ideal = EffectPlant::new(params(), &PlantEffects::off(), &x0, DT_S).expect("valid");
    let lossy = PlantEffects {
        losses: LossSettings::realistic(),
        ..PlantEffects::off()
    };
    let mut plant = EffectPlant::new(params(), &lossy, &x0, DT_S).expect("valid");
    for _ in 0..200 {
        ideal.step(&Torques::zeros(), &no_push());
        plant.step(&Torques::zeros(), &no_push());
    }
    assert!(
        plant.energy() < ideal.energy() - 0.01,
        "{} vs {}",
        plant.energy(),
        ideal.energy()
    );
    // Yaw spin is damped.
    assert!(plant.state()[10].abs() < ideal.state()[10].abs());
}

#[test]
fn deformation_shrinks_the_rolling_radius() {
    let effects = PlantEffects {
        deformation: DeformationSettings::realistic(),
        ..PlantEffects::off()
    };
    let plant = EffectPlant::new(params(), &effects, &pose_at([0.0; 10]), DT_S).expect("valid");
    let p = params();
    let load = (p.m_s + p.m_b) * p.g;
    assert!((plant.rolling_radius_m() - (p.r_s - load / 2.0e4)).abs() < 1e-15);
    assert!((p.r_s - plant.rolling_radius_m() - 0.006475).abs() < 1e-5);
    // A ball that would flatten by more than a fifth of its radius is refused.
    let soft = PlantEffects {
        deformation: DeformationSettings {
            enabled: true,
            ball_stiffness_n_m: 2e3,
        },
        ..PlantEffects::off()
    };
    assert!(EffectPlant::new(params(), &soft, &pose_at([0.0; 10]), DT_S).is_err());
}

#[test]
fn the_drive_delays_and_lags_the_torque_reaching_the_wheels() {
    let effects = PlantEffects {
        motor: bbr_plant::effects::DriveSettings {
            enabled: true,
            bandwidth_hz: 100.0,
            delay_ms: 4.0,
            ..bbr_plant::effects::DriveSettings::default()
        },
        ..PlantEffects::off()
    };
    let x0 = pose_at([0.0; 10]);
    let mut plant = EffectPlant::new(params(), &effects, &x0, DT_S).expect("valid");
    let mut still = EffectPlant::new(params(), &PlantEffects::off(), &x0, DT_S).expect("valid");
    let tau = Torques::new(1.0, -0.5, 0.25);
    for k in 0..4 {
        plant.step(&tau, &no_push());
        still.step(&Torques::zeros(), &no_push());
        // Nothing reaches the wheels during the delay.
        assert_eq!(plant.applied_torque_nm(), Torques::zeros(), "step {k}");
        assert_eq!(plant.state(), still.state());
    }
    plant.step(&tau, &no_push());
    let first = plant.applied_torque_nm();
    // The first step after the delay: the mean of the lag's rise over 1 ms
    // with a 1.59 ms time constant, 1 − (1 − e^{−x})/x at x = 0.628: 25.75%.
    assert!((first[0] - 0.2575).abs() < 0.0005, "{first}");
    for _ in 0..30 {
        plant.step(&tau, &no_push());
    }
    assert!((plant.applied_torque_nm() - tau).norm() < 1e-6);
}
