//! The robot over its serial lines, as the loop sees it: a [`RobotLink`]
//! on `bbr-io`'s IMU and motor links (or anything implementing their
//! traits).
//!
//! Per tick, [`SerialLink::sense`] drains the IMU samples that arrived since
//! the last tick into a buffer allocated at start and takes the newest motor
//! feedback; [`SerialLink::actuate`] hands the torque command to the motor
//! thread. Neither allocates, locks nor blocks (the `bbr-io` traits promise
//! the same). A tick without a new IMU sample carries `gyro_count` 0 (the
//! last sample in slot 0, for the log, marked as not new: the estimator
//! does not integrate it again) and counts it.

use bbr_io::{
    ImuReading, ImuSource, LinkFault, LinkHealth, MotorFeedbackSource, MotorSink, SendError,
    TorqueCommand,
};
use bbr_robot::frame::{MAX_GYRO_SAMPLES, SensorFrame};
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::LinkStatus;
use nalgebra::Vector3;
use std::time::Instant;

/// Commands sent before a tripped command watchdog in the motor feedback
/// counts as a fault (20 ticks, 100 ms: the drivers tripped it while the
/// daemon was starting, and clear it once commands flow).
const WATCHDOG_GRACE_COMMANDS: u64 = 20;
/// Feedback readings in a row with the command watchdog tripped that make
/// it a fault (20 ticks, 100 ms).
const WATCHDOG_FAULT_READINGS: u32 = 20;

/// What the link counted since it started (the links' own counters are in
/// their [`LinkHealth`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SerialLinkStats {
    /// Calls of `sense`.
    pub ticks: u64,
    /// IMU samples handed to the loop.
    pub imu_samples: u64,
    /// Ticks with no new IMU sample (the frame's `gyro_count` was 0).
    pub ticks_without_imu: u64,
    /// Ticks with more than one new IMU sample (the loop had fallen behind
    /// the IMU, or the samples came in a burst).
    pub ticks_with_several_imu: u64,
    /// Ticks before the first IMU sample (the frame was the default one).
    pub ticks_before_imu: u64,
    /// Ticks whose motor feedback was the same reading as the tick before.
    pub ticks_with_stale_feedback: u64,
    /// Ticks before the first motor feedback (wheel angles were zero).
    pub ticks_before_feedback: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// Commands refused: a torque was not finite (not sent).
    pub commands_not_finite: u64,
    /// Commands lost: the motor thread had stopped.
    pub commands_disconnected: u64,
    /// Ticks whose motor feedback carried a wheel or board fault.
    pub ticks_with_motor_faults: u64,
    /// The last non-zero fault bits seen: per wheel, and the board's.
    pub last_motor_faults: ([u32; 3], u32),
}

/// The loop's [`RobotLink`] over an IMU source and a motor link.
pub struct SerialLink<I, M> {
    imu: I,
    motors: M,
    start: Instant,
    start_monotonic_ns: u64,
    buf: [ImuReading; MAX_GYRO_SAMPLES],
    last_gyro: Vector3<f64>,
    last_accel: Vector3<f64>,
    have_imu: bool,
    newest_sample_at: Option<Instant>,
    newest_drained: usize,
    last_feedback_seq: Option<(u16, Instant)>,
    wheel_angle_rad: Vector3<f64>,
    rad_per_count: Option<f64>,
    enable: [bool; 3],
    stats: SerialLinkStats,
    motor_fault_bits: u32,
    watchdog_readings: u32,
    measured_current_a: Option<Vector3<f64>>,
    last_command_nm: Vector3<f64>,
    torque_constant_nm_a: Option<f64>,
}

impl<I, M> SerialLink<I, M>
where
    I: ImuSource,
    M: MotorFeedbackSource + MotorSink,
{
    /// A link over `imu` and `motors`; frame times count from `start`.
    /// `counts_per_rev` (the encoders' counts per wheel turn, where the
    /// backend has counts) only fills [`SensorFrame::encoder_counts`].
    pub fn new(imu: I, motors: M, start: Instant, counts_per_rev: Option<f64>) -> Self {
        let start_monotonic_ns = super::realtime_pacer::monotonic_now_ns()
            .saturating_sub(Instant::now().saturating_duration_since(start).as_nanos() as u64);
        Self {
            imu,
            motors,
            start,
            start_monotonic_ns,
            buf: [ImuReading::default(); MAX_GYRO_SAMPLES],
            last_gyro: Vector3::zeros(),
            last_accel: SensorFrame::default().accel_m_s2,
            have_imu: false,
            newest_sample_at: None,
            newest_drained: 0,
            last_feedback_seq: None,
            wheel_angle_rad: Vector3::zeros(),
            rad_per_count: counts_per_rev
                .filter(|c| c.is_finite() && *c > 0.0)
                .map(|c| std::f64::consts::TAU / c),
            enable: [true; 3],
            stats: SerialLinkStats::default(),
            motor_fault_bits: 0,
            watchdog_readings: 0,
            measured_current_a: None,
            last_command_nm: Vector3::zeros(),
            torque_constant_nm_a: None,
        }
    }

    /// The wheel torque per motor current \[N m/A\], so that the link can
    /// report the commanded current beside the measured one (the safety
    /// state machine's current check); without it no currents are reported.
    pub fn with_torque_constant(mut self, nm_per_a: f64) -> Self {
        self.torque_constant_nm_a = Some(nm_per_a).filter(|k| k.is_finite() && *k > 0.0);
        self
    }

    /// The counters so far.
    pub fn stats(&self) -> SerialLinkStats {
        self.stats
    }

    /// When the newest IMU sample of the last `sense` was received (`None`
    /// when that tick had none): for keeping the loop's phase to the IMU.
    pub fn newest_sample_at(&self) -> Option<Instant> {
        self.newest_sample_at
    }

    /// How many IMU samples the last `sense` drained (at most
    /// [`MAX_GYRO_SAMPLES`]).
    pub fn samples_last_tick(&self) -> usize {
        self.newest_drained
    }

    /// The IMU link's health at `now`.
    pub fn imu_health(&self, now: Instant) -> LinkHealth {
        self.imu.health(now)
    }

    /// The motor link's health at `now`.
    pub fn motor_health(&self, now: Instant) -> LinkHealth {
        self.motors.health(now)
    }

    /// Which motors the next commands power (default: all three).
    pub fn set_enabled(&mut self, enable: [bool; 3]) {
        self.enable = enable;
    }

    /// Sends "all motors off" now.
    pub fn release(&mut self) -> Result<(), SendError> {
        self.enable = [false; 3];
        self.motors.send(&TorqueCommand::OFF)
    }

    /// The IMU source and the motor link back.
    pub fn into_parts(self) -> (I, M) {
        (self.imu, self.motors)
    }

    fn read_imu(&mut self, frame: &mut SensorFrame) {
        let n = self.imu.drain(&mut self.buf);
        self.newest_drained = n;
        if n == 0 {
            self.newest_sample_at = None;
            if self.have_imu {
                self.stats.ticks_without_imu += 1;
            } else {
                self.stats.ticks_before_imu += 1;
            }
            // Nothing new: the last sample, marked as not new (the
            // estimator holds its attitude instead of integrating it twice).
            frame.gyro_rad_s[0] = self.last_gyro;
            frame.gyro_count = 0;
            frame.accel_m_s2 = self.last_accel;
            return;
        }
        if n > 1 {
            self.stats.ticks_with_several_imu += 1;
        }
        // The buffer holds MAX_GYRO_SAMPLES: more than that were discarded
        // by the IMU link, oldest first, and counted as its overruns.
        let used = &self.buf[..n];
        for (slot, r) in frame.gyro_rad_s.iter_mut().zip(used) {
            let g = r.sample.gyro_rad_s;
            *slot = Vector3::new(f64::from(g[0]), f64::from(g[1]), f64::from(g[2]));
        }
        frame.gyro_count = used.len();
        self.stats.imu_samples += used.len() as u64;
        let newest = &self.buf[n - 1];
        let a = newest.sample.accel_m_s2;
        self.last_accel = Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
        self.last_gyro = frame.gyro_rad_s[used.len() - 1];
        frame.accel_m_s2 = self.last_accel;
        self.newest_sample_at = Some(newest.received_at);
        self.have_imu = true;
    }

    fn read_motors(&mut self, frame: &mut SensorFrame) {
        match self.motors.latest() {
            None => self.stats.ticks_before_feedback += 1,
            Some(r) => {
                let id = (r.seq, r.received_at);
                if self.last_feedback_seq == Some(id) {
                    self.stats.ticks_with_stale_feedback += 1;
                }
                self.last_feedback_seq = Some(id);
                self.wheel_angle_rad = Vector3::from(r.wheel_angle_rad);
                let mut bits = r
                    .wheel_faults
                    .iter()
                    .fold(r.board_faults, |acc, &f| acc | f);
                // A tripped command watchdog is the drivers' answer to our
                // own silence: before the loop's commands have reached them
                // (the start), or while the loop stalled (counted as its
                // overruns). It is a fault when it lasts.
                let watchdog = bbr_io::protocol::motor::board_fault::WATCHDOG;
                self.watchdog_readings = if bits & watchdog != 0 {
                    self.watchdog_readings + 1
                } else {
                    0
                };
                if self.stats.commands_sent < WATCHDOG_GRACE_COMMANDS
                    || self.watchdog_readings < WATCHDOG_FAULT_READINGS
                {
                    bits &= !watchdog;
                }
                self.motor_fault_bits = bits;
                self.measured_current_a = r
                    .current_a
                    .map(|c| Vector3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])));
                if r.wheel_faults.iter().any(|&f| f != 0) || r.board_faults != 0 {
                    self.stats.ticks_with_motor_faults += 1;
                    self.stats.last_motor_faults = (r.wheel_faults, r.board_faults);
                }
            }
        }
        frame.wheel_angle_rad = self.wheel_angle_rad;
        if let Some(k) = self.rad_per_count {
            frame.encoder_counts = [0, 1, 2].map(|i| (self.wheel_angle_rad[i] / k).round() as i64);
        }
    }
}

impl<I, M> RobotLink for SerialLink<I, M>
where
    I: ImuSource,
    M: MotorFeedbackSource + MotorSink,
{
    fn sense(&mut self) -> SensorFrame {
        let now = Instant::now();
        self.stats.ticks += 1;
        let mut frame = SensorFrame {
            t_ns: u64::try_from(now.saturating_duration_since(self.start).as_nanos())
                .unwrap_or(u64::MAX),
            truth: None,
            ..SensorFrame::default()
        };
        self.read_imu(&mut frame);
        self.read_motors(&mut frame);
        frame
    }

    fn status(&mut self) -> LinkStatus {
        let now = Instant::now();
        // A link whose frames (heartbeats) come without fresh data is
        // stale; any other link fault (silent, port down) is silence.
        let (mut silent_sensor, mut stale_sensor) = (None, None);
        for (name, fault) in [
            ("imu", self.imu.health(now).fault),
            ("motors", self.motors.health(now).fault),
        ] {
            match fault {
                None => {}
                Some(LinkFault::Stale { .. }) => {
                    stale_sensor = stale_sensor.or(Some(name));
                }
                Some(_) => silent_sensor = silent_sensor.or(Some(name)),
            }
        }
        let currents_a = match (self.torque_constant_nm_a, self.measured_current_a) {
            (Some(k), Some(measured)) => Some((self.last_command_nm / k, measured)),
            _ => None,
        };
        LinkStatus {
            silent_sensor,
            stale_sensor,
            motor_fault_bits: self.motor_fault_bits,
            currents_a,
        }
    }

    fn newest_sample_monotonic_ns(&self) -> Option<u64> {
        // `Instant` reads CLOCK_MONOTONIC on Linux: its offset from `start`
        // plus the start's own reading.
        self.newest_sample_at.map(|at| {
            let since = at.saturating_duration_since(self.start).as_nanos() as u64;
            self.start_monotonic_ns.saturating_add(since)
        })
    }

    fn release(&mut self) {
        self.last_command_nm = Vector3::zeros();
        if SerialLink::release(self).is_err() {
            self.stats.commands_disconnected += 1;
        }
    }

    fn actuate(&mut self, wheel_nm: &Vector3<f64>) {
        self.last_command_nm = *wheel_nm;
        let cmd = TorqueCommand {
            torque_nm: [wheel_nm[0] as f32, wheel_nm[1] as f32, wheel_nm[2] as f32],
            enable: self.enable,
        };
        match self.motors.send(&cmd) {
            Ok(()) => self.stats.commands_sent += 1,
            Err(SendError::NotFinite { .. }) => self.stats.commands_not_finite += 1,
            Err(SendError::Disconnected) => self.stats.commands_disconnected += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bbr_io::protocol::ImuSample;
    use bbr_io::{LinkMonitor, MotorReading};
    use std::collections::VecDeque;

    #[derive(Default)]
    struct FakeImu {
        queue: VecDeque<ImuReading>,
    }

    impl LinkMonitor for FakeImu {
        fn health(&self, _: Instant) -> LinkHealth {
            LinkHealth {
                fault: None,
                counters: Default::default(),
                last_frame_at: None,
                last_data_at: None,
                device_status: None,
            }
        }
    }

    impl ImuSource for FakeImu {
        fn drain(&mut self, out: &mut [ImuReading]) -> usize {
            while self.queue.len() > out.len() {
                self.queue.pop_front();
            }
            let n = self.queue.len();
            for (slot, r) in out.iter_mut().zip(self.queue.drain(..)) {
                *slot = r;
            }
            n
        }
    }

    #[derive(Default)]
    struct FakeMotors {
        reading: Option<MotorReading>,
        sent: Vec<TorqueCommand>,
    }

    impl LinkMonitor for FakeMotors {
        fn health(&self, now: Instant) -> LinkHealth {
            FakeImu::default().health(now)
        }
    }

    impl MotorFeedbackSource for FakeMotors {
        fn latest(&mut self) -> Option<MotorReading> {
            self.reading
        }
    }

    impl MotorSink for FakeMotors {
        fn send(&mut self, cmd: &TorqueCommand) -> Result<(), SendError> {
            if let Some(i) = cmd.torque_nm.iter().position(|t| !t.is_finite()) {
                return Err(SendError::NotFinite { wheel: i + 1 });
            }
            self.sent.push(*cmd);
            Ok(())
        }
    }

    fn sample(g: f32, a: f32) -> ImuReading {
        ImuReading {
            sample: ImuSample {
                gyro_rad_s: [g, -g, 0.0],
                accel_m_s2: [a, 0.0, 9.81],
                temperature_c: 25.0,
                averaged: 4,
            },
            ..ImuReading::default()
        }
    }

    #[test]
    fn drains_repeats_and_counts() {
        let start = Instant::now();
        let mut link = SerialLink::new(
            FakeImu::default(),
            FakeMotors::default(),
            start,
            Some(4096.0),
        );
        // Nothing yet: no new sample.
        let f = link.sense();
        assert_eq!(f.gyro_count, 0);
        assert_eq!(f.truth, None);
        assert_eq!(link.stats().ticks_before_imu, 1);
        assert_eq!(link.stats().ticks_before_feedback, 1);

        link.imu.queue.extend([sample(0.1, 1.0), sample(0.2, 2.0)]);
        link.motors.reading = Some(MotorReading {
            wheel_angle_rad: [std::f64::consts::PI, 0.0, -1.0],
            ..MotorReading::default()
        });
        let f = link.sense();
        assert_eq!(f.gyro_count, 2);
        assert!((f.gyro_rad_s[0][0] - 0.1).abs() < 1e-6);
        assert!((f.gyro_rad_s[1][1] + 0.2).abs() < 1e-6);
        assert!((f.accel_m_s2[0] - 2.0).abs() < 1e-6);
        assert_eq!(f.wheel_angle_rad[0], std::f64::consts::PI);
        assert_eq!(f.encoder_counts[0], 2048);
        assert!(link.newest_sample_at().is_some());

        // No new sample: the last one again, marked as not new, counted.
        let f = link.sense();
        assert_eq!(f.gyro_count, 0);
        assert!((f.gyro_rad_s[0][0] - 0.2).abs() < 1e-6);
        assert!((f.accel_m_s2[0] - 2.0).abs() < 1e-6);
        assert_eq!(link.newest_sample_at(), None);
        let s = link.stats();
        assert_eq!(
            (
                s.ticks,
                s.imu_samples,
                s.ticks_without_imu,
                s.ticks_with_several_imu
            ),
            (3, 2, 1, 1)
        );
        assert_eq!(s.ticks_with_stale_feedback, 1);

        // More than a frame holds: the newest are kept.
        link.imu
            .queue
            .extend((0..40).map(|k| sample(k as f32, 0.0)));
        let f = link.sense();
        assert_eq!(f.gyro_count, MAX_GYRO_SAMPLES);
        assert_eq!(f.gyro_latest()[0], 39.0);
        assert_eq!(f.gyro_samples()[0][0], 8.0);

        link.actuate(&Vector3::new(0.5, -0.25, 1.0));
        link.actuate(&Vector3::new(f64::NAN, 0.0, 0.0));
        link.release().unwrap();
        let (_, motors) = link.into_parts();
        assert_eq!(
            motors.sent,
            [
                TorqueCommand {
                    torque_nm: [0.5, -0.25, 1.0],
                    enable: [true; 3]
                },
                TorqueCommand::OFF
            ]
        );
    }
}
