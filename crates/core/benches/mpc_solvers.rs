//! One plan of the MPC by each solver (issue 18): the Riccati interior-point
//! method beside clarabel on the same 1000 plans (the move to (3, 1) with
//! pushes and a start outside the bounds, `tests/mpc_common`), in order, so
//! the Riccati solver is warm started from each previous plan as in the
//! loop; at the default horizon (50 steps of 20 ms) and at 2 s (100 steps).
//!
//! Criterion times whole passes over the 1000 plans; inside each pass every
//! plan is timed on its own, and the per-plan median, p99 and max over all
//! passes are printed beside criterion's figures.

#[path = "../tests/mpc_common/mod.rs"]
mod mpc_common;

use bbr_core::mpc::{MpcPlanner, MpcSettings, MpcSolverKind};
use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use mpc_common::{PlanInput, model, thousand_plans};
use std::cell::RefCell;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn planner(solver: MpcSolverKind, horizon_steps: usize) -> Option<MpcPlanner> {
    let settings = MpcSettings::builder()
        .solver(solver)
        .time_limit_s(f64::INFINITY)
        .horizon_steps(horizon_steps)
        .build()
        .ok()?;
    MpcPlanner::new(&model(), &settings).ok()
}

/// Per-plan solve times and iterations, pooled over the passes.
#[derive(Default)]
struct PerPlan {
    times_ns: Vec<u64>,
    iterations: Vec<u32>,
    failures: usize,
}

fn pct<T: Copy + Ord + Default>(v: &mut [T], q: f64) -> T {
    v.sort_unstable();
    v.get(((v.len().saturating_sub(1)) as f64 * q).round() as usize)
        .copied()
        .unwrap_or_default()
}

fn solvers(c: &mut Criterion) {
    for horizon_steps in [50usize, 100] {
        let Some(mut reference) = planner(MpcSolverKind::Clarabel, horizon_steps) else {
            return;
        };
        let inputs: Vec<PlanInput> = thousand_plans(&mut reference);
        let mut group = c.benchmark_group(format!("mpc_1000_plans_horizon_{horizon_steps}"));
        group
            .sample_size(10)
            .sampling_mode(SamplingMode::Flat)
            .warm_up_time(Duration::from_millis(100))
            .measurement_time(Duration::from_secs(1));
        let mut p99 = [0.0f64; 2];
        for (s, solver) in [MpcSolverKind::Riccati, MpcSolverKind::Clarabel]
            .into_iter()
            .enumerate()
        {
            let Some(mut planner) = planner(solver, horizon_steps) else {
                return;
            };
            let stats = RefCell::new(PerPlan::default());
            group.bench_function(format!("{solver:?}").to_lowercase(), |b| {
                b.iter_custom(|passes| {
                    let mut total = Duration::ZERO;
                    let mut st = stats.borrow_mut();
                    for _ in 0..passes {
                        for input in &inputs {
                            let start = Instant::now();
                            let plan = planner.solve(
                                black_box(input.t0_s),
                                black_box(&input.x0),
                                black_box(&input.preview),
                            );
                            let dt = start.elapsed();
                            total += dt;
                            st.times_ns.push(dt.as_nanos() as u64);
                            match plan {
                                Ok(p) => st.iterations.push(p.iterations),
                                Err(_) => st.failures += 1,
                            }
                        }
                    }
                    total
                })
            });
            let mut st = stats.into_inner();
            let us = |ns: u64| ns as f64 * 1e-3;
            let (median, p99_ns, max) = (
                pct(&mut st.times_ns, 0.5),
                pct(&mut st.times_ns, 0.99),
                pct(&mut st.times_ns, 1.0),
            );
            p99[s] = us(p99_ns);
            println!(
                "{solver:?}, horizon {horizon_steps} x 20 ms, per plan over {} solves ({} passes \
                 of the 1000 plans): median {:.1} us, p99 {:.1} us, max {:.1} us; iterations \
                 median {}, p99 {}, max {}; {} failed",
                st.times_ns.len(),
                st.times_ns.len() / inputs.len().max(1),
                us(median),
                p99[s],
                us(max),
                pct(&mut st.iterations, 0.5),
                pct(&mut st.iterations, 0.99),
                pct(&mut st.iterations, 1.0),
                st.failures,
            );
        }
        println!(
            "horizon {horizon_steps}: clarabel's p99 / riccati's p99 = {:.1}",
            p99[1] / p99[0]
        );
        group.finish();
    }
}

/// One tick's share of a plan with `[mpc] planner = "tick"` (the default:
/// at most 13 iterations a tick, a plan begun every fourth tick): each
/// tick's `begin` (on the plan's first tick) and `advance(13)` timed on its
/// own over the 1000 plans, as the 200 Hz loop runs them.
fn tick_share(c: &mut Criterion) {
    const ITERATIONS_PER_TICK: u32 = 13;
    let Some(mut reference) = planner(MpcSolverKind::Clarabel, 50) else {
        return;
    };
    let inputs: Vec<PlanInput> = thousand_plans(&mut reference);
    let Some(mut planner) = planner(MpcSolverKind::Riccati, 50) else {
        return;
    };
    let times = RefCell::new(Vec::<u64>::new());
    let mut group = c.benchmark_group("mpc_tick_share_horizon_50");
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(1));
    group.bench_function("riccati_13_iterations_a_tick", |b| {
        b.iter_custom(|passes| {
            let mut total = Duration::ZERO;
            let mut t = times.borrow_mut();
            for _ in 0..passes {
                for input in &inputs {
                    // The plan's first tick begins it; each tick's share
                    // has its own clock.
                    let mut start = Instant::now();
                    let mut done = planner
                        .begin(
                            black_box(input.t0_s),
                            black_box(&input.x0),
                            black_box(&input.preview),
                        )
                        .is_err();
                    loop {
                        if !done {
                            done = planner.advance(ITERATIONS_PER_TICK).is_some();
                        }
                        let dt = start.elapsed();
                        total += dt;
                        t.push(dt.as_nanos() as u64);
                        if done {
                            break;
                        }
                        start = Instant::now();
                    }
                }
            }
            total
        })
    });
    group.finish();
    let mut t = times.into_inner();
    let us = |ns: u64| ns as f64 * 1e-3;
    println!(
        "a tick's share of a plan (N = 50, {ITERATIONS_PER_TICK} iterations a tick) over {} \
         ticks that solved: median {:.1} us, p99 {:.1} us, max {:.1} us (the period: 5000 us)",
        t.len(),
        us(pct(&mut t, 0.5)),
        us(pct(&mut t, 0.99)),
        us(pct(&mut t, 1.0)),
    );
}

criterion_group!(benches, solvers, tick_share);
criterion_main!(benches);
