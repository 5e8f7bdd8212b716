//! The daemon's loop driver: one tick per period on absolute deadlines,
//! against any [`RobotLink`] and any [`Pacer`] (the machine's clock on the
//! robot and in `bbr run --virtual`, simulated time in tests and replays).
//!
//! Each tick: wait for the deadline, take the commands that came, sense,
//! run the [`Supervisor`] (estimate, control, allocate, safety), actuate,
//! then hand the record to telemetry and to the log. The ports are traits,
//! so that the critical loop does not know iceoryx2 or MCAP, and each is
//! non-blocking and allocation-free by contract. The work's end is timed:
//! a tick that ends past the next deadline is an overrun (a streak of them
//! is a fault); deadlines more than a period behind are skipped and
//! counted, not caught up back to back.

use super::link::RobotLink;
use super::loop_record::{LoopRecord, TickTiming};
use super::pacer::Pacer;
use super::supervisor::{DaemonCommand, Supervisor, Verdict};
use super::timing_stats::TimingStats;
use std::sync::atomic::{AtomicBool, Ordering};

/// Where each tick's record goes for other processes (iceoryx2).
pub trait TelemetrySink {
    /// Publishes the tick; must not block or allocate.
    fn publish(&mut self, record: &LoopRecord);
    /// Samples dropped so far (a full queue).
    fn dropped(&self) -> u64 {
        0
    }
}

/// Where each tick's record goes for the log.
pub trait RecordSink {
    /// Queues the tick (drops it when full); must not block or allocate.
    fn push(&mut self, record: &LoopRecord);
    /// Records dropped so far.
    fn dropped(&self) -> u64;
}

/// Commands from other processes.
pub trait CommandSource {
    /// The next pending command and its id, if any.
    fn poll(&mut self) -> Option<(u64, DaemonCommand)>;
    /// The answer to command `id`.
    fn answer(&mut self, id: u64, verdict: Verdict, tick: u64);
}

/// No telemetry, no log, no commands.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoPort;

impl TelemetrySink for NoPort {
    fn publish(&mut self, _: &LoopRecord) {}
}

impl RecordSink for NoPort {
    fn push(&mut self, _: &LoopRecord) {}
    fn dropped(&self) -> u64 {
        0
    }
}

impl CommandSource for NoPort {
    fn poll(&mut self) -> Option<(u64, DaemonCommand)> {
        None
    }
    fn answer(&mut self, _: u64, _: Verdict, _: u64) {}
}

/// The loop's ports.
pub struct Ports<'a> {
    /// Telemetry.
    pub telemetry: &'a mut dyn TelemetrySink,
    /// The log.
    pub log: &'a mut dyn RecordSink,
    /// Commands.
    pub commands: &'a mut dyn CommandSource,
}

/// How the loop runs.
#[derive(Debug, Clone, Copy)]
pub struct LoopSettings<'a> {
    /// The period \[ns\].
    pub period_ns: u64,
    /// Stop after this many ticks (none: until `stop`).
    pub max_ticks: Option<u64>,
    /// Set by a signal: the loop ends at the next tick.
    pub stop: &'a AtomicBool,
    /// Keep the ticks half a period after the IMU's samples (on the robot:
    /// the deadlines move by at most 100 µs per tick towards it).
    pub phase_lock: bool,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// `max_ticks` reached.
    Duration,
    /// `stop` was set.
    Signal,
}

/// The largest move of one deadline by the phase lock \[ns\].
const MAX_PHASE_STEP_NS: i64 = 100_000;

/// Runs the loop until `settings` end it, then releases the motors. The
/// pacer's clock is the loop's (0 at start). `on_tick` sees each record
/// after the ports (for a summary); it runs in the tick, so it must not
/// block or allocate either.
pub fn run_loop(
    supervisor: &mut Supervisor,
    link: &mut dyn RobotLink,
    pacer: &mut dyn Pacer,
    ports: Ports<'_>,
    settings: &LoopSettings<'_>,
    stats: &mut TimingStats,
    mut on_tick: impl FnMut(&LoopRecord),
) -> LoopEnd {
    let period = settings.period_ns.max(1);
    // The first tick at once (on the simulated clock at t = 0, where the
    // simulated robot starts), the next a period after.
    let mut deadline = pacer.now_ns();
    let mut last_compute_ns = 0;
    let mut overran = false;
    let mut ticks = 0u64;
    let end = loop {
        if settings.max_ticks.is_some_and(|n| ticks >= n) {
            break LoopEnd::Duration;
        }
        if settings.stop.load(Ordering::Relaxed) {
            break LoopEnd::Signal;
        }
        let woke = pacer.wait_until(deadline);
        let wake_latency_ns = woke.saturating_sub(deadline);
        stats.wake_latency.add(wake_latency_ns);
        while let Some((id, command)) = ports.commands.poll() {
            let verdict = supervisor.command(command);
            ports.commands.answer(id, verdict, supervisor.ticks());
        }
        let frame = link.sense();
        let status = link.status();
        let timing = TickTiming {
            deadline_ns: deadline,
            wake_latency_ns,
            compute_ns: last_compute_ns,
            overran,
            missed_ticks: stats.missed_ticks,
            overruns: stats.overruns,
        };
        let mut record = supervisor.tick(deadline, &frame, &status, &timing);
        link.actuate(&record.command_nm);
        record.log_dropped = ports.log.dropped();
        ports.telemetry.publish(&record);
        ports.log.push(&record);
        on_tick(&record);
        ticks += 1;

        let done = pacer.now_ns();
        last_compute_ns = done.saturating_sub(woke);
        stats.compute.add(last_compute_ns);
        let mut next = deadline + period;
        overran = done > next;
        if overran {
            stats.overruns += 1;
        }
        if settings.phase_lock
            && let (Some(at), Some(start)) = (
                link.newest_sample_monotonic_ns(),
                pacer.start_monotonic_ns(),
            )
        {
            // The deadline's offset after the sample, driven towards
            // half a period.
            let phase = deadline as i64 - at.saturating_sub(start) as i64;
            let step =
                ((phase - period as i64 / 2) / 8).clamp(-MAX_PHASE_STEP_NS, MAX_PHASE_STEP_NS);
            next = next.saturating_add_signed(-step);
        }
        while next + period <= done {
            next += period;
            stats.missed_ticks += 1;
        }
        deadline = next;
    };
    link.release();
    end
}
