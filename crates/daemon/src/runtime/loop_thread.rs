//! The daemon's real-time thread: it sets itself up (SCHED_FIFO, memory
//! lock, CPU pinning), opens the ports that must live on it (iceoryx2 ports
//! are not `Send`), runs [`run_loop`] on the machine's monotonic clock and
//! gives back everything a summary needs. The other threads (logging,
//! commands, serial I/O) are best-effort and never wait on it, nor it on
//! them.

use super::realtime_pacer::MonotonicPacer;
use super::rt_setup::{RtReport, apply};
use crate::daemon_config::RealtimeSection;
use bbr_robot::driver::{
    CommandSource, LoopEnd, LoopSettings, NoPort, Ports, RecordSink, TelemetrySink, run_loop,
};
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::supervisor::Supervisor;
use bbr_robot::timing_stats::TimingStats;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// What the loop thread opens for itself at start.
pub struct ThreadPorts {
    /// Telemetry, created on the thread (none: no telemetry).
    pub telemetry: Option<Box<dyn TelemetrySink>>,
    /// The log's queue (none: no log).
    pub log: Option<Box<dyn RecordSink + Send>>,
    /// The command queue (none: no commands).
    pub commands: Option<Box<dyn CommandSource + Send>>,
}

/// Makes the telemetry port on the loop thread.
pub type TelemetryFactory = Box<dyn FnOnce() -> anyhow::Result<Box<dyn TelemetrySink>> + Send>;

/// What the thread gives back.
pub struct LoopResult<L, A> {
    /// Why the loop ended.
    pub end: LoopEnd,
    /// The supervisor, in its last state.
    pub supervisor: Supervisor,
    /// The link (its counters).
    pub link: L,
    /// The timing.
    pub timing: TimingStats,
    /// What the real-time set-up got.
    pub rt: RtReport,
    /// The accumulator of `on_tick`.
    pub accumulator: A,
    /// The log's queue, to read its count from.
    pub log: Option<Box<dyn RecordSink + Send>>,
    /// Telemetry samples dropped (a full queue).
    pub telemetry_dropped: u64,
}

/// The thread's inputs.
pub struct LoopThread<L, A> {
    /// The supervised loop.
    pub supervisor: Supervisor,
    /// The robot.
    pub link: L,
    /// The period \[ns\].
    pub period_ns: u64,
    /// Stop after this many ticks.
    pub max_ticks: Option<u64>,
    /// Set by SIGINT/SIGTERM.
    pub stop: Arc<AtomicBool>,
    /// Phase-lock the ticks to the IMU (serial links).
    pub phase_lock: bool,
    /// SCHED_FIFO, mlockall, pinning, spin.
    pub realtime: RealtimeSection,
    /// Telemetry's factory (run on the thread).
    pub telemetry: Option<TelemetryFactory>,
    /// The log's queue.
    pub log: Option<Box<dyn RecordSink + Send>>,
    /// The command queue.
    pub commands: Option<Box<dyn CommandSource + Send>>,
    /// Sees each record (a summary's accumulator); must not allocate.
    pub accumulator: A,
}

/// Something that sees each tick's record.
pub trait Accumulate: Send + 'static {
    /// One tick.
    fn add(&mut self, record: &LoopRecord);
}

impl<L, A> LoopThread<L, A>
where
    L: RobotLink + Send + 'static,
    A: Accumulate,
{
    /// Starts the thread ("bbr-loop").
    pub fn spawn(
        self,
    ) -> std::io::Result<std::thread::JoinHandle<anyhow::Result<LoopResult<L, A>>>> {
        std::thread::Builder::new()
            .name("bbr-loop".into())
            .spawn(move || self.run())
    }

    fn run(mut self) -> anyhow::Result<LoopResult<L, A>> {
        let rt = apply(&self.realtime);
        let mut telemetry = match self.telemetry.take() {
            Some(make) => Some(make()?),
            None => None,
        };
        let mut none_t = NoPort;
        let mut none_l = NoPort;
        let mut none_c = NoPort;
        let mut log = self.log.take();
        let mut commands = self.commands.take();
        let ports = Ports {
            telemetry: match telemetry.as_deref_mut() {
                Some(t) => t,
                None => &mut none_t,
            },
            log: match log.as_deref_mut() {
                Some(l) => l as &mut dyn RecordSink,
                None => &mut none_l,
            },
            commands: match commands.as_deref_mut() {
                Some(c) => c as &mut dyn CommandSource,
                None => &mut none_c,
            },
        };
        let mut pacer = MonotonicPacer::start(self.realtime.spin_us);
        let mut timing = TimingStats::default();
        let settings = LoopSettings {
            period_ns: self.period_ns,
            max_ticks: self.max_ticks,
            stop: &self.stop,
            phase_lock: self.phase_lock,
        };
        let accumulator = &mut self.accumulator;
        let end = run_loop(
            &mut self.supervisor,
            &mut self.link,
            &mut pacer,
            ports,
            &settings,
            &mut timing,
            |r| accumulator.add(r),
        );
        let telemetry_dropped = telemetry.as_ref().map_or(0, |t| t.dropped());
        drop(telemetry);
        Ok(LoopResult {
            telemetry_dropped,
            end,
            supervisor: self.supervisor,
            link: self.link,
            timing,
            rt,
            accumulator: self.accumulator,
            log,
        })
    }
}
