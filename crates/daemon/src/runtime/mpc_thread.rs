//! The MPC planner on its own thread (`bbr run`): it plans at a fixed rate
//! from the loop's newest input and hands back its newest plan, both through
//! single-writer/single-reader triple buffers, so that the 200 Hz loop never
//! locks, never waits for the solver and never allocates for it.
//!
//! ```text
//! let (thread, link) = MpcThread::start(planner, MpcThreadSettings { rate_hz: 50.0 })?;
//! // the loop, each tick:  link.publish(&input); if let Some(p) = link.newest_plan() { .. }
//! ```
//!
//! A solve that fails or runs past its period is counted and logged (on the
//! planner's thread, to standard error, once per run of such events); the
//! loop keeps its last plan until it is too old and then falls back to the
//! LQR (see [`bbr_robot::mpc`]).

use bbr_core::mpc::Plan;
use bbr_robot::assemble::{LoopChoices, build_loop, build_mpc_loop};
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::mpc::{
    MpcPlacement, MpcThreadCounts, PlanChannel, PlanSolver, PlanSource, PlannerInput, planner_for,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The thread's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcThreadSettings {
    /// How often it plans \[Hz\].
    pub rate_hz: f64,
}

/// The planner thread's figures (read from any thread).
#[derive(Debug, Default)]
pub struct MpcThreadStats {
    /// Plans made.
    pub solves: AtomicU64,
    /// Solves that failed.
    pub failures: AtomicU64,
    /// Solves that took longer than a period.
    pub late: AtomicU64,
    /// The longest solve \[ns\].
    pub max_solve_ns: AtomicU64,
}

/// The loop's side: writes planner inputs, reads plans.
pub struct MpcLink {
    input: triple_buffer::Input<PlannerInput>,
    output: triple_buffer::Output<Plan>,
}

impl MpcLink {
    /// Hands the planner the newest input (overwrites an unread one).
    pub fn publish(&mut self, input: &PlannerInput) {
        self.input.write(*input);
    }

    /// The plan written since the last call, if any.
    pub fn newest_plan(&mut self) -> Option<&Plan> {
        if self.output.update() {
            let p = self.output.peek_output_buffer();
            if p.len > 0 { Some(p) } else { None }
        } else {
            None
        }
    }
}

/// The planner thread's handle: stops and joins the thread when dropped.
pub struct MpcThread {
    stop: Arc<AtomicBool>,
    stats: Arc<MpcThreadStats>,
    handle: Option<JoinHandle<()>>,
}

impl MpcThread {
    /// Starts `planner` on a thread `bbr-mpc` planning at `settings.rate_hz`.
    pub fn start<S: PlanSolver>(
        mut planner: S,
        settings: MpcThreadSettings,
    ) -> std::io::Result<(Self, MpcLink)> {
        if !(settings.rate_hz.is_finite() && settings.rate_hz > 0.0) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("mpc rate must be positive, got {} Hz", settings.rate_hz),
            ));
        }
        let (input, mut thread_in) = triple_buffer::triple_buffer(&PlannerInput::default());
        let (mut thread_out, output) = triple_buffer::triple_buffer(&Plan::default());
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(MpcThreadStats::default());
        let period = Duration::from_secs_f64(1.0 / settings.rate_hz);
        let (stop_t, stats_t) = (stop.clone(), stats.clone());
        let handle = std::thread::Builder::new()
            .name("bbr-mpc".into())
            .spawn(move || {
                let mut next = Instant::now();
                let mut last_seq = 0u64;
                let mut failing = false;
                let mut late = false;
                while !stop_t.load(Ordering::Relaxed) {
                    let input = *thread_in.read();
                    if input.seq != 0 && input.seq != last_seq {
                        last_seq = input.seq;
                        let start = Instant::now();
                        let result = planner.solve(&input);
                        let took = start.elapsed();
                        stats_t.solves.fetch_add(1, Ordering::Relaxed);
                        stats_t
                            .max_solve_ns
                            .fetch_max(took.as_nanos() as u64, Ordering::Relaxed);
                        match result {
                            Ok(plan) => {
                                thread_out.write(plan);
                                if failing {
                                    eprintln!("bbr: mpc: solving again");
                                }
                                failing = false;
                            }
                            Err(e) => {
                                stats_t.failures.fetch_add(1, Ordering::Relaxed);
                                if !failing {
                                    eprintln!(
                                        "bbr: mpc: solve failed ({e}); the loop keeps its last plan, then the LQR"
                                    );
                                }
                                failing = true;
                            }
                        }
                        if took > period {
                            stats_t.late.fetch_add(1, Ordering::Relaxed);
                            if !late {
                                eprintln!(
                                    "bbr: mpc: a solve took {:.1} ms, longer than the {:.1} ms period",
                                    took.as_secs_f64() * 1e3,
                                    period.as_secs_f64() * 1e3
                                );
                            }
                            late = true;
                        } else {
                            late = false;
                        }
                    }
                    next += period;
                    let now = Instant::now();
                    if next > now {
                        std::thread::sleep(next - now);
                    } else {
                        // Late: plan again at once, from now on.
                        next = now;
                    }
                }
            })?;
        Ok((
            Self {
                stop,
                stats,
                handle: Some(handle),
            },
            MpcLink { input, output },
        ))
    }

    /// The thread's figures so far.
    pub fn counts(&self) -> MpcThreadCounts {
        MpcThreadCounts {
            solves: self.stats.solves.load(Ordering::Relaxed),
            failures: self.stats.failures.load(Ordering::Relaxed),
            late: self.stats.late.load(Ordering::Relaxed),
            max_solve_ns: self.stats.max_solve_ns.load(Ordering::Relaxed),
        }
    }

    /// Stops the thread and waits for it (after the solve in progress).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for MpcThread {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The planner thread as the loop's plan source: the loop's side of the
/// buffers and the thread, stopped when the loop is dropped.
pub struct ThreadPlans {
    /// The loop's side of the buffers.
    pub link: MpcLink,
    /// The thread (none: someone else owns it).
    pub thread: Option<MpcThread>,
}

impl PlanChannel for ThreadPlans {
    fn publish(&mut self, input: &PlannerInput) {
        self.link.publish(input);
    }

    fn newest_plan(&mut self) -> Option<&Plan> {
        self.link.newest_plan()
    }

    fn thread_counts(&self) -> Option<MpcThreadCounts> {
        self.thread.as_ref().map(MpcThread::counts)
    }
}

/// Builds the loop as [`build_loop`] does, but with the MPC's planner on a
/// thread of its own when `choices` say so (`bbr run`).
pub fn build_threaded_loop(
    model: &bbr_plant::BallBot,
    lqr: &bbr_robot::lqr_design::LqrConfig,
    choices: &LoopChoices,
    profile: &bbr_plant::sensors::profile::SensorProfile,
) -> anyhow::Result<bbr_robot::control_loop::ControlLoop> {
    if choices.controller != ControllerKind::Mpc || choices.mpc.planner != MpcPlacement::Thread {
        return build_loop(model, lqr, choices, profile);
    }
    let cfg = &choices.mpc;
    cfg.validate(lqr.loop_rate_hz)?;
    let planner = planner_for(model, cfg)?;
    let (thread, link) = MpcThread::start(
        planner,
        MpcThreadSettings {
            rate_hz: cfg.rate_hz,
        },
    )?;
    let source = PlanSource::Thread(Box::new(ThreadPlans {
        link,
        thread: Some(thread),
    }));
    build_mpc_loop(model, lqr, choices, profile, source)
}
