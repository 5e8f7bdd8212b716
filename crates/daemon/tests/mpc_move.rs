//! Issue 9, must-show 3: the move from (0, 0) to (3, 1) through the library
//! functions `bbr sim` uses (physical model, default config, the true state,
//! no noise, 3.75 N m). The MPC keeps the tilt within 10° and every wheel
//! torque within 3.75 N m (before the allocation's limit: the controller's
//! own demand) and arrives sooner than the LQR and the SISO cascade. The
//! arrival time is the summary's position settling time: from the move's
//! start until the ball stays within 2.5% of the 3.16 m move (7.9 cm) of
//! the set point. Figures are printed with `--nocapture`.

use bbr_daemon::config::Config;
use bbr_plant::Kinematics;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::torque::decoupling_matrix;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::EstimatorKind;
use bbr_sim::run::{SimSetup, run};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use bbr_sim::summary::Summary;
use nalgebra::Vector3;

struct Run {
    summary: Summary,
    /// The largest wheel torque the controller asked for (M τ̃, before the
    /// allocation's limit) \[N m\].
    peak_demand_nm: f64,
    /// The largest true tilt \[deg\].
    peak_tilt_deg: f64,
    /// The MPC's own stage cost along the run (the true state against the
    /// move's reference, the scenario's, not the plan the loop tracks; the
    /// virtual torques), summed over the ticks times the tick: what every
    /// plan minimizes over its horizon, here over the run.
    closed_loop_cost: f64,
}

fn run_move(config: &Config, controller: ControllerKind) -> Run {
    run_move_with(
        config,
        controller,
        EstimatorKind::Truth,
        SensorProfile::off(),
        "off",
    )
}

fn run_move_with(
    config: &Config,
    controller: ControllerKind,
    estimator: EstimatorKind,
    profile: SensorProfile,
    noise_name: &str,
) -> Run {
    let params = config.robot_params().unwrap().model;
    let setup = SimSetup {
        params,
        kinematics: Kinematics::Physical,
        lqr: config.lqr.clone(),
        choices: LoopChoices {
            controller,
            estimator,
            mpc: config.mpc.clone(),
            ..LoopChoices::default()
        },
        profile,
        noise_name: noise_name.into(),
        seed: 1,
        safety: bbr_robot::safety::SafetyLimits::default(),
        reference: bbr_robot::settings::ReferenceConfig::default()
            .limits()
            .expect("the default reference limits"),
        effects: bbr_plant::effects::PlantEffects::off(),
        plant_params: None,
    };
    let scenario = Scenario::new(
        ScenarioKind::Move,
        None,
        None,
        None,
        &config.reference.limits().unwrap(),
    )
    .unwrap();
    let m = decoupling_matrix(params.alpha_rad, params.beta_rad);
    let mut peak_demand_nm = 0.0f64;
    let mut peak_tilt = 0.0f64;
    let mut next_print = 0.0;
    let c = &config.mpc;
    let inv2 = |e: f64| 1.0 / (e * e);
    // (state index, weight): x, y, ψx, ψy, ẋ, ẏ, ψ̇x, ψ̇y.
    let weights = [
        (0, inv2(c.max_position_error_m)),
        (1, inv2(c.max_position_error_m)),
        (2, inv2(c.max_tilt_error_deg.to_radians())),
        (3, inv2(c.max_tilt_error_deg.to_radians())),
        (5, inv2(c.max_velocity_error_m_s)),
        (6, inv2(c.max_velocity_error_m_s)),
        (7, inv2(c.max_tilt_rate_error_deg_s.to_radians())),
        (8, inv2(c.max_tilt_rate_error_deg_s.to_radians())),
    ];
    let r_torque = inv2(c.max_torque_nm);
    let mut closed_loop_cost = 0.0;
    let summary = run(&setup, &scenario, |r| {
        let reference = scenario.reference(r.t_ns as f64 * 1e-9).state;
        let stage: f64 = weights
            .iter()
            .map(|&(i, w)| w * (r.truth[i] - reference[i]).powi(2))
            .sum::<f64>()
            + r_torque * (r.tau_virtual_nm[0].powi(2) + r.tau_virtual_nm[1].powi(2));
        closed_loop_cost += 0.5 * stage / 200.0;
        let demand = m * Vector3::from(r.tau_virtual_nm);
        peak_demand_nm = peak_demand_nm.max(demand.amax());
        peak_tilt = peak_tilt.max(r.tilt_rad);
        let t = r.t_ns as f64 * 1e-9;
        if std::env::var_os("MPC_MOVE_TRACE").is_some() && t >= next_print {
            next_print += 0.25;
            println!(
                "{} t {t:5.2} x {:6.3} y {:6.3} ref ({:6.3}, {:6.3}) v {:5.3} tilt {:5.2} deg",
                controller.name(),
                r.truth[0],
                r.truth[1],
                r.reference[0],
                r.reference[1],
                r.truth[5].hypot(r.truth[6]),
                r.tilt_rad.to_degrees()
            );
        }
    })
    .unwrap();
    Run {
        summary,
        peak_demand_nm,
        peak_tilt_deg: peak_tilt.to_degrees(),
        closed_loop_cost,
    }
}

#[test]
fn the_mpc_arrives_sooner_within_the_limits() {
    let config = Config::load_or_embedded(None).unwrap();
    let mpc = run_move(&config, ControllerKind::Mpc);
    let lqr = run_move(&config, ControllerKind::Lqr);
    let siso = run_move(&config, ControllerKind::Siso);
    let t = |r: &Run| r.summary.position_settling_time_s.unwrap_or(f64::INFINITY);
    let counters = mpc.summary.mpc.unwrap();
    println!(
        "move (0, 0) -> (3, 1), physical model, truth, no noise: arrival (2.5%) \
         mpc {:.3} s, lqr {:.3} s, siso {:.3} s; mpc peak tilt {:.2} deg, peak wheel-torque \
         demand {:.3} N m (lqr {:.2} deg, {:.3} N m; siso {:.2} deg, {:.3} N m); \
         mpc {} plans, {} failed, {} fallback ticks",
        t(&mpc),
        t(&lqr),
        t(&siso),
        mpc.peak_tilt_deg,
        mpc.peak_demand_nm,
        lqr.peak_tilt_deg,
        lqr.peak_demand_nm,
        siso.peak_tilt_deg,
        siso.peak_demand_nm,
        counters.plans,
        counters.solve_failures,
        counters.fallback_ticks,
    );
    assert_eq!(counters.capped_solves, 0);
    assert!(!mpc.summary.fell);
    assert!(mpc.peak_tilt_deg <= 10.0, "tilt {} deg", mpc.peak_tilt_deg);
    assert!(
        mpc.peak_demand_nm <= 3.75,
        "wheel torque demand {} N m",
        mpc.peak_demand_nm
    );
    assert!(mpc.summary.peak_torque_nm.iter().all(|&w| w <= 3.75));
    assert_eq!(mpc.summary.saturated_fraction, 0.0);
    // It planned all the way (a plan per 4 ticks) and never fell back.
    assert_eq!(counters.solve_failures, 0);
    assert_eq!(counters.fallback_ticks, 0);
    assert!(t(&mpc) < t(&lqr), "mpc {} s, lqr {} s", t(&mpc), t(&lqr));
    assert!(t(&mpc) < t(&siso), "mpc {} s, siso {} s", t(&mpc), t(&siso));
}

/// Under the thesis's noise (complementary filter) the estimate moves the
/// problem between plans. The in-tick planner (50 iterations at most, 13 a
/// tick) once gave up 20 of the move's 500 plans and arrived at 4.77 s:
/// warm starts pushed their cones' pairs to a fixed complementarity of 1e-4,
/// which blocked the steps where the multipliers are large, and took up to
/// 60 iterations. With the complementarity relative to the plan's cost
/// (`riccati_ipm`'s `WARM_GAP_SHARE`) no plan is given up and the move
/// arrives in 3.755 s (README: 3.75 s; `bbr sim --scenario move --controller mpc --noise
/// thesis`; clarabel's plans on the planner thread, `[mpc] solver =
/// "clarabel"`, `planner = "thread"`: 4.34 s).
#[test]
fn under_the_thesis_noise_the_in_tick_planner_gives_up_no_plan() {
    let config = Config::load_or_embedded(None).unwrap();
    let mpc = run_move_with(
        &config,
        ControllerKind::Mpc,
        EstimatorKind::Complementary,
        SensorProfile::thesis(),
        "thesis",
    );
    let counters = mpc.summary.mpc.unwrap();
    let arrival_s = mpc
        .summary
        .position_settling_time_s
        .unwrap_or(f64::INFINITY);
    println!(
        "move under the thesis noise: arrival {arrival_s:.3} s, {} plans, {} capped, {} failed, \
         {} fallback ticks, peak true tilt {:.2} deg",
        counters.plans,
        counters.capped_solves,
        counters.solve_failures,
        counters.fallback_ticks,
        mpc.peak_tilt_deg
    );
    assert!(!mpc.summary.fell);
    // None of the 500 is given up (20 with a fixed warm complementarity).
    assert_eq!(counters.capped_solves, 0);
    assert_eq!(counters.solve_failures, 0);
    assert_eq!(counters.fallback_ticks, 0);
    assert!(arrival_s < 4.2, "arrival {arrival_s} s");
    // README, "The MPC" (pinned from bbr, seed 1: no independent reference
    // for a noisy run): arrives in 3.755 s (on a 5 ms tick; README rounds
    // it to 3.75 s), the true tilt reaches 9.74°.
    assert_eq!(format!("{arrival_s:.3}"), "3.755");
    assert_eq!(format!("{:.2}", mpc.peak_tilt_deg), "9.74");
}

/// README, "The MPC": under the same noise clarabel's plans (planner
/// thread, made in their tick on the simulated clock) arrive in 4.34 s,
/// and the SISO cascade (the implementable one, with its position
/// integral) in 8.86 s, a wheel at its limit in 0.1% of the ticks. Pinned
/// from bbr, seed 1.
#[test]
fn under_the_thesis_noise_clarabel_and_the_siso_cascade_arrive() {
    let mut config = Config::load_or_embedded(None).unwrap();
    config.mpc.solver = bbr_core::mpc::MpcSolverKind::Clarabel;
    config.mpc.planner = bbr_robot::mpc::MpcPlacement::Thread;
    let clarabel = run_move_with(
        &config,
        ControllerKind::Mpc,
        EstimatorKind::Complementary,
        SensorProfile::thesis(),
        "thesis",
    );
    let arrival_s = clarabel.summary.position_settling_time_s;
    println!("clarabel under the thesis noise: arrival {arrival_s:?} s");
    assert_eq!(
        arrival_s.map(|t| format!("{t:.2}")).as_deref(),
        Some("4.34")
    );
    let siso = run_move_with(
        &Config::load_or_embedded(None).unwrap(),
        ControllerKind::Siso,
        EstimatorKind::Complementary,
        SensorProfile::thesis(),
        "thesis",
    );
    let error_m = siso.summary.position_error_m.unwrap();
    println!(
        "SISO under the thesis noise: settling {:?}, {error_m:.4} m off, saturated {:.4}",
        siso.summary.position_settling_time_s, siso.summary.saturated_fraction
    );
    assert!(!siso.summary.fell);
    assert!(error_m < 0.079, "{error_m} m: beyond 2.5% of the move");
    assert_eq!(
        siso.summary
            .position_settling_time_s
            .map(|t| format!("{t:.2}"))
            .as_deref(),
        Some("8.86")
    );
    assert_eq!(
        format!("{:.1}", siso.summary.saturated_fraction * 100.0),
        "0.1"
    );
}

/// README, "The MPC": with a 2 s horizon (`horizon_steps = 100`) the move
/// arrives at 3.915 s without noise with bbr's solver (in the tick) and at
/// 3.910 s with clarabel's (on the thread): later than the 1 s horizon's
/// 3.84 s (issue 18's "no later with a 2 s horizon" is not met), with a
/// lower cost over the run. Pinned from bbr (arrivals fall on the 5 ms
/// ticks).
#[test]
fn a_two_second_horizon_arrives_at_3_91_s_with_either_solver() {
    let mut arrivals = Vec::new();
    let mut costs = Vec::new();
    for (solver, planner) in [
        (
            bbr_core::mpc::MpcSolverKind::Riccati,
            bbr_robot::mpc::MpcPlacement::Tick,
        ),
        (
            bbr_core::mpc::MpcSolverKind::Clarabel,
            bbr_robot::mpc::MpcPlacement::Thread,
        ),
    ] {
        let mut config = Config::load_or_embedded(None).unwrap();
        config.mpc.horizon_steps = 100;
        config.mpc.solver = solver;
        config.mpc.planner = planner;
        let r = run_move(&config, ControllerKind::Mpc);
        let t = r.summary.position_settling_time_s.unwrap();
        println!(
            "{solver:?}, 2 s horizon: arrival {t:.3} s, closed-loop cost {:.2}",
            r.closed_loop_cost
        );
        arrivals.push(format!("{t:.3}"));
        costs.push(r.closed_loop_cost);
    }
    assert_eq!(arrivals, ["3.915", "3.910"]);
    // By the cost every plan minimizes, summed over the run, the 2 s
    // horizon does 9% better than the 1 s one: it is the better controller
    // of that cost and arrives later, so the arrival time is not what the
    // longer horizon improves. README's figures (pinned from bbr; no other
    // reference): 1 s 3.21, 2 s 2.92 (clarabel's plans 2.93).
    let one_second = run_move(
        &Config::load_or_embedded(None).unwrap(),
        ControllerKind::Mpc,
    );
    println!(
        "1 s horizon: arrival {:.3} s, closed-loop cost {:.2}",
        one_second.summary.position_settling_time_s.unwrap(),
        one_second.closed_loop_cost
    );
    assert!(costs[0] < one_second.closed_loop_cost);
    assert_eq!(format!("{:.2}", one_second.closed_loop_cost), "3.21");
    assert_eq!(format!("{:.2}", costs[0]), "2.92");
    assert_eq!(format!("{:.2}", costs[1]), "2.93");
}
