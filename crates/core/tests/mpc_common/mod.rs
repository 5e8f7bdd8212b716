//! The robot's planar model for the MPC's tests and benchmarks, and the
//! closed-loop runs that generate their plans: the move from (0, 0) to
//! (3, 1) with pushes, and starts outside the bounds.

#![allow(dead_code)] // each test file uses what it needs

use bbr_core::control::StateVector;
use bbr_core::mpc::{MpcModel, MpcPlanner, PLANAR_STATES, Plan, ReferencePreview};
use bbr_core::reference::{PlanarMotionProfile, ReferenceLimits};
use nalgebra::{Matrix3, SMatrix};

/// The decoupling matrix (wheel torques = M (τx, τy, τz)) of wheels at
/// β = 0°, ±120° with the contact angle α = 45° (`bbr_plant::torque`).
pub fn decoupling() -> Matrix3<f64> {
    let (sa, ca) = 45f64.to_radians().sin_cos();
    let b = [0.0, 120f64.to_radians(), -120f64.to_radians()];
    Matrix3::from_fn(|i, j| match j {
        0 => 2.0 * b[i].cos() / (3.0 * ca),
        1 => 2.0 * b[i].sin() / (3.0 * ca),
        _ => -1.0 / (3.0 * sa),
    })
}

/// The physical model's linearization at the thesis's parameters, as
/// `bbr model linearize` prints it (four decimals).
pub fn model() -> MpcModel {
    let mut a = SMatrix::<f64, 10, 10>::zeros();
    for i in 0..5 {
        a[(i, i + 5)] = 1.0;
    }
    a[(5, 3)] = -6.3082;
    a[(6, 2)] = -6.3082;
    a[(7, 2)] = 25.6194;
    a[(8, 3)] = 25.6194;
    let mut b = SMatrix::<f64, 10, 3>::zeros();
    let rows = [
        [0.0, -1.4635, 1.4635],
        [1.6899, -0.8449, -0.8449],
        [-3.2941, 1.6471, 1.6471],
        [0.0, 2.8528, -2.8528],
        [-18.7437, -18.7437, -18.7437],
    ];
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            b[(5 + r, c)] = *v;
        }
    }
    let m = decoupling();
    let mut b_virtual = b * m;
    // Rounded to four decimals, B·M keeps a 1e-4 trace of τz in the planes
    // (the exact model has none): dropped.
    for i in 0..9 {
        b_virtual[(i, 2)] = 0.0;
    }
    MpcModel {
        a,
        b_virtual,
        wheel_from_virtual: m,
    }
}

/// One plan's problem: the time, the estimate, the preview.
#[derive(Debug, Clone, Copy)]
pub struct PlanInput {
    pub t0_s: f64,
    pub x0: StateVector,
    pub preview: ReferencePreview,
}

/// The move's reference (the default profile limits: 1 m/s, 4 m/s²) from
/// (0, 0) to (3, 1), starting at t = 0.
pub fn move_profile() -> PlanarMotionProfile {
    let limits = ReferenceLimits::builder().build().unwrap();
    PlanarMotionProfile::plan([0.0, 0.0], [3.0, 1.0], &limits).unwrap()
}

/// The preview of `profile` at `t_s`: sample k at t + (k + 1)·step.
pub fn preview(profile: &PlanarMotionProfile, t_s: f64, n: usize, step_s: f64) -> ReferencePreview {
    ReferencePreview::from_fn(n, |k| {
        let r = profile.sample(t_s + (k + 1) as f64 * step_s);
        (
            [r[0].position_m, r[1].position_m],
            [r[0].velocity_m_s, r[1].velocity_m_s],
        )
    })
}

/// A push: a kick to the ball's velocity and the body's tilt rate, planar
/// order (ẋ, ẏ [m/s], ψ̇x, ψ̇y [rad/s]).
#[derive(Debug, Clone, Copy)]
pub struct Push {
    pub plan: usize,
    pub kick: [f64; 4],
}

/// The `plans` problems of a closed loop on the planner's own model: each
/// plan starts from the previous plan's x₁ (the nominal loop), along the
/// move to (3, 1), from `start` (10 states), with `pushes` added to the
/// state before their plan. `planner` makes the plans that advance the
/// loop; each input is handed to `each` with the plan it gave.
pub fn closed_loop(
    planner: &mut MpcPlanner,
    plans: usize,
    start: StateVector,
    pushes: &[Push],
    mut each: impl FnMut(&PlanInput, &Plan),
) {
    let settings = *planner.settings();
    let (n, step) = (settings.horizon_steps, settings.step_s);
    let profile = move_profile();
    let mut x = start;
    for i in 0..plans {
        for p in pushes.iter().filter(|p| p.plan == i) {
            x[5] += p.kick[0];
            x[6] += p.kick[1];
            x[7] += p.kick[2];
            x[8] += p.kick[3];
        }
        let t = i as f64 * step;
        let input = PlanInput {
            t0_s: t,
            x0: x,
            preview: preview(&profile, t, n, step),
        };
        let plan = planner
            .solve(input.t0_s, &input.x0, &input.preview)
            .unwrap_or_else(|e| panic!("plan {i} at {t} s: {e} from {x}"));
        each(&input, &plan);
        for (j, &s) in PLANAR_STATES.iter().enumerate() {
            x[s] = plan.states[1][j];
        }
    }
}

/// The agreement test's and the benchmark's 1000 plans: 500 along the move
/// to (3, 1) from rest with two pushes (one at speed, one at rest), and
/// 500 along the same move from a start outside the tilt and speed bounds
/// with a push; generated with `planner` (clarabel for a reference).
pub fn thousand_plans(planner: &mut MpcPlanner) -> Vec<PlanInput> {
    let mut out = Vec::with_capacity(1000);
    let pushes = [
        // Mid-move, at full speed: towards the side and tipping the body.
        Push {
            plan: 60,
            kick: [0.0, 0.4, -1.0, 0.0],
        },
        // At rest at the goal.
        Push {
            plan: 300,
            kick: [-0.5, 0.3, 0.5, 0.8],
        },
    ];
    closed_loop(planner, 500, StateVector::zeros(), &pushes, |i, _| {
        out.push(*i)
    });
    planner.reset_warm_start();
    // Outside the bounds: tilted 12° (the bound is 10°) and rolling at
    // 1.2 m/s (the bound 1 m/s) away from the goal.
    let mut start = StateVector::zeros();
    start[3] = -12f64.to_radians();
    start[5] = -1.2;
    let pushes = [Push {
        plan: 150,
        kick: [0.3, -0.3, 0.0, -0.8],
    }];
    closed_loop(planner, 500, start, &pushes, |i, _| {
        out.push(PlanInput {
            t0_s: i.t0_s + 100.0,
            ..*i
        })
    });
    out
}
