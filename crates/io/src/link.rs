//! Link health: counters, the silence timeout, sequence and lateness checks.
//!
//! The serial thread counts in a plain [`LinkCounters`] and publishes it
//! into [`LinkShared`] (relaxed atomics) after each read; the loop reads it
//! back in [`LinkShared::health`], which also decides the silence fault from
//! the time of the last good frame. So the loop sees a timeout at the first
//! tick past it, whatever the serial thread is doing, and nothing on its
//! side locks or allocates.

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
const COUNTERS: usize = 14;

/// The state a serial thread shares with the loop: relaxed atomics only.
#[derive(Debug)]
pub struct LinkShared {
    epoch: Instant,
    timeout: Duration,
    counters: [AtomicU64; COUNTERS],
    /// ns since `epoch` of the last good frame, or `NEVER`.
    last_frame_ns: AtomicU64,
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
        }
    }

    /// Records a good frame received at `at`.
    pub fn frame_received(&self, at: Instant) {
        let ns = at.saturating_duration_since(self.epoch).as_nanos();
        let ns = u64::try_from(ns).unwrap_or(NEVER - 1);
        self.last_frame_ns.store(ns, Ordering::Release);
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
        let ns = self.last_frame_ns.load(Ordering::Acquire);
        let last_frame_at = (ns != NEVER).then(|| self.epoch + Duration::from_nanos(ns));
        let since = last_frame_at.unwrap_or(self.epoch);
        let silent = now.saturating_duration_since(since);
        let fault = if !self.port_up.load(Ordering::Acquire) {
            Some(LinkFault::PortDown)
        } else if silent > self.timeout {
            Some(LinkFault::Silent {
                silent_ms: u64::try_from(silent.as_millis()).unwrap_or(u64::MAX),
                timeout_ms: u64::try_from(self.timeout.as_millis()).unwrap_or(u64::MAX),
            })
        } else {
            None
        };
        let hb = self.heartbeat.load(Ordering::Relaxed);
        LinkHealth {
            fault,
            counters,
            last_frame_at,
            device_status: (hb & (1 << 16) != 0).then_some((hb & 0xFFFF) as u16),
        }
    }
}

/// Checks the sequence numbers and arrival times of a link's good frames.
#[derive(Debug, Clone, Default)]
pub struct SequenceTracker {
    last_seq: Option<u16>,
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

    /// Accounts for a good frame with sequence number `seq` received at `at`.
    ///
    /// A forward gap below 2¹⁵ counts as out of sequence and its skipped
    /// numbers as missed; a repeat or a jump backwards (a restarted
    /// sender) counts as out of sequence only. The frame is taken either way.
    pub fn observe(&mut self, seq: u16, at: Instant, c: &mut LinkCounters) {
        if let Some(last) = self.last_seq {
            let step = seq.wrapping_sub(last);
            if step != 1 {
                c.out_of_sequence += 1;
                if step != 0 && step < 0x8000 {
                    c.missed += u64::from(step - 1);
                }
            }
        }
        self.observe_time(at, c);
        self.last_seq = Some(seq);
    }

    /// Accounts for the arrival time only (links without sequence numbers).
    pub fn observe_time(&mut self, at: Instant, c: &mut LinkCounters) {
        if let (Some(prev), Some(limit)) = (self.last_at, self.late_after) {
            if at.saturating_duration_since(prev) > limit {
                c.late += 1;
            }
        }
        self.last_at = Some(at);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_gaps_and_restarts() {
        let mut t = SequenceTracker::new(None);
        let mut c = LinkCounters::default();
        let now = Instant::now();
        for s in [65534u16, 65535, 0, 1, 4, 5, 5, 2, 3] {
            t.observe(s, now, &mut c);
        }
        // 1 -> 4 (gap of 2), 5 -> 5 (repeat), 5 -> 2 (backwards).
        assert_eq!(c.out_of_sequence, 3);
        assert_eq!(c.missed, 2);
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
        shared.frame_received(t0 + Duration::from_millis(30));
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
