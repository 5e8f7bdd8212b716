//! Telemetry from the 200 Hz loop to other processes (`bbr telemetry`).
//!
//! iceoryx2 0.10's publish allocates (a small `Rc` per sample, and more in
//! the publish after a subscriber joins: see `bbr-telemetry`'s
//! `tests/publish_no_alloc.rs`), so the loop does not publish itself. It
//! pushes each tick's [`TelemetrySample`] into a lock-free single-producer
//! single-consumer queue ([`LoopTelemetry::push`]: a copy of 336 bytes, no
//! allocation, no lock, no system call), and a best-effort thread that owns
//! the [`TelemetryPublisher`] of `bbr/<instance>/telemetry` publishes what
//! it finds there every [`POLL_PERIOD`].
//!
//! With [`QUEUE_LEN`] samples of room the thread can stall for 5 s at
//! 200 Hz before the loop has to drop a sample (counted, never waited for).
//! On stop, the thread publishes what is still queued before it ends.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Result;
use bbr_core::estimate::WheelSlip;
use bbr_telemetry::{
    FAULT_DETAIL_LEN, FaultCode, IpcConfig, SlipCode, TelemetryPublisher, TelemetrySample,
};

use super::port_thread::PortThread;
use bbr_robot::safety::{FaultReason, Mode};

/// How often the publishing thread empties the queue.
pub const POLL_PERIOD: Duration = Duration::from_millis(1);

/// Samples the queue holds (5.12 s at 200 Hz).
pub const QUEUE_LEN: usize = 1024;

/// The loop's end: allocation-free, lock-free, non-blocking.
#[derive(Debug)]
pub struct LoopTelemetry {
    queue: rtrb::Producer<TelemetrySample>,
    dropped: u64,
}

impl LoopTelemetry {
    /// Queues a sample for publishing. Returns `false`, and counts it in
    /// [`LoopTelemetry::dropped`], when the queue is full (the publishing
    /// thread has stalled or ended).
    pub fn push(&mut self, sample: &TelemetrySample) -> bool {
        if self.queue.push(*sample).is_ok() {
            true
        } else {
            self.dropped += 1;
            false
        }
    }

    /// Samples dropped because the queue was full, since the start.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// What the publishing thread did, returned by [`TelemetryPort::stop`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TelemetryStats {
    /// Samples published.
    pub published: u64,
    /// Samples that could not be published.
    pub errors: u64,
    /// The first error.
    pub first_error: Option<String>,
}

/// The publishing thread: stops and joins it on [`TelemetryPort::stop`] or
/// drop.
#[derive(Debug)]
pub struct TelemetryPort {
    thread: PortThread<TelemetryStats>,
}

impl TelemetryPort {
    /// Starts publishing on `bbr/<instance>/telemetry` in iceoryx2's global
    /// configuration. Returns once the publisher exists.
    ///
    /// # Errors
    /// The publisher could not be created (another daemon on this instance,
    /// or a crashed one's not yet removed: see
    /// [`bbr_telemetry::remove_stale_resources`]), or the thread not started.
    pub fn start(instance: &str) -> Result<(TelemetryPort, LoopTelemetry)> {
        Self::start_with_config(instance, bbr_telemetry::global_config())
    }

    /// As [`TelemetryPort::start`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`TelemetryPort::start`].
    pub fn start_with_config(
        instance: &str,
        config: &IpcConfig,
    ) -> Result<(TelemetryPort, LoopTelemetry)> {
        let (tx, mut rx) = rtrb::RingBuffer::<TelemetrySample>::new(QUEUE_LEN);
        let instance = instance.to_owned();
        let config = config.clone();
        // The publisher is not `Send`: it is made on its thread.
        let open = move || {
            TelemetryPublisher::create_with_config(&instance, &config).map(|p| {
                let service = p.service().to_owned();
                (p, service)
            })
        };
        let run = move |mut publisher: TelemetryPublisher, stop: &AtomicBool| {
            let mut stats = TelemetryStats::default();
            loop {
                // Read the flag first: what the loop queued before
                // stopping is then published below.
                let stopping = stop.load(Ordering::Acquire) || rx.is_abandoned();
                while let Ok(sample) = rx.pop() {
                    match publisher.publish(&sample) {
                        Ok(()) => stats.published += 1,
                        Err(e) => {
                            stats.errors += 1;
                            if stats.first_error.is_none() {
                                let text = e.to_string();
                                eprintln!("bbr: telemetry: {text}");
                                stats.first_error = Some(text);
                            }
                        }
                    }
                }
                if stopping {
                    return stats;
                }
                std::thread::sleep(POLL_PERIOD);
            }
        };
        let thread = PortThread::spawn("bbr-telemetry", "telemetry", open, run)?;
        Ok((
            TelemetryPort { thread },
            LoopTelemetry {
                queue: tx,
                dropped: 0,
            },
        ))
    }

    /// The service name.
    pub fn service(&self) -> &str {
        self.thread.service()
    }

    /// Publishes what is still queued, stops the thread and returns what it
    /// did.
    ///
    /// # Errors
    /// The thread panicked.
    pub fn stop(self) -> Result<TelemetryStats> {
        self.thread.stop()
    }
}

/// The telemetry code of a safety mode.
pub fn telemetry_mode(mode: Mode) -> bbr_telemetry::Mode {
    {
        match mode {
            Mode::Idle => bbr_telemetry::Mode::Idle,
            Mode::Armed => bbr_telemetry::Mode::Armed,
            Mode::Balancing => bbr_telemetry::Mode::Balancing,
            Mode::Stopped => bbr_telemetry::Mode::Stopped,
            Mode::Fault => bbr_telemetry::Mode::Fault,
        }
    }
}

/// The telemetry code of a fault.
pub fn fault_code(reason: &FaultReason) -> FaultCode {
    match reason {
        FaultReason::TiltLimit { .. } => FaultCode::TiltLimit,
        FaultReason::SensorSilent { .. } => FaultCode::SensorSilent,
        FaultReason::StaleData { .. } => FaultCode::StaleData,
        FaultReason::MotorFault { .. } => FaultCode::MotorFault,
        FaultReason::CurrentMismatch { .. } => FaultCode::CurrentMismatch,
        FaultReason::NonFinite => FaultCode::NonFinite,
        FaultReason::NonFiniteCurrent { .. } => FaultCode::NonFiniteCurrent,
        FaultReason::OverrunStreak { .. } => FaultCode::OverrunStreak,
        FaultReason::WheelSlip { .. } => FaultCode::WheelSlip,
    }
}

/// The telemetry code of the slip detector's finding.
pub fn slip_code(slip: Option<&WheelSlip>) -> SlipCode {
    match slip.map(|s| s.wheel) {
        None => SlipCode::None,
        Some(Some(0)) => SlipCode::Wheel1,
        Some(Some(1)) => SlipCode::Wheel2,
        Some(Some(2)) => SlipCode::Wheel3,
        // A slide names no wheel (and a wheel beyond the three is none).
        Some(_) => SlipCode::Slide,
    }
}

/// Fills a sample's `fault` and `fault_detail` from the safety state
/// machine's fault (none: code 0, empty text). Allocation-free: the reason
/// is formatted into a stack buffer, truncated to [`FAULT_DETAIL_LEN`].
pub fn set_fault(sample: &mut TelemetrySample, reason: Option<&FaultReason>) {
    use std::fmt::Write as _;

    /// A stack buffer that keeps the whole characters that fit.
    struct Fixed {
        buf: [u8; FAULT_DETAIL_LEN],
        len: usize,
    }
    impl std::fmt::Write for Fixed {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            let mut take = s.len().min(FAULT_DETAIL_LEN - self.len);
            while !s.is_char_boundary(take) {
                take -= 1;
            }
            self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
            self.len += take;
            Ok(())
        }
    }

    match reason {
        None => sample.set_fault(FaultCode::None, ""),
        Some(reason) => {
            let mut text = Fixed {
                buf: [0; FAULT_DETAIL_LEN],
                len: 0,
            };
            let _ = write!(text, "{reason}");
            let detail = std::str::from_utf8(&text.buf[..text.len]).unwrap_or("");
            sample.set_fault(fault_code(reason), detail);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_and_modes_map_to_their_telemetry_codes() {
        let mut s = TelemetrySample::ZERO;
        set_fault(
            &mut s,
            Some(&FaultReason::TiltLimit {
                tilt_rad: 0.4,
                limit_rad: 0.35,
            }),
        );
        assert_eq!(s.fault(), Ok(FaultCode::TiltLimit));
        assert_eq!(
            s.fault_detail_str(),
            "tilt 22.9 deg beyond the limit of 20.1 deg"
        );
        set_fault(&mut s, Some(&FaultReason::SensorSilent { sensor: "imu" }));
        assert_eq!(s.fault(), Ok(FaultCode::SensorSilent));
        assert_eq!(s.fault_detail_str(), "the imu link is silent");
        set_fault(
            &mut s,
            Some(&FaultReason::WheelSlip {
                wheel: Some(1),
                cause: "spin_up",
                accel_rad_s2: 812.4,
                spin_rad_s: 0.3,
            }),
        );
        assert_eq!(s.fault(), Ok(FaultCode::WheelSlip));
        assert_eq!(
            s.fault_detail_str(),
            "wheel 2 slips on the ball: it spun up at 812 rad/s^2"
        );
        let slip = |wheel| bbr_core::estimate::WheelSlip {
            wheel,
            cause: bbr_core::estimate::SlipCause::SpinUp,
            accel_rad_s2: 0.0,
            spin_rad_s: 0.0,
        };
        assert_eq!(slip_code(None), SlipCode::None);
        assert_eq!(slip_code(Some(&slip(Some(0)))), SlipCode::Wheel1);
        assert_eq!(slip_code(Some(&slip(Some(2)))), SlipCode::Wheel3);
        assert_eq!(slip_code(Some(&slip(None))), SlipCode::Slide);
        set_fault(&mut s, None);
        assert_eq!(s.fault(), Ok(FaultCode::None));
        assert_eq!(s.fault_detail_str(), "");
        assert_eq!(
            telemetry_mode(Mode::Balancing),
            bbr_telemetry::Mode::Balancing
        );
        assert_eq!(telemetry_mode(Mode::Fault).name(), "fault");
        assert_eq!(
            fault_code(&FaultReason::OverrunStreak { ticks: 5 }),
            FaultCode::OverrunStreak
        );
    }
}
