//! The MPC's solve time on the planner thread (`[mpc] planner = "thread"`
//! with `solver = "clarabel"`, at the configured horizon: 50 steps of
//! 20 ms). The setup makes 1000 plans along the move from (0, 0) to (3, 1),
//! each from the previous plan's first step (the nominal closed loop), and
//! prints their median, p99 and max; criterion then times the plan from the
//! move's hardest point (accelerating on its limits). The default planner
//! (`planner = "tick"`, the Riccati solver a few iterations a tick) is timed
//! by `crates/core/benches/mpc_solvers.rs`.

use bbr_core::control::StateVector;
use bbr_core::mpc::{MpcPlanner, MpcSolverKind, PLANAR_STATES, ReferencePreview};
use bbr_daemon::config::Config;
use bbr_plant::{BallBot, Kinematics};
use bbr_robot::mpc::{MpcConfig, MpcPlacement, planner_for};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Instant;

fn preview(scenario: &Scenario, t_s: f64, n: usize, step_s: f64) -> ReferencePreview {
    ReferencePreview::from_fn(n, |k| {
        let r = scenario.reference(t_s + (k + 1) as f64 * step_s);
        ([r.state[0], r.state[1]], [r.state[5], r.state[6]])
    })
}

fn mpc(c: &mut Criterion) {
    let Ok(config) = Config::load_or_embedded(None) else {
        return;
    };
    let Ok(params) = config.robot_params() else {
        return;
    };
    let model = BallBot::new(params.model, Kinematics::Physical);
    let on_thread = MpcConfig {
        solver: MpcSolverKind::Clarabel,
        planner: MpcPlacement::Thread,
        ..config.mpc.clone()
    };
    let Ok(mut planner): Result<MpcPlanner, _> = planner_for(&model, &on_thread) else {
        return;
    };
    let Ok(limits) = config.reference.limits() else {
        return;
    };
    let Ok(scenario) = Scenario::new(ScenarioKind::Move, None, None, None, &limits) else {
        return;
    };
    let (n, step) = (config.mpc.horizon_steps, config.mpc.step_s);
    let mut times_ns = Vec::with_capacity(1000);
    let mut hardest = (StateVector::zeros(), 0.0);
    let mut iterations = Vec::with_capacity(1000);
    let plans_per_move = (scenario.duration_s / step) as usize;
    let mut x = StateVector::zeros();
    let mut failures = 0;
    for i in 0..1000 {
        let k = i % plans_per_move;
        if k == 0 {
            x = StateVector::zeros();
        }
        let t = k as f64 * step;
        let p = preview(&scenario, t, n, step);
        let start = Instant::now();
        let plan = planner.solve(t, &x, &p);
        times_ns.push(start.elapsed().as_nanos() as u64);
        match plan {
            Ok(plan) => {
                iterations.push(plan.iterations);
                if (t - 0.4).abs() < 0.5 * step {
                    hardest = (x, t);
                }
                for (j, &s) in PLANAR_STATES.iter().enumerate() {
                    x[s] = plan.states[1][j];
                }
            }
            Err(_) => failures += 1,
        }
    }
    times_ns.sort_unstable();
    iterations.sort_unstable();
    let pct = |q: f64| times_ns[((times_ns.len() - 1) as f64 * q).round() as usize] as f64 * 1e-3;
    println!(
        "mpc solve, horizon {n} x {:.0} ms, 1000 plans along the move: median {:.0} us, \
         p99 {:.0} us, max {:.0} us; iterations median {}, max {}; {failures} failed",
        step * 1e3,
        pct(0.5),
        pct(0.99),
        pct(1.0),
        iterations.get(iterations.len() / 2).copied().unwrap_or(0),
        iterations.last().copied().unwrap_or(0),
    );
    let (x0, t0) = hardest;
    let p = preview(&scenario, t0, n, step);
    c.bench_function("mpc_solve_horizon_50", |b| {
        b.iter(|| black_box(planner.solve(t0, black_box(&x0), &p)))
    });
}

criterion_group!(benches, mpc);
criterion_main!(benches);
