//! Issue 9, must-show 4: the loop keeps its period while the MPC's solver is
//! slowed down on purpose. The planner runs on its own thread
//! (`MpcThread`) behind a wrapper that sleeps 100 ms in every solve, and
//! once 600 ms; the 200 Hz loop (absolute deadlines) runs against the
//! simulated robot in real time for 2 s through the move to (3, 1). No tick
//! may wait for the solver (a tick's work stays in microseconds, no tick
//! starts late by anything near a solve's time, fewer than 5% start more
//! than 5 ms late on this shared machine), the loop must track the
//! (old) plans while they are young enough and fall back to the LQR set
//! point, counted, when the stalled plan grows older than `max_plan_age_s`,
//! and return to the plans after.

use bbr_core::mpc::ReferencePreview;
use bbr_core::mpc::{MpcError, MpcSettings, Plan};
use bbr_daemon::config::Config;
use bbr_daemon::runtime::mpc_thread::{MpcThread, MpcThreadSettings};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::{BallBot, Kinematics};
use bbr_robot::assemble::{LoopChoices, build_mpc_loop};
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::mpc::{PlanSolver, PlanSource, PlannerInput, planner_for};
use bbr_sim::robot::SimRobot;
use bbr_sim::scenario::{Scenario, ScenarioKind};
use std::time::{Duration, Instant};

/// A solver slowed down on purpose: `delay` per solve, `stall` on solve
/// number `stall_at`.
struct Slow<S> {
    inner: S,
    delay: Duration,
    stall: Duration,
    stall_at: u64,
    solves: u64,
}

impl<S: PlanSolver> PlanSolver for Slow<S> {
    fn begin(&mut self, input: &PlannerInput) -> Result<(), MpcError> {
        self.solves += 1;
        std::thread::sleep(if self.solves == self.stall_at {
            self.stall
        } else {
            self.delay
        });
        self.inner.begin(input)
    }
    fn advance(&mut self, max_iterations: u32) -> Option<Result<Plan, MpcError>> {
        self.inner.advance(max_iterations)
    }
    fn is_solving(&self) -> bool {
        self.inner.is_solving()
    }
    fn settings(&self) -> &MpcSettings {
        self.inner.settings()
    }
}

#[test]
fn the_loop_keeps_its_period_while_the_solver_is_slow() {
    let config = Config::load_or_embedded(None).unwrap();
    let params = config.robot_params().unwrap().model;
    let model = BallBot::new(params, Kinematics::Physical);
    let mut mpc = config.mpc.clone();
    mpc.max_plan_age_s = 0.25;
    let planner = planner_for(&model, &mpc).unwrap();
    let slow = Slow {
        inner: planner,
        delay: Duration::from_millis(100),
        stall: Duration::from_millis(600),
        stall_at: 6,
        solves: 0,
    };
    let (thread, link) = MpcThread::start(
        slow,
        MpcThreadSettings {
            rate_hz: mpc.rate_hz,
        },
    )
    .unwrap();
    let profile = SensorProfile::off();
    let choices = LoopChoices {
        estimator: EstimatorKind::Truth,
        mpc: mpc.clone(),
        ..LoopChoices::default()
    };
    let mut control = build_mpc_loop(
        &model,
        &config.lqr,
        &choices,
        &profile,
        PlanSource::Thread(Box::new(bbr_daemon::runtime::mpc_thread::ThreadPlans {
            link,
            thread: None,
        })),
    )
    .unwrap();
    let rate = config.lqr.loop_rate_hz;
    let scenario = Scenario::new(
        ScenarioKind::Move,
        None,
        None,
        None,
        &config.reference.limits().unwrap(),
    )
    .unwrap();
    let mut robot = SimRobot::new(
        params,
        Kinematics::Physical,
        &profile,
        1,
        scenario.initial_state(),
        rate,
    )
    .unwrap();
    let period = Duration::from_secs_f64(1.0 / rate);
    let ticks = (2.0 * rate) as u64;
    let mut lateness = Vec::with_capacity(ticks as usize);
    let mut work = Vec::with_capacity(ticks as usize);
    let mut tracking_after_stall = false;
    let mut max_tilt = 0.0f64;
    let start = Instant::now();
    for tick in 0..ticks {
        let deadline = start + period * tick as u32;
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let began = Instant::now();
        lateness.push(began.saturating_duration_since(deadline));
        let frame = robot.sense();
        let t_s = frame.t_ns as f64 * 1e-9;
        let reference = scenario.reference(t_s);
        let preview = ReferencePreview::from_fn(mpc.horizon_steps, |k| {
            let r = scenario.reference(t_s + (k + 1) as f64 * mpc.step_s);
            ([r.state[0], r.state[1]], [r.state[5], r.state[6]])
        });
        let out = control.tick_previewed(&frame, &reference, Some(&preview), &Default::default());
        work.push(began.elapsed());
        robot.step(&out.wheel_nm, &Default::default(), &Default::default());
        max_tilt = max_tilt.max(robot.tilt_rad());
        let c = control.mpc_counters().unwrap();
        if c.fallback_events > 0 && control.mpc().unwrap().is_tracking() {
            tracking_after_stall = true;
        }
    }
    let counters = control.mpc_counters().unwrap();
    let thread_counts = thread.counts();
    drop(control);
    thread.stop();
    let mut sorted = lateness.clone();
    sorted.sort();
    let p99 = sorted[sorted.len() * 99 / 100];
    let max_late = *sorted.last().unwrap();
    let max_work = *work.iter().max().unwrap();
    println!(
        "slowed solver (100 ms per solve, one 600 ms stall), 200 Hz loop over 2 s: lateness p99 \
         {:.3} ms, max {:.3} ms; longest tick {:.3} ms; {} plans, {} ticks on a plan, {} on the \
         fallback ({} fallbacks); planner thread: {} solves, {} late, longest {:.1} ms; peak tilt {:.2} deg",
        p99.as_secs_f64() * 1e3,
        max_late.as_secs_f64() * 1e3,
        max_work.as_secs_f64() * 1e3,
        counters.plans,
        counters.tracking_ticks,
        counters.fallback_ticks,
        counters.fallback_events,
        thread_counts.solves,
        thread_counts.late,
        thread_counts.max_solve_ns as f64 * 1e-6,
        max_tilt.to_degrees()
    );
    // The loop never waited for the solver: a tick's work stays in the
    // microseconds while solves take 100-600 ms, and no tick started late
    // by anything near a solve. (The lateness that remains is the
    // scheduler's: on this shared 2-core machine, with builds running, a
    // sleep can overshoot by 10-20 ms; the robot runs the loop SCHED_FIFO.)
    assert!(
        max_work < Duration::from_millis(2),
        "a tick took {max_work:?}"
    );
    assert!(
        max_late < Duration::from_millis(40),
        "a tick {max_late:?} late"
    );
    let late_5ms = lateness
        .iter()
        .filter(|l| **l > Duration::from_millis(5))
        .count();
    assert!(
        late_5ms * 20 < lateness.len(),
        "{late_5ms} ticks more than 5 ms late"
    );
    // Plans were tracked, the stall made the loop fall back (counted) and
    // it went back to the plans.
    assert!(counters.plans >= 5, "{counters:?}");
    assert!(counters.tracking_ticks > 100, "{counters:?}");
    // The stall: 600 ms without a plan against a 250 ms age limit.
    assert!(counters.fallback_events >= 1, "{counters:?}");
    assert!(counters.fallback_ticks >= 40, "{counters:?}");
    assert!(tracking_after_stall, "{counters:?}");
    assert!(thread_counts.late >= 5, "{thread_counts:?}");
    assert!(max_tilt < 20f64.to_radians());
}
