//! A plan spread over calls (the loop's `[mpc] planner = "tick"`: a few
//! solver iterations per tick) is the very plan one call gives, to the bit,
//! and spreading allocates nothing (issue 18: the plan made in the tick).

mod alloc_common;
mod mpc_common;

#[global_allocator]
static A: alloc_common::Counting = alloc_common::Counting;

use bbr_core::mpc::{MpcError, MpcPlanner, MpcSettings, MpcSolverKind, Plan};
use mpc_common::{model, thousand_plans};

fn riccati(max_iterations: u32) -> MpcPlanner {
    let settings = MpcSettings::builder()
        .solver(MpcSolverKind::Riccati)
        .max_iterations(max_iterations)
        .build()
        .unwrap();
    MpcPlanner::new(&model(), &settings).unwrap()
}

/// The plan of `input`, `budget` iterations per call; the calls it took.
fn spread(
    planner: &mut MpcPlanner,
    input: &mpc_common::PlanInput,
    budget: u32,
) -> (Result<Plan, MpcError>, u32) {
    planner
        .begin(input.t0_s, &input.x0, &input.preview)
        .unwrap();
    let mut calls = 0;
    loop {
        calls += 1;
        if let Some(result) = planner.advance(budget) {
            return (result, calls);
        }
        assert!(planner.is_solving());
    }
}

#[test]
fn a_plan_spread_over_calls_is_the_plan_made_at_once() {
    let clarabel = MpcSettings::builder()
        .solver(MpcSolverKind::Clarabel)
        .time_limit_s(f64::INFINITY)
        .build()
        .unwrap();
    let inputs = thousand_plans(&mut MpcPlanner::new(&model(), &clarabel).unwrap());
    let mut at_once = riccati(50);
    let mut by_three = riccati(50);
    let mut most_calls = 0;
    let mut allocations = 0u64;
    for (i, input) in inputs.iter().enumerate() {
        let whole = at_once
            .solve(input.t0_s, &input.x0, &input.preview)
            .unwrap_or_else(|e| panic!("plan {i}: {e}"));
        let (parts, calls) =
            alloc_common::counted(&mut allocations, || spread(&mut by_three, input, 3));
        let parts = parts.unwrap_or_else(|e| panic!("plan {i}, spread: {e}"));
        assert_eq!(parts.iterations, whole.iterations, "plan {i}");
        // Three iterations a call (a warm start given up for a cold one
        // takes a call's share too).
        let least = whole.iterations.div_ceil(3).max(1);
        assert!(
            (least..=least + 1).contains(&calls),
            "plan {i}: {calls} calls for {} iterations",
            whole.iterations
        );
        for k in 0..=whole.len {
            for j in 0..8 {
                assert_eq!(
                    parts.states[k][j].to_bits(),
                    whole.states[k][j].to_bits(),
                    "plan {i}, state {k}[{j}]"
                );
            }
        }
        for k in 0..whole.len {
            for j in 0..2 {
                assert_eq!(
                    parts.inputs_nm[k][j].to_bits(),
                    whole.inputs_nm[k][j].to_bits(),
                    "plan {i}, input {k}[{j}]"
                );
            }
        }
        most_calls = most_calls.max(calls);
    }
    println!("1000 plans, 3 iterations per call: at most {most_calls} calls a plan");
    assert!(
        most_calls > 1,
        "no plan needed a second call: nothing was spread"
    );
    assert_eq!(
        allocations, 0,
        "{allocations} allocator calls while spreading"
    );
}

#[test]
fn a_spread_plan_is_capped_at_its_iteration_limit_and_the_next_starts_cold() {
    let clarabel = MpcSettings::builder()
        .solver(MpcSolverKind::Clarabel)
        .time_limit_s(f64::INFINITY)
        .build()
        .unwrap();
    let inputs = thousand_plans(&mut MpcPlanner::new(&model(), &clarabel).unwrap());
    // The first plan (cold) takes more than 4 iterations.
    let mut planner = riccati(4);
    let (result, calls) = spread(&mut planner, &inputs[0], 1);
    assert!(
        matches!(result, Err(MpcError::Capped { iterations: 4 })),
        "{result:?}"
    );
    assert_eq!(
        calls, 4,
        "one iteration a call, the cap seen after the fourth"
    );
    assert_eq!(planner.counts().capped, 1);
    assert!(!planner.is_solving());
    // Nothing begun: advancing says so.
    assert!(matches!(planner.advance(1), Some(Err(_))));
}
