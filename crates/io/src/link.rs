//! Link health: counters, the silence and freshness timeouts, sequence and
//! lateness checks.
//!
//! The serial thread counts in a plain [`LinkCounters`] and publishes it
//! into [`LinkShared`] (relaxed atomics) after each read; the loop reads it
//! back in [`LinkShared::health`], which also decides the faults from the
//! time of the last good frame (any kind the link uses, heartbeats too:
//! [`LinkFault::Silent`]) and of the last fresh data (IMU samples, motor
//! feedback: [`LinkFault::Stale`]; heartbeats alone do not keep a link
//! healthy). So the loop sees a timeout at the first tick past it,
//! whatever the serial thread is doing, and nothing on its side locks or
//! allocates.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Counters of one link since it started (they survive reopening the port).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Frames (or ODrive replies) that passed every check.
    pub frames_ok: u64,
    /// Frames (or replies) dropped, all causes: the sum of the next four.
    pub dropped: u64,
    /// … of which failed the CRC (or the ODrive's `*N` checksum).
    pub crc_errors: u64,
    /// … of which had broken COBS, or a wrong length; for the ODrive: lines
    /// that do not parse, error replies and unsolicited lines.
    pub framing_errors: u64,
    /// … of which spoke another protocol version.
    pub version_errors: u64,
    /// … of which had an unknown kind or a forbidden field value.
    pub content_errors: u64,
    /// Good frames whose sequence number was not the successor of the
    /// previous good frame's (a gap, a repeat or a restart).
    pub out_of_sequence: u64,
    /// … of which were a repeat or a jump backwards (not a restart): not
    /// taken, dropped (not in `dropped`, which counts frames that fail
    /// their checks).
    pub stale_sequence: u64,
    /// … of which were the sender's restart (its sequence numbers and its
    /// clock started again): taken, and the sender's counts start afresh.
    pub restarts: u64,
    /// Good frames whose values are outside what the sender can measure
    /// (an IMU value past the sensor's range, an `averaged` count of 0):
    /// not taken.
    pub out_of_range: u64,
    /// Sequence numbers skipped by forward gaps: frames lost on the way.
    pub missed: u64,
    /// Good frames that arrived more than `late_ms` after the previous one.
    pub late: u64,
    /// Good frames of a kind this link does not take (counted, not used).
    pub unexpected: u64,
    /// IMU samples the serial thread could not queue because the loop did
    /// not drain them (queue full; the newest were lost).
    pub queue_full: u64,
    /// IMU samples the loop discarded because its buffer was smaller than
    /// what had arrived (the oldest were lost).
    pub overruns: u64,
    /// ODrive requests that got no valid reply within `reply_timeout_ms`.
    pub no_reply: u64,
    /// Times the port was lost and reopened.
    pub reopens: u64,
}

/// A fault of a link, as the loop sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum LinkFault {
    /// No good frame for longer than the link's timeout.
    #[error("link silent for {silent_ms} ms (timeout {timeout_ms} ms)")]
    Silent {
        /// Time since the last good frame (or since start), ms.
        silent_ms: u64,
        /// The link's timeout, ms.
        timeout_ms: u64,
    },
    /// Frames arrive (heartbeats), but no fresh data (IMU sample, motor
    /// feedback) for longer than the link's timeout.
    #[error("no fresh data for {stale_ms} ms (timeout {timeout_ms} ms), though frames arrive")]
    Stale {
        /// Time since the last fresh data (or since start), ms.
        stale_ms: u64,
        /// The link's timeout, ms.
        timeout_ms: u64,
    },
    /// The port is gone; the serial thread is reopening it.
    #[error("serial port lost; reopening")]
    PortDown,
}

/// The health of a link at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkHealth {
    /// The fault, if any (a lost port is reported before its silence is).
    pub fault: Option<LinkFault>,
    /// The counters.
    pub counters: LinkCounters,
    /// When the last good frame arrived (`None`: none yet).
    pub last_frame_at: Option<Instant>,
    /// When the last fresh data (a sample, a feedback) arrived (`None`:
    /// none yet).
    pub last_data_at: Option<Instant>,
    /// The status word of the device's last heartbeat, if one came.
    pub device_status: Option<u16>,
}

impl LinkHealth {
    /// Whether the link is faulted.
    pub const fn is_faulted(&self) -> bool {
        self.fault.is_some()
    }
}

impl LinkCounters {
    /// Adds `other` to these counters.
    pub(crate) fn add(&mut self, o: &Self) {
        self.frames_ok += o.frames_ok;
        self.dropped += o.dropped;
        self.crc_errors += o.crc_errors;
        self.framing_errors += o.framing_errors;
        self.version_errors += o.version_errors;
        self.content_errors += o.content_errors;
        self.out_of_sequence += o.out_of_sequence;
        self.stale_sequence += o.stale_sequence;
        self.restarts += o.restarts;
        self.out_of_range += o.out_of_range;
        self.missed += o.missed;
        self.late += o.late;
        self.unexpected += o.unexpected;
        self.queue_full += o.queue_full;
        self.overruns += o.overruns;
        self.no_reply += o.no_reply;
        self.reopens += o.reopens;
    }
}

const NEVER: u64 = u64::MAX;
const COUNTERS: usize = 17;

/// The state a serial thread shares with the loop: relaxed atomics only.
#[derive(Debug)]
pub struct LinkShared {
    epoch: Instant,
    timeout: Duration,
    counters: [AtomicU64; COUNTERS],
    /// ns since `epoch` of the last good frame, or `NEVER`.
    last_frame_ns: AtomicU64,
    /// ns since `epoch` of the last fresh data, or `NEVER`.
    last_data_ns: AtomicU64,
    port_up: AtomicBool,
    running: AtomicBool,
    /// bit 16 set: a heartbeat came; bits 0..16: its status.
    heartbeat: AtomicU32,
}

impl LinkShared {
    /// Shared state of a link with this silence timeout, started now (the
    /// timeout runs from now until the first frame).
    pub fn new(timeout: Duration) -> Self {
        Self {
            epoch: Instant::now(),
            timeout,
            counters: Default::default(),
            last_frame_ns: AtomicU64::new(NEVER),
            last_data_ns: AtomicU64::new(NEVER),
            port_up: AtomicBool::new(true),
            running: AtomicBool::new(true),
            heartbeat: AtomicU32::new(0),
        }
    }

    /// The instant the link started.
    pub const fn epoch(&self) -> Instant {
        self.epoch
    }

    /// Publishes the serial thread's counters.
    pub fn publish(&self, c: &LinkCounters) {
        let values = [
            c.frames_ok,
            c.dropped,
            c.crc_errors,
            c.framing_errors,
            c.version_errors,
            c.content_errors,
            c.out_of_sequence,
            c.missed,
            c.late,
            c.unexpected,
            c.queue_full,
            c.overruns,
            c.no_reply,
            c.reopens,
            c.stale_sequence,
            c.restarts,
            c.out_of_range,
        ];
        for (slot, v) in self.counters.iter().zip(values) {
            slot.store(v, Ordering::Relaxed);
        }
    }

    fn load_counters(&self) -> LinkCounters {
        let v = |i: usize| self.counters[i].load(Ordering::Relaxed);
        LinkCounters {
            frames_ok: v(0),
            dropped: v(1),
            crc_errors: v(2),
            framing_errors: v(3),
            version_errors: v(4),
            content_errors: v(5),
            out_of_sequence: v(6),
            missed: v(7),
            late: v(8),
            unexpected: v(9),
            queue_full: v(10),
            overruns: v(11),
            no_reply: v(12),
            reopens: v(13),
            stale_sequence: v(14),
            restarts: v(15),
            out_of_range: v(16),
        }
    }

    fn ns_since_epoch(&self, at: Instant) -> u64 {
        let ns = at.saturating_duration_since(self.epoch).as_nanos();
        u64::try_from(ns).unwrap_or(NEVER - 1)
    }

    /// Records a good frame received at `at` (a heartbeat: the link is
    /// alive, but brings no data).
    pub fn frame_received(&self, at: Instant) {
        self.last_frame_ns
            .store(self.ns_since_epoch(at), Ordering::Release);
    }

    /// Records fresh data (an IMU sample, a motor feedback) received at
    /// `at`: a good frame too.
    pub fn data_received(&self, at: Instant) {
        let ns = self.ns_since_epoch(at);
        self.last_frame_ns.store(ns, Ordering::Release);
        self.last_data_ns.store(ns, Ordering::Release);
    }

    /// Records a heartbeat's status word.
    pub fn heartbeat_received(&self, status: u16) {
        self.heartbeat
            .store((1 << 16) | u32::from(status), Ordering::Relaxed);
    }

    /// Marks the port up or down.
    pub fn set_port_up(&self, up: bool) {
        self.port_up.store(up, Ordering::Release);
    }

    /// Marks the link's thread as gone.
    pub fn set_stopped(&self) {
        self.running.store(false, Ordering::Release);
    }

    /// Whether the link's thread still runs.
    pub fn running(&self) -> bool {
        self.running.load(Ordering::Acquire)
    }

    /// The health at `now`; `overruns` is the loop side's own count.
    pub fn health(&self, now: Instant, overruns: u64) -> LinkHealth {
        let mut counters = self.load_counters();
        counters.overruns += overruns;
        let at = |slot: &AtomicU64| {
            let ns = slot.load(Ordering::Acquire);
            (ns != NEVER).then(|| self.epoch + Duration::from_nanos(ns))
        };
        let last_frame_at = at(&self.last_frame_ns);
        let last_data_at = at(&self.last_data_ns);
        let since = |t: Option<Instant>| now.saturating_duration_since(t.unwrap_or(self.epoch));
        let ms = |d: Duration| u64::try_from(d.as_millis()).unwrap_or(u64::MAX);
        let (silent, stale) = (since(last_frame_at), since(last_data_at));
        let fault = if !self.port_up.load(Ordering::Acquire) {
            Some(LinkFault::PortDown)
        } else if silent > self.timeout {
            Some(LinkFault::Silent {
                silent_ms: ms(silent),
                timeout_ms: ms(self.timeout),
            })
        } else if stale > self.timeout {
            Some(LinkFault::Stale {
                stale_ms: ms(stale),
                timeout_ms: ms(self.timeout),
            })
        } else {
            None
        };
        let hb = self.heartbeat.load(Ordering::Relaxed);
        LinkHealth {
            fault,
            counters,
            last_frame_at,
            last_data_at,
            device_status: (hb & (1 << 16) != 0).then_some((hb & 0xFFFF) as u16),
        }
    }
}

/// What the sequence check makes of a good frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sequence {
    /// The successor of the previous frame, or a forward gap: taken.
    Next,
    /// The sender restarted (its sequence numbers and its clock began
    /// again): taken, and the sender's running counts start afresh.
    Restart,
    /// A repeat or a jump backwards that is no restart: dropped, counted
    /// as `stale_sequence`.
    Stale,
}

/// Sequence numbers below this, after a jump backwards with the sender's
/// clock gone backwards too, are a restart of the sender (it numbers from
/// 0 again): at 200 Hz, 1.3 s of frames.
pub const RESTART_SEQ_BELOW: u16 = 256;

/// Checks the sequence numbers and arrival times of a link's good frames.
#[derive(Debug, Clone, Default)]
pub struct SequenceTracker {
    last_seq: Option<(u16, u32)>,
    last_at: Option<Instant>,
    late_after: Option<Duration>,
}

impl SequenceTracker {
    /// A tracker that counts a frame late when it comes more than
    /// `late_after` after the previous one (`None`: never).
    pub fn new(late_after: Option<Duration>) -> Self {
        Self {
            last_seq: None,
            last_at: None,
            late_after,
        }
    }

    /// Forgets the previous frame (after a reopen: the next frame is not
    /// compared with one before the gap).
    pub fn reset(&mut self) {
        self.last_seq = None;
        self.last_at = None;
    }

    /// Accounts for a good frame with sequence number `seq` and the
    /// sender's clock `device_time_us`, received at `at`, and says whether
    /// to take it.
    ///
    /// A forward gap below 2¹⁵ counts as out of sequence and its skipped
    /// numbers as missed; the frame is taken. A repeat or a jump backwards
    /// counts as out of sequence and is not taken (a frame already seen,
    /// or one older than it), unless it is the sender's restart: a number
    /// below [`RESTART_SEQ_BELOW`] with the sender's clock gone backwards.
    pub fn observe(
        &mut self,
        seq: u16,
        device_time_us: u32,
        at: Instant,
        c: &mut LinkCounters,
    ) -> Sequence {
        let mut verdict = Sequence::Next;
        if let Some((last, last_time_us)) = self.last_seq {
            let step = seq.wrapping_sub(last);
            if step != 1 {
                c.out_of_sequence += 1;
                if step != 0 && step < 0x8000 {
                    c.missed += u64::from(step - 1);
                } else {
                    // The clock went backwards (not by its own wrap).
                    let back = last_time_us.wrapping_sub(device_time_us);
                    if seq < RESTART_SEQ_BELOW && back != 0 && back < 0x8000_0000 {
                        c.restarts += 1;
                        verdict = Sequence::Restart;
                    } else {
                        c.stale_sequence += 1;
                        return Sequence::Stale;
                    }
                }
            }
        }
        self.observe_time(at, c);
        self.last_seq = Some((seq, device_time_us));
        verdict
    }

    /// Accounts for the arrival time only (links without sequence numbers).
    pub fn observe_time(&mut self, at: Instant, c: &mut LinkCounters) {
        if let (Some(prev), Some(limit)) = (self.last_at, self.late_after)
            && at.saturating_duration_since(prev) > limit
        {
            c.late += 1;
        }
        self.last_at = Some(at);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_gaps_repeats_and_restarts() {
        use Sequence::{Next, Restart, Stale};
        let mut t = SequenceTracker::new(None);
        let mut c = LinkCounters::default();
        let now = Instant::now();
        // (seq, device time µs): the clock runs on, except at the restart.
        let frames = [
            (65534u16, 1000u32, Next),
            (65535, 2000, Next),
            (0, 3000, Next),
            (1, 4000, Next),
            (4, 5000, Next),
            (5, 6000, Next),
            (5, 6000, Stale), // the same frame again
            (2, 7000, Stale), // backwards, the clock on: not a restart
            (6, 7000, Next),
            (300, 8000, Next),
            (3, 9000, Stale),  // small, but the clock went on
            (280, 100, Stale), // the clock back, but not a small number
            (0, 50, Restart),  // numbers and clock from 0 again
            (1, 5050, Next),
        ];
        for (k, (seq, time, want)) in frames.into_iter().enumerate() {
            assert_eq!(t.observe(seq, time, now, &mut c), want, "frame {k}");
        }
        assert_eq!(c.stale_sequence, 4);
        assert_eq!(c.restarts, 1);
        // 1 -> 4 and 6 -> 300 skipped 2 + 293; the stale ones skip nothing.
        assert_eq!(c.missed, 2 + 293);
        assert_eq!(c.out_of_sequence, 2 + 4 + 1);
    }

    #[test]
    fn heartbeats_alone_make_a_link_stale_not_healthy() {
        let shared = LinkShared::new(Duration::from_millis(20));
        let t0 = shared.epoch();
        shared.data_received(t0 + Duration::from_millis(5));
        for ms in (10..100).step_by(10) {
            shared.frame_received(t0 + Duration::from_millis(ms));
        }
        let at = |ms| shared.health(t0 + Duration::from_millis(ms), 0).fault;
        assert_eq!(at(25), None);
        assert_eq!(
            at(26),
            Some(LinkFault::Stale {
                stale_ms: 21,
                timeout_ms: 20
            })
        );
        // Fresh data again: healthy.
        shared.data_received(t0 + Duration::from_millis(95));
        assert_eq!(at(100), None);
        // Nothing at all: silent comes first.
        assert!(matches!(at(200), Some(LinkFault::Silent { .. })));
    }

    #[test]
    fn silence_and_port_down() {
        let shared = LinkShared::new(Duration::from_millis(20));
        let t0 = shared.epoch();
        assert_eq!(shared.health(t0 + Duration::from_millis(20), 0).fault, None);
        assert!(matches!(
            shared.health(t0 + Duration::from_millis(21), 0).fault,
            Some(LinkFault::Silent { .. })
        ));
        shared.data_received(t0 + Duration::from_millis(30));
        let h = shared.health(t0 + Duration::from_millis(35), 0);
        assert_eq!(h.fault, None);
        assert_eq!(h.last_frame_at, Some(t0 + Duration::from_millis(30)));
        shared.set_port_up(false);
        assert_eq!(
            shared.health(t0 + Duration::from_millis(35), 0).fault,
            Some(LinkFault::PortDown)
        );
    }
}
