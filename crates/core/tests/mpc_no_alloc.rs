//! The Riccati solver allocates nothing in a solve (issue 18): a counting
//! global allocator over the plans of the move to (3, 1) with pushes and a
//! start outside the bounds, cold and warm started, after the planner's
//! construction.

mod alloc_common;
mod mpc_common;

#[global_allocator]
static A: alloc_common::Counting = alloc_common::Counting;

use bbr_core::control::StateVector;
use bbr_core::mpc::{MpcPlanner, MpcSettings, MpcSolverKind, ReferencePreview};
use mpc_common::{model, thousand_plans};

#[test]
fn a_riccati_solve_allocates_nothing() {
    let clarabel_for = |horizon_steps| {
        MpcPlanner::new(
            &model(),
            &MpcSettings::builder()
                .solver(MpcSolverKind::Clarabel)
                .time_limit_s(f64::INFINITY)
                .horizon_steps(horizon_steps)
                .build()
                .unwrap(),
        )
        .unwrap()
    };
    for horizon_steps in [50, 100] {
        // The problems, generated (allocating) beforehand.
        let inputs = thousand_plans(&mut clarabel_for(horizon_steps));
        let settings = MpcSettings::builder()
            .solver(MpcSolverKind::Riccati)
            .horizon_steps(horizon_steps)
            .build()
            .unwrap();
        let mut planner = MpcPlanner::new(&model(), &settings).unwrap();
        let mut calls = 0u64;
        let mut solved = 0;
        let mut worst_iterations = 0;
        for input in &inputs {
            let plan = alloc_common::counted(&mut calls, || {
                planner.solve(input.t0_s, &input.x0, &input.preview)
            });
            if let Ok(plan) = plan {
                solved += 1;
                worst_iterations = worst_iterations.max(plan.iterations);
            }
        }
        println!(
            "N = {horizon_steps}: {} solves ({solved} solved, {} capped, at most \
             {worst_iterations} iterations), {calls} allocator calls",
            inputs.len(),
            planner.counts().capped
        );
        assert_eq!(solved, inputs.len());
        assert_eq!(calls, 0, "N = {horizon_steps}: {calls} allocator calls");
    }
    // The counter counts: a solve by clarabel allocates.
    let mut clarabel = clarabel_for(50);
    let x0 = StateVector::zeros();
    let preview = ReferencePreview::hold(50, [3.0, 1.0]);
    let mut calls = 0u64;
    let _ = alloc_common::counted(&mut calls, || clarabel.solve(0.0, &x0, &preview));
    assert!(calls > 0);
}
