//! The model-predictive planner (issue 9): its QP honours the tilt, speed and
//! wheel-torque limits; with no inequality active its inputs are the optimum
//! of the equality-constrained problem (dynamics and terminal set), computed
//! here independently (condensed KKT equations, the terminal weight by a
//! plain Riccati iteration, the ZOH by nalgebra's matrix exponential); and a
//! previewed move makes it lean before the reference moves.

mod mpc_common;

use bbr_core::mpc::{
    MAX_HORIZON, MpcModel, MpcPlanner, MpcSettings, MpcSettingsError, MpcSolverKind, PLANAR_STATES,
    Plan, ReferencePreview,
};
use mpc_common::{decoupling, model};
use nalgebra::{DMatrix, DVector, SMatrix};

const SOLVERS: [MpcSolverKind; 2] = [MpcSolverKind::Riccati, MpcSolverKind::Clarabel];

fn tilt(x: &[f64; 8]) -> f64 {
    x[2].hypot(x[3])
}

fn speed(x: &[f64; 8]) -> f64 {
    x[4].hypot(x[5])
}

#[test]
fn the_plan_honours_its_limits_on_a_big_step() {
    for solver in SOLVERS {
        the_plan_honours_its_limits_on_a_big_step_with(solver);
    }
}

fn the_plan_honours_its_limits_on_a_big_step_with(solver: MpcSolverKind) {
    let settings = MpcSettings::builder().solver(solver).build().unwrap();
    let mut planner = MpcPlanner::new(&model(), &settings).unwrap();
    let n = settings.horizon_steps;
    // A 3.16 m step of the set point: every limit would be broken without them.
    let preview = ReferencePreview::hold(n, [3.0, 1.0]);
    let mut x = SMatrix::<f64, 10, 1>::zeros();
    let m = decoupling();
    let tol = 1e-6;
    let (mut peak_tilt, mut peak_speed, mut peak_w) = (0.0f64, 0.0f64, 0.0f64);
    // Plan, follow the plan's first step (the model), plan again: the limits
    // hold in every plan along the way, from rest to full speed.
    for step in 0..60 {
        let plan = planner
            .solve(step as f64 * settings.step_s, &x, &preview)
            .unwrap_or_else(|e| panic!("step {step}: {e} at {x}"));
        for k in 1..=plan.len {
            peak_tilt = peak_tilt.max(tilt(&plan.states[k]));
            peak_speed = peak_speed.max(speed(&plan.states[k]));
        }
        peak_w = peak_w.max(plan.peak_wheel_torque_nm(&m));
        for (j, &i) in PLANAR_STATES.iter().enumerate() {
            x[i] = plan.states[1][j];
        }
    }
    let (tl, vl, wl) = (
        settings.tilt_limit_rad,
        settings.speed_limit_m_s,
        settings.planned_torque_limit_nm(),
    );
    println!(
        "{solver:?}, big step: peak planned tilt {:.3} deg (limit {:.1}), speed {:.4} m/s (limit {vl}), \
         wheel torque {:.4} N m (limit {wl})",
        peak_tilt.to_degrees(),
        tl.to_degrees(),
        peak_speed,
        peak_w
    );
    assert!(peak_tilt <= tl + tol, "tilt {peak_tilt}");
    assert!(peak_speed <= vl + tol, "speed {peak_speed}");
    assert!(peak_w <= wl + tol, "wheel torque {peak_w}");
    // The limits bind: the step asks for more than they allow.
    assert!(peak_speed > 0.99 * vl, "speed {peak_speed}");
    assert!(
        peak_w > 0.99 * wl || peak_tilt > 0.99 * tl,
        "tilt {peak_tilt}, torque {peak_w}"
    );
}

/// The ZOH of the planar model, from the exponential of [[A, B], [0, 0]] T.
fn planar_zoh(model: &MpcModel, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut big = DMatrix::<f64>::zeros(10, 10);
    for (i, &si) in PLANAR_STATES.iter().enumerate() {
        for (j, &sj) in PLANAR_STATES.iter().enumerate() {
            big[(i, j)] = model.a[(si, sj)] * dt;
        }
        for j in 0..2 {
            big[(i, 8 + j)] = model.b_virtual[(si, j)] * dt;
        }
    }
    let e = big.exp();
    (
        e.view((0, 0), (8, 8)).into_owned(),
        e.view((0, 8), (8, 2)).into_owned(),
    )
}

/// The DARE's solution by iterating the Riccati recursion to convergence.
fn riccati_iteration(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: f64) -> DMatrix<f64> {
    let mut p = q.clone();
    for _ in 0..200_000 {
        let bt_p = b.transpose() * &p;
        let s = DMatrix::<f64>::identity(2, 2) * r + &bt_p * b;
        let k = s.try_inverse().unwrap() * &bt_p * a;
        let next = q + a.transpose() * &p * a - a.transpose() * &p * b * &k;
        let next = (&next + next.transpose()) * 0.5;
        let d = (&next - &p).amax();
        p = next;
        if d < 1e-13 * p.amax() {
            break;
        }
    }
    p
}

#[test]
fn with_no_active_limit_the_inputs_are_the_unconstrained_optimum() {
    for solver in SOLVERS {
        with_no_active_limit_the_inputs_are_the_unconstrained_optimum_with(solver);
    }
}

fn with_no_active_limit_the_inputs_are_the_unconstrained_optimum_with(solver: MpcSolverKind) {
    let settings = MpcSettings::builder()
        .solver(solver)
        .tolerance(1e-11)
        .build()
        .unwrap();
    let model = model();
    let mut planner = MpcPlanner::new(&model, &settings).unwrap();
    let n = settings.horizon_steps;
    // A small move along a ramp and an off-rest start: nothing near a limit.
    let preview = ReferencePreview::from_fn(n, |k| {
        let t = (k + 1) as f64 * settings.step_s;
        ([0.05 * t, -0.03 * t], [0.05, -0.03])
    });
    let mut x0 = SMatrix::<f64, 10, 1>::zeros();
    x0[0] = 0.01;
    x0[3] = 0.5f64.to_radians();
    x0[7] = -0.02;
    let plan = planner.solve(0.0, &x0, &preview).unwrap();

    // The condensed problem: X = Φ x0 + Γ U, J = (X − R)ᵀ Q̄ (X − R) + Uᵀ R̄ U.
    let (ad, bd) = planar_zoh(&model, settings.step_s);
    let w = settings.weights;
    let qd = DVector::from_vec(vec![
        w.position_m.powi(-2),
        w.position_m.powi(-2),
        w.tilt_rad.powi(-2),
        w.tilt_rad.powi(-2),
        w.velocity_m_s.powi(-2),
        w.velocity_m_s.powi(-2),
        w.tilt_rate_rad_s.powi(-2),
        w.tilt_rate_rad_s.powi(-2),
    ]);
    let q = DMatrix::from_diagonal(&qd);
    let r = w.torque_nm.powi(-2);
    let p_term = riccati_iteration(&ad, &bd, &q, r);
    let mut phi = DMatrix::<f64>::zeros(8 * n, 8);
    let mut gamma = DMatrix::<f64>::zeros(8 * n, 2 * n);
    let mut ak = DMatrix::<f64>::identity(8, 8);
    for k in 0..n {
        ak = &ad * ak;
        phi.view_mut((8 * k, 0), (8, 8)).copy_from(&ak);
        // x_{k+1} = Σ_{j ≤ k} A^{k−j} B u_j
        let mut apow = DMatrix::<f64>::identity(8, 8);
        for j in (0..=k).rev() {
            gamma
                .view_mut((8 * k, 2 * j), (8, 2))
                .copy_from(&(&apow * &bd));
            apow = &ad * apow;
        }
    }
    let mut qbar = DMatrix::<f64>::zeros(8 * n, 8 * n);
    for k in 0..n {
        let blk = if k + 1 == n { &p_term } else { &q };
        qbar.view_mut((8 * k, 8 * k), (8, 8)).copy_from(blk);
    }
    let mut rref = DVector::<f64>::zeros(8 * n);
    for k in 0..n {
        let p = preview.position_m[k];
        let v = preview.velocity_m_s[k];
        rref[8 * k] = p[0];
        rref[8 * k + 1] = p[1];
        rref[8 * k + 4] = v[0];
        rref[8 * k + 5] = v[1];
    }
    let x0p = DVector::from_iterator(8, PLANAR_STATES.iter().map(|&i| x0[i]));
    let h = gamma.transpose() * &qbar * &gamma + DMatrix::<f64>::identity(2 * n, 2 * n) * r;
    let g = gamma.transpose() * &qbar * (&phi * &x0p - &rref);
    // The terminal set ψ_N = 0, ψ̇_N = 0 is an equality, always active: the
    // KKT system [[H, Cᵀ], [C, 0]] (U, λ) = (−g, −C_x Φ_N x0).
    let terminal = [2usize, 3, 6, 7];
    let mut kkt = DMatrix::<f64>::zeros(2 * n + 4, 2 * n + 4);
    let mut rhs = DVector::<f64>::zeros(2 * n + 4);
    kkt.view_mut((0, 0), (2 * n, 2 * n)).copy_from(&h);
    rhs.rows_mut(0, 2 * n).copy_from(&(-g));
    let phi_x0 = &phi * &x0p;
    for (o, &i) in terminal.iter().enumerate() {
        let r = 8 * (n - 1) + i;
        for j in 0..2 * n {
            kkt[(2 * n + o, j)] = gamma[(r, j)];
            kkt[(j, 2 * n + o)] = gamma[(r, j)];
        }
        rhs[2 * n + o] = -phi_x0[r];
    }
    let sol = kkt.lu().solve(&rhs).unwrap();
    let u = sol.rows(0, 2 * n).into_owned();

    let du0 = (plan.inputs_nm[0][0] - u[0])
        .abs()
        .max((plan.inputs_nm[0][1] - u[1]).abs());
    let mut du_all = 0.0f64;
    for k in 0..n {
        for j in 0..2 {
            du_all = du_all.max((plan.inputs_nm[k][j] - u[2 * k + j]).abs());
        }
    }
    let m = decoupling();
    println!(
        "{solver:?}, no inequality active: u0 = ({:.6}, {:.6}) N m, KKT equations ({:.6}, {:.6}); \
         |Δu0| {du0:.2e}, max |Δu| {du_all:.2e}; peak tilt {:.3} deg, wheel torque {:.3} N m",
        plan.inputs_nm[0][0],
        plan.inputs_nm[0][1],
        u[0],
        u[1],
        plan.states[..=n]
            .iter()
            .map(tilt)
            .fold(0.0, f64::max)
            .to_degrees(),
        plan.peak_wheel_torque_nm(&m)
    );
    assert!(u[0].abs() + u[1].abs() > 1e-2, "a trivial case: u0 = {u}");
    assert!(du0 < 1e-6, "|Δu0| = {du0:e}");
    assert!(du_all < 1e-5, "max |Δu| = {du_all:e}");
}

/// Reference: at rest at 0 until `t_move`, then accelerating at 0.8 m/s² along +x.
fn delayed_move(n: usize, step_s: f64, t_move: f64) -> ReferencePreview {
    ReferencePreview::from_fn(n, |k| {
        let t = ((k + 1) as f64 * step_s - t_move).max(0.0);
        ([0.4 * t * t, 0.0], [0.8 * t, 0.0])
    })
}

fn lean_before(plan: &Plan, t_s: f64) -> (f64, f64) {
    let mut lean = 0.0f64;
    let mut back = 0.0f64;
    for k in 0..=plan.len {
        if plan.t0_s + k as f64 * plan.step_s < t_s {
            lean = lean.max(plan.states[k][3]);
            back = back.min(plan.states[k][0]);
        }
    }
    (lean, back)
}

#[test]
fn a_previewed_move_makes_it_lean_before_the_reference_moves() {
    for solver in SOLVERS {
        a_previewed_move_makes_it_lean_before_the_reference_moves_with(solver);
    }
}

fn a_previewed_move_makes_it_lean_before_the_reference_moves_with(solver: MpcSolverKind) {
    let settings = MpcSettings::builder().solver(solver).build().unwrap();
    let mut planner = MpcPlanner::new(&model(), &settings).unwrap();
    let n = settings.horizon_steps;
    let t_move = 0.4;
    let x0 = SMatrix::<f64, 10, 1>::zeros();
    let plan = planner
        .solve(0.0, &x0, &delayed_move(n, settings.step_s, t_move))
        .unwrap();
    let (lean, back) = lean_before(&plan, t_move);
    let still = planner
        .solve(0.0, &x0, &ReferencePreview::hold(n, [0.0, 0.0]))
        .unwrap();
    let (lean_still, _) = lean_before(&still, t_move);
    println!(
        "{solver:?}, preview: before the reference moves at {t_move} s the plan leans {:.2} deg towards +x \
         (ψy > 0 accelerates +x) and the ball first backs off {:.1} mm (the non-minimum-phase \
         zero); without the preview it leans {:.1e} deg",
        lean.to_degrees(),
        -back * 1e3,
        lean_still.to_degrees()
    );
    assert!(lean > 0.5f64.to_radians(), "lean {lean} rad");
    assert!(back < -1e-3, "no back-off: {back} m");
    // README, "Model-predictive position control": 4.4° and 28 mm of
    // back-off ahead of a move that starts 0.4 s later (pinned from bbr's
    // two solvers, which agree).
    assert_eq!(format!("{:.1}", lean.to_degrees()), "4.4");
    assert_eq!(format!("{:.0}", -back * 1e3), "28");
    assert!(lean_still.abs() < 1e-6, "{lean_still}");
}

#[test]
fn settings_errors_name_the_field() {
    let e = MpcSettings::builder()
        .horizon_steps(MAX_HORIZON + 1)
        .build()
        .unwrap_err();
    assert_eq!(e.field, "horizon_steps");
    let e = MpcSettings::builder().step_s(0.0).build().unwrap_err();
    assert_eq!(e.field, "step_s");
    let e = MpcSettings::builder()
        .torque_margin_nm(4.0)
        .build()
        .unwrap_err();
    assert!(matches!(
        e,
        MpcSettingsError {
            field: "torque_margin_nm",
            ..
        }
    ));
    assert!(e.to_string().contains("torque_margin_nm"));
    let bad = MpcModel {
        a: SMatrix::<f64, 10, 10>::from_element(f64::NAN),
        ..model()
    };
    assert!(MpcPlanner::new(&bad, &MpcSettings::default()).is_err());
}

#[test]
fn the_solver_is_chosen_by_its_lowercase_name() {
    let kind = |s: &str| serde_json::from_str::<MpcSolverKind>(s);
    assert_eq!(kind("\"riccati\"").unwrap(), MpcSolverKind::Riccati);
    assert_eq!(kind("\"clarabel\"").unwrap(), MpcSolverKind::Clarabel);
    assert!(kind("\"Clarabel\"").is_err());
    // The Riccati solver by default: allocation-free, and a plan can be
    // spread over ticks (the loop's `planner = "tick"`), which clarabel's
    // cannot. Its plans agree with clarabel's to 4e-7 in the cost
    // (tests/mpc_agreement.rs) and give the same move (crates/daemon/tests/
    // mpc_move.rs), though not yet to 1e-6 in the first input.
    assert_eq!(MpcSettings::default().solver, MpcSolverKind::Riccati);
    let planner = MpcPlanner::new(
        &model(),
        &MpcSettings::builder()
            .solver(MpcSolverKind::Riccati)
            .build()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(planner.solver(), MpcSolverKind::Riccati);
}

#[test]
fn a_solve_stopped_by_the_iteration_cap_is_an_error_and_counted() {
    for solver in SOLVERS {
        let settings = MpcSettings::builder()
            .solver(solver)
            .max_iterations(2)
            .build()
            .unwrap();
        let mut planner = MpcPlanner::new(&model(), &settings).unwrap();
        let n = settings.horizon_steps;
        let x0 = SMatrix::<f64, 10, 1>::zeros();
        let e = planner
            .solve(0.0, &x0, &ReferencePreview::hold(n, [3.0, 1.0]))
            .unwrap_err();
        assert!(e.is_capped(), "{solver:?}: {e}");
        assert!(
            matches!(e, bbr_core::mpc::MpcError::Capped { iterations: 2 }),
            "{solver:?}: {e:?}"
        );
        let c = planner.counts();
        assert_eq!((c.solved, c.capped, c.failed), (0, 1, 0), "{solver:?}");
        // With the default cap the same plan is made.
        let mut planner = MpcPlanner::new(
            &model(),
            &MpcSettings::builder().solver(solver).build().unwrap(),
        )
        .unwrap();
        assert!(
            planner
                .solve(0.0, &x0, &ReferencePreview::hold(n, [3.0, 1.0]))
                .is_ok()
        );
    }
}
