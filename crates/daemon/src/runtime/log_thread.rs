//! The logging thread: the loop pushes its records into a lock-free queue
//! that never blocks it ([`LogQueue`]); a best-effort thread ("bbr-log")
//! writes them to the MCAP file and ends a chunk at every flush interval
//! ([`LogThread`]).

use bbr_core::control::{Reference, StateVector};
use bbr_log::LogError;
use bbr_log::header::LogHeader;
use bbr_log::writer::{LogWriter, WriterStats};
use bbr_robot::control_loop::{ControllerKind, TickOutput};
use bbr_robot::frame::SensorFrame;
use bbr_robot::loop_record::{LinkStatus, LoopRecord, TickTiming};
use bbr_robot::safety::Mode;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The default flush interval: a killed daemon loses at most this much.
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_secs(1);
/// The longest flush interval allowed.
pub const MAX_FLUSH_INTERVAL: Duration = Duration::from_secs(1);
/// The default queue length \[records\]: 5 s at 200 Hz.
pub const DEFAULT_QUEUE_LEN: usize = 1000;
/// How long the thread sleeps when the queue is empty.
const POLL: Duration = Duration::from_millis(5);
/// Warnings that may wait for the log thread (more are dropped: they are
/// on standard error all the same).
const WARNINGS_WAITING: usize = 64;

const RUNNING: u8 = 0;
const PAUSE_REQUESTED: u8 = 1;
const PAUSED: u8 = 2;

/// What the loop and the thread share (atomics only).
#[derive(Debug, Default)]
struct Shared {
    dropped: AtomicU64,
    written: AtomicU64,
    stop: AtomicBool,
    failed: AtomicBool,
    pause: AtomicU8,
}

/// The loop's end of the log: `Send`, allocation-free, never blocks.
pub struct LogQueue {
    producer: rtrb::Producer<LoopRecord>,
    dropped: u64,
    shared: Arc<Shared>,
}

impl std::fmt::Debug for LogQueue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogQueue")
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

impl LogQueue {
    /// Queues a copy of `rec` for the log, its `log_dropped` set to the
    /// records dropped before it; on a full queue, drops it and counts.
    /// Returns whether it was queued. Never blocks, never allocates.
    pub fn push(&mut self, rec: &LoopRecord) -> bool {
        let mut r = *rec;
        r.log_dropped = self.dropped;
        match self.producer.push(r) {
            Ok(()) => true,
            Err(_) => {
                self.dropped += 1;
                self.shared.dropped.store(self.dropped, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl bbr_robot::driver::RecordSink for LogQueue {
    fn push(&mut self, record: &LoopRecord) {
        LogQueue::push(self, record);
    }

    fn dropped(&self) -> u64 {
        LogQueue::dropped(self)
    }
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogThreadStats {
    /// The writer's counts and flush costs.
    pub writer: WriterStats,
    /// Records the queue dropped (it was full).
    pub dropped: u64,
    /// Records taken from the queue after a write error, not written.
    pub not_written: u64,
}

/// The logging thread ("bbr-log").
///
/// Call [`LogThread::finish`] at the end: it drains the queue, completes
/// the file and reports. Dropped unfinished, it still drains and completes
/// the file, printing an error on standard error.
pub struct LogThread {
    path: PathBuf,
    shared: Arc<Shared>,
    handle: Option<JoinHandle<Result<LogThreadStats, LogError>>>,
}

impl std::fmt::Debug for LogThread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogThread")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl LogThread {
    /// Creates the log at `path` (the header, its metadata, the schemas and
    /// the channels written and flushed), and starts the thread, fed by the
    /// returned queue of `queue_len` records, ending a chunk and flushing
    /// to the OS so that no record older than `flush_interval` (more than
    /// 0, at most 1 s) is left unflushed: the thread flushes every 0.9 ×
    /// `flush_interval`, the rest being for its polling and the flush
    /// itself. A killed daemon loses at most the last `flush_interval`.
    pub fn start(
        path: &Path,
        header: LogHeader,
        queue_len: usize,
        flush_interval: Duration,
    ) -> Result<(LogThread, LogQueue), LogError> {
        Self::start_with(path, &header, queue_len, flush_interval, true)
    }

    /// [`LogThread::start`], with or without `sync`: whether each flush also
    /// waits for the disk (`fdatasync`, 0.5 to 5 ms per flush measured on
    /// this machine's disk; on the logging thread, not the loop). Without,
    /// the data reaches the OS, which survives a kill but not a power cut.
    pub fn start_with(
        path: &Path,
        header: &LogHeader,
        queue_len: usize,
        flush_interval: Duration,
        sync: bool,
    ) -> Result<(LogThread, LogQueue), LogError> {
        let setting = |message: String| LogError::Setting {
            path: path.to_path_buf(),
            message,
        };
        if flush_interval.is_zero() || flush_interval > MAX_FLUSH_INTERVAL {
            return Err(setting(format!(
                "the flush interval must be more than 0 and at most 1 s, got {flush_interval:?}"
            )));
        }
        if queue_len == 0 {
            return Err(setting("the queue must hold at least one record".into()));
        }
        let writer = LogWriter::create(path, header, sync)?;
        let (mut producer, mut consumer) = rtrb::RingBuffer::new(queue_len);
        prefault(&mut producer, &mut consumer);
        let shared = Arc::new(Shared::default());
        let thread_shared = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("bbr-log".into())
            .spawn(move || run(writer, consumer, &thread_shared, flush_interval))
            .map_err(|source| LogError::Spawn {
                path: path.to_path_buf(),
                source,
            })?;
        Ok((
            LogThread {
                path: path.to_path_buf(),
                shared: Arc::clone(&shared),
                handle: Some(handle),
            },
            LogQueue {
                producer,
                dropped: 0,
                shared,
            },
        ))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records written so far.
    pub fn written(&self) -> u64 {
        self.shared.written.load(Ordering::Relaxed)
    }

    /// Records the queue dropped so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Whether a write failed (the thread then writes nothing more;
    /// [`LogThread::finish`] returns the error).
    pub fn failed(&self) -> bool {
        self.shared.failed.load(Ordering::Relaxed)
    }

    /// Stops (`true`) or resumes (`false`) taking records from the queue;
    /// returns once the thread has stopped taking. For tests and for
    /// measuring the queue's overflow: while paused the queue fills and
    /// then drops.
    pub fn pause(&self, paused: bool) {
        if !paused {
            self.shared.pause.store(RUNNING, Ordering::Release);
            return;
        }
        self.shared.pause.store(PAUSE_REQUESTED, Ordering::Release);
        if let Some(h) = &self.handle {
            h.thread().unpark();
        }
        while self.shared.pause.load(Ordering::Acquire) == PAUSE_REQUESTED
            && self.handle.as_ref().is_some_and(|h| !h.is_finished())
        {
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// Drains the queue, completes the file (end metadata, summary, footer),
    /// syncs it and joins the thread.
    pub fn finish(mut self) -> Result<LogThreadStats, LogError> {
        self.stop()
    }

    fn stop(&mut self) -> Result<LogThreadStats, LogError> {
        let Some(handle) = self.handle.take() else {
            return Ok(LogThreadStats::default());
        };
        self.shared.stop.store(true, Ordering::Release);
        handle.thread().unpark();
        handle.join().map_err(|_| LogError::Panicked {
            path: self.path.clone(),
        })?
    }
}

impl Drop for LogThread {
    fn drop(&mut self) {
        if let Err(e) = self.stop() {
            eprintln!("bbr: {e}");
        }
    }
}

/// Writes every slot of the queue once (and empties it), so that the
/// loop's pushes do not take the page faults of fresh memory.
fn prefault(producer: &mut rtrb::Producer<LoopRecord>, consumer: &mut rtrb::Consumer<LoopRecord>) {
    let blank = LoopRecord {
        tick: 0,
        t_ns: 0,
        frame: SensorFrame::default(),
        reference: Reference::default(),
        measurement_offset: StateVector::zeros(),
        controller: ControllerKind::default(),
        output: TickOutput {
            estimate: StateVector::zeros(),
            tau_virtual_nm: Vector3::zeros(),
            excitation_nm: Vector3::zeros(),
            wheel_nm: Vector3::zeros(),
            saturated: false,
            non_finite: false,
        },
        command_nm: Vector3::zeros(),
        ramp: 0.0,
        mode: Mode::Idle,
        fault: None,
        slip: None,
        command: None,
        link: LinkStatus::default(),
        timing: TickTiming::default(),
        log_dropped: 0,
    };
    while producer.push(blank).is_ok() {}
    while consumer.pop().is_ok() {}
}

/// The thread's body.
fn run(
    mut writer: LogWriter,
    mut consumer: rtrb::Consumer<LoopRecord>,
    shared: &Shared,
    flush_interval: Duration,
) -> Result<LogThreadStats, LogError> {
    // The flush period, with a tenth of the interval kept for the polling
    // latency (5 ms) and the flush's own time.
    let flush_interval = flush_interval.mul_f64(0.9);
    let mut error: Option<LogError> = None;
    let mut not_written = 0u64;
    let mut last_flush = Instant::now();
    let mut unflushed = false;
    // Once stopping: the records still to take (those queued when the stop
    // was seen; a loop that keeps pushing does not hold the thread).
    let mut to_drain: Option<usize> = None;
    // The daemon's warnings, as `/log` entries between the records.
    let warnings = crate::logging::log_warnings_to(WARNINGS_WAITING);
    loop {
        while let Ok((level, text)) = warnings.try_recv() {
            if error.is_none() {
                let level = if level == tracing::Level::ERROR {
                    bbr_foxglove::Level::Error
                } else {
                    bbr_foxglove::Level::Warning
                };
                if let Err(e) = writer.write_note(level, text) {
                    shared.failed.store(true, Ordering::Relaxed);
                    error = Some(e);
                }
            }
        }
        // Read before draining: whatever the loop pushed before asking to
        // stop is in the queue now.
        let stopping = shared.stop.load(Ordering::Acquire);
        if stopping && to_drain.is_none() {
            to_drain = Some(consumer.slots());
        }
        if !stopping {
            match shared.pause.load(Ordering::Acquire) {
                PAUSE_REQUESTED => {
                    shared.pause.store(PAUSED, Ordering::Release);
                    continue;
                }
                PAUSED => {
                    std::thread::park_timeout(POLL);
                    continue;
                }
                _ => {}
            }
        }
        while to_drain != Some(0) {
            let Ok(rec) = consumer.pop() else { break };
            if let Some(n) = &mut to_drain {
                *n -= 1;
            }
            if error.is_none() {
                match writer.write(&rec) {
                    Ok(()) => {
                        unflushed = true;
                        shared.written.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => {
                        shared.failed.store(true, Ordering::Relaxed);
                        error = Some(e);
                    }
                }
            } else {
                not_written += 1;
            }
            if last_flush.elapsed() >= flush_interval {
                break;
            }
            if !stopping && shared.pause.load(Ordering::Acquire) != RUNNING {
                break;
            }
        }
        if last_flush.elapsed() >= flush_interval {
            if unflushed && error.is_none() {
                if let Err(e) = writer.flush() {
                    shared.failed.store(true, Ordering::Relaxed);
                    error = Some(e);
                }
                unflushed = false;
            }
            last_flush = Instant::now();
        }
        if stopping && (to_drain == Some(0) || consumer.is_empty()) {
            break;
        }
        if consumer.is_empty() {
            let to_flush = flush_interval.saturating_sub(last_flush.elapsed());
            std::thread::park_timeout(POLL.min(to_flush).max(Duration::from_micros(100)));
        }
    }
    crate::logging::stop_logging_warnings();
    if let Some(e) = error {
        return Err(e);
    }
    let dropped = shared.dropped.load(Ordering::Relaxed);
    let writer_stats = writer.finish(dropped)?;
    Ok(LogThreadStats {
        writer: writer_stats,
        dropped,
        not_written,
    })
}
