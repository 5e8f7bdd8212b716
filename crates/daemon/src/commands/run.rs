//! `bbr run`: the control loop over the robot's serial lines, in real time.
//!
//! A **minimal** version of the daemon (issue 7): it loads the
//! configuration, builds the loop as `bbr sim` does
//! ([`build_loop`]), opens the IMU and motor links (`bbr-io`), waits for
//! the first IMU sample and motor feedback, and runs the loop at the
//! configuration's rate (200 Hz) on absolute deadlines, keeping station at
//! the start position. It stops at `--duration`, on SIGINT or SIGTERM, when
//! a link faults (silent past its timeout, or its port lost), or when the
//! estimated tilt passes `--max-tilt-deg`; then it lets the motors go and
//! prints a summary: ticks, IMU samples missed, deadlines, link counters
//! and the estimated tilt's peak.
//!
//! The ticks are kept half a period after the IMU's samples arrive (a
//! phase lock that moves each deadline by at most 100 µs), so that jitter
//! on either side does not make a tick find no sample or two.
//!
//! **Missing** (the full daemon is a later issue): the safety state machine
//! (arming, fault reactions with recovery, a supervised start), iceoryx2
//! telemetry, MCAP logging, the rest of the real-time set-up (mlockall, CPU
//! pinning; SCHED_FIFO only with `--realtime-priority`), a `[serial]`
//! section in the configuration (ports and settings come from the command
//! line here), the IMU's mounting rotation (its axes are taken as the
//! body's), and references other than station keeping.

use super::model::ModelArgs;
use crate::runtime::assemble::{LoopChoices, build_loop};
use crate::runtime::control_loop::ControllerKind;
use crate::runtime::estimator::EstimatorKind;
use crate::runtime::link::RobotLink;
use crate::runtime::serial_link::{SerialLink, SerialLinkStats};
use crate::sim::virtual_robot::board_counts_per_rev;
use anyhow::{Context, Result, bail};
use bbr_core::control::{Reference, StateVector};
use bbr_io::{
    ImuConfig, ImuLink, ImuReading, ImuSource, LinkCounters, MotorBoardConfig, MotorFeedbackSource,
    MotorLink, MotorsConfig, OdriveAxisConfig, OdriveConfig, SerialPortConfig,
};
use bbr_plant::sensors::profile::SensorProfile;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A frame later than this after the previous one is counted late \[ms\].
const LINK_LATE_MS: u64 = 8;
/// How long to wait for the first IMU sample and motor feedback.
const START_TIMEOUT: Duration = Duration::from_secs(3);
/// The largest move of one deadline by the phase lock.
const MAX_PHASE_STEP: Duration = Duration::from_micros(100);
/// The lateness histogram's bin \[µs\] and its number of bins (the last
/// holds everything beyond).
const BIN_US: u64 = 10;
const BINS: usize = 1001;

/// The controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum RunController {
    /// The LQR.
    Lqr,
    /// The SISO cascade.
    Siso,
    /// The model-predictive position controller (`[mpc]`; the planner on
    /// its own thread), tracked by the LQR.
    Mpc,
}

/// The estimator on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum RunEstimator {
    /// The complementary filter and odometry (the thesis).
    Complementary,
    /// The Kalman filters.
    Kalman,
}

/// The motor drivers on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MotorDriver {
    /// The motor board of docs/protocol.md (one port).
    Board,
    /// ODrives (two ports: wheels 1, 2 on axes 0, 1 of the first, wheel 3 on
    /// axis 0 of the second; or three ports, axis 0 of each).
    Odrive,
}

/// `bbr run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The IMU board's serial port, e.g. /dev/ttyUSB0 (default: the config's
    /// `[serial]` section; with --imu, --motors is needed too).
    #[arg(long, requires = "motors")]
    imu: Option<String>,
    /// The motor drivers' serial port(s): the motor board's, or the ODrives'
    /// (comma-separated or repeated).
    #[arg(long, value_delimiter = ',', requires = "imu")]
    motors: Vec<String>,
    /// The motor drivers.
    #[arg(long, value_enum, default_value = "board")]
    motor_driver: MotorDriver,
    /// Baud rate of every port [bit/s].
    #[arg(long, default_value_t = 460_800)]
    baud: u32,
    /// Encoder counts per wheel turn that the motor board reports (default:
    /// the `thesis` sensor profile's, 56463).
    #[arg(long)]
    counts_per_rev: Option<u32>,
    /// How long to run [s] (default: until SIGINT or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// The controller.
    #[arg(long, value_enum, default_value = "lqr")]
    controller: RunController,
    /// The estimator.
    #[arg(long, value_enum, default_value = "complementary")]
    estimator: RunEstimator,
    /// A link with no good frame for this long is faulted: the loop lets the
    /// motors go and stops [ms].
    #[arg(long, default_value_t = 50)]
    link_timeout_ms: u64,
    /// Let the motors go and stop when the estimated tilt passes this [deg].
    #[arg(long, default_value_t = 20.0)]
    max_tilt_deg: f64,
    /// Run the loop and the serial threads under SCHED_FIFO at this priority
    /// (1 to 99; needs root or CAP_SYS_NICE, else a warning).
    #[arg(long)]
    realtime_priority: Option<i32>,
    /// Write the summary as JSON to this file, or - for standard output.
    #[arg(long)]
    summary_json: Option<String>,
}

/// A link's counters, for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CountersSummary {
    /// Good frames (or ODrive replies).
    pub frames_ok: u64,
    /// Frames dropped, all causes.
    pub dropped: u64,
    /// … of which failed the CRC or checksum.
    pub crc_errors: u64,
    /// … of which were badly framed.
    pub framing_errors: u64,
    /// Good frames out of sequence.
    pub out_of_sequence: u64,
    /// Frames lost on the way (sequence gaps).
    pub missed: u64,
    /// Frames later than 8 ms after the previous one.
    pub late: u64,
    /// Frames of a kind the link does not use.
    pub unexpected: u64,
    /// IMU samples the serial thread could not queue.
    pub queue_full: u64,
    /// IMU samples the loop discarded (more than a tick holds).
    pub overruns: u64,
    /// ODrive requests without a reply in time.
    pub no_reply: u64,
    /// Times the port was reopened.
    pub reopens: u64,
}

impl From<LinkCounters> for CountersSummary {
    fn from(c: LinkCounters) -> Self {
        Self {
            frames_ok: c.frames_ok,
            dropped: c.dropped,
            crc_errors: c.crc_errors,
            framing_errors: c.framing_errors,
            out_of_sequence: c.out_of_sequence,
            missed: c.missed,
            late: c.late,
            unexpected: c.unexpected,
            queue_full: c.queue_full,
            overruns: c.overruns,
            no_reply: c.no_reply,
            reopens: c.reopens,
        }
    }
}

/// The loop's timing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DeadlineSummary {
    /// Deadlines skipped because the loop was more than a period behind.
    pub missed: u64,
    /// Ticks that started more than 1 ms after their deadline.
    pub late_over_1ms: u64,
    /// Median of the ticks' start after their deadline \[µs\].
    pub lateness_p50_us: f64,
    /// 99th percentile of it \[µs\].
    pub lateness_p99_us: f64,
    /// The largest \[µs\].
    pub lateness_max_us: f64,
    /// The mean time of one tick's work (sense, estimate, control, send) \[µs\].
    pub compute_mean_us: f64,
    /// The longest \[µs\].
    pub compute_max_us: f64,
    /// The mean time from the newest IMU sample's arrival to the tick \[µs\]
    /// (the phase lock aims at half a period).
    pub imu_phase_mean_us: f64,
}

/// What `bbr run` prints at the end.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The controller.
    pub controller: &'static str,
    /// The estimator.
    pub estimator: &'static str,
    /// The motor drivers.
    pub motor_driver: MotorDriver,
    /// The IMU's port.
    pub imu_port: String,
    /// The motors' ports.
    pub motor_ports: Vec<String>,
    /// Why the loop stopped: `duration`, `signal`, `tilt limit`, or the fault.
    pub stopped_by: String,
    /// Wall-clock time the loop ran \[s\].
    pub duration_s: f64,
    /// The loop rate \[Hz\].
    pub rate_hz: f64,
    /// Ticks run.
    pub ticks: u64,
    /// IMU samples the loop used.
    pub imu_samples: u64,
    /// Ticks without a new IMU sample (the last one was repeated).
    pub ticks_without_imu: u64,
    /// Ticks with more than one new IMU sample.
    pub ticks_with_several_imu: u64,
    /// Ticks whose motor feedback was not newer than the tick before's.
    pub ticks_with_stale_feedback: u64,
    /// Ticks whose motor feedback carried a fault.
    pub ticks_with_motor_faults: u64,
    /// Commands the motor link refused or could not take.
    pub commands_not_sent: u64,
    /// The fraction of ticks whose torque the allocation limited.
    pub saturated_fraction: f64,
    /// The estimated tilt's peak \[deg\].
    pub peak_estimated_tilt_deg: f64,
    /// The estimated tilt's RMS \[deg\].
    pub rms_estimated_tilt_deg: f64,
    /// The timing.
    pub deadlines: DeadlineSummary,
    /// The IMU link's counters.
    pub imu_link: CountersSummary,
    /// The motor link's counters.
    pub motor_link: CountersSummary,
}

/// The loop's timing statistics, in memory allocated at start.
struct Timing {
    lateness_bins: Box<[u32; BINS]>,
    lateness_max: Duration,
    late_over_1ms: u64,
    missed: u64,
    compute_sum: Duration,
    compute_max: Duration,
    phase_sum_ns: i128,
    phase_count: u64,
}

impl Timing {
    fn new() -> Self {
        Self {
            lateness_bins: Box::new([0; BINS]),
            lateness_max: Duration::ZERO,
            late_over_1ms: 0,
            missed: 0,
            compute_sum: Duration::ZERO,
            compute_max: Duration::ZERO,
            phase_sum_ns: 0,
            phase_count: 0,
        }
    }

    fn add_lateness(&mut self, late: Duration) {
        let bin = (late.as_micros() / u128::from(BIN_US)).min(BINS as u128 - 1) as usize;
        self.lateness_bins[bin] += 1;
        self.lateness_max = self.lateness_max.max(late);
        if late > Duration::from_millis(1) {
            self.late_over_1ms += 1;
        }
    }

    fn percentile_us(&self, q: f64) -> f64 {
        let total: u64 = self.lateness_bins.iter().map(|&c| u64::from(c)).sum();
        if total == 0 {
            return 0.0;
        }
        let want = (q * total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, &c) in self.lateness_bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                // The bin's upper edge.
                return ((i as u64 + 1) * BIN_US) as f64;
            }
        }
        self.lateness_max.as_secs_f64() * 1e6
    }

    fn summary(&self, ticks: u64) -> DeadlineSummary {
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        DeadlineSummary {
            missed: self.missed,
            late_over_1ms: self.late_over_1ms,
            lateness_p50_us: self.percentile_us(0.5),
            lateness_p99_us: self.percentile_us(0.99),
            lateness_max_us: us(self.lateness_max),
            compute_mean_us: if ticks > 0 {
                us(self.compute_sum) / ticks as f64
            } else {
                0.0
            },
            compute_max_us: us(self.compute_max),
            imu_phase_mean_us: if self.phase_count > 0 {
                self.phase_sum_ns as f64 / self.phase_count as f64 * 1e-3
            } else {
                0.0
            },
        }
    }
}

/// Puts the calling thread, and the threads it starts from now on, under
/// the real-time policy SCHED_FIFO at `priority` (1 to 99). Needs root or
/// CAP_SYS_NICE; the error says why not.
pub(crate) fn set_realtime_priority(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler reads the sched_param it is given and
    // nothing else; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// A flag that SIGINT and SIGTERM set, for a loop to poll; a second signal
/// while it is set ends the process at once (exit status 1).
pub(crate) fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&stop))
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&stop)))
            .context("cannot install the signal handlers")?;
    }
    Ok(stop)
}

/// Applies `--realtime-priority`, or says on standard error why it could not.
pub(crate) fn apply_realtime_priority(command: &str, priority: Option<i32>) -> Result<()> {
    let Some(p) = priority else { return Ok(()) };
    if !(1..=99).contains(&p) {
        bail!("--realtime-priority must be 1 to 99, got {p}");
    }
    if let Err(e) = set_realtime_priority(p) {
        eprintln!("{command}: warning: SCHED_FIFO priority {p} refused ({e}); running without");
    }
    Ok(())
}

/// `a − b` in ns, signed.
fn signed_ns(a: Instant, b: Instant) -> i128 {
    if a >= b {
        (a - b).as_nanos() as i128
    } else {
        -((b - a).as_nanos() as i128)
    }
}

/// `t` moved by `ns` (either way).
fn shifted(t: Instant, ns: i128) -> Instant {
    let d = Duration::from_nanos(ns.unsigned_abs().min(u128::from(u64::MAX)) as u64);
    if ns >= 0 { t + d } else { t - d }
}

fn check_port(what: &str, path: &str) -> Result<()> {
    if !Path::new(path).exists() {
        bail!("the {what} port {path} does not exist (is the device plugged in?)");
    }
    Ok(())
}

fn motors_config(args: &RunArgs, counts_per_rev: u32) -> Result<MotorsConfig> {
    let port = |p: &String| SerialPortConfig::new(p, args.baud);
    Ok(match args.motor_driver {
        MotorDriver::Board => {
            let [path] = args.motors.as_slice() else {
                bail!(
                    "--motors: the motor board has one port, {} given",
                    args.motors.len()
                );
            };
            MotorsConfig::Board(MotorBoardConfig {
                port: port(path),
                timeout_ms: args.link_timeout_ms,
                late_ms: Some(LINK_LATE_MS),
                counts_per_rev,
                heartbeat_ms: 50,
            })
        }
        MotorDriver::Odrive => {
            let axis = |port: usize, axis: u8| OdriveAxisConfig {
                port,
                axis,
                invert: false,
            };
            let wheels = match args.motors.len() {
                2 => [axis(0, 0), axis(0, 1), axis(1, 0)],
                3 => [axis(0, 0), axis(1, 0), axis(2, 0)],
                n => bail!("--motors: three wheels need two or three ODrive ports, {n} given"),
            };
            let mut cfg = OdriveConfig::new(
                args.motors.iter().map(port).collect(),
                wheels,
                args.link_timeout_ms,
            );
            cfg.late_ms = Some(LINK_LATE_MS);
            MotorsConfig::Odrive(cfg)
        }
    })
}

/// Waits until the IMU has sent a sample after an empty drain (a fresh one,
/// not a backlog) and the motors a reading; returns the sample's arrival.
fn wait_for_data(
    imu: &mut ImuLink,
    motors: &mut MotorLink,
    args: &RunArgs,
    imu_path: &str,
) -> Result<Instant> {
    let start = Instant::now();
    let mut buf = [ImuReading::default(); 16];
    let mut drained_empty = false;
    let mut got_imu = false;
    loop {
        let n = imu.drain(&mut buf);
        got_imu |= n > 0;
        if n == 0 {
            drained_empty = true;
        } else if drained_empty && motors.latest().is_some() {
            return Ok(buf[n - 1].received_at);
        }
        if start.elapsed() > START_TIMEOUT {
            if got_imu {
                bail!(
                    "no motor feedback on {} within {} s",
                    args.motors.join(", "),
                    START_TIMEOUT.as_secs()
                );
            }
            bail!(
                "no IMU sample on {} within {} s",
                imu_path,
                START_TIMEOUT.as_secs()
            );
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn print_summary(s: &RunSummary) {
    let d = &s.deadlines;
    println!(
        "bbr run: {} with {} ({} estimator) over {} and {}, {:.1} s at {:.0} Hz, stopped by {}",
        s.motor_driver_name(),
        s.controller,
        s.estimator,
        s.imu_port,
        s.motor_ports.join(", "),
        s.duration_s,
        s.rate_hz,
        s.stopped_by
    );
    println!(
        "  ticks:                {} ({} IMU samples; {} ticks without one, {} with several)",
        s.ticks, s.imu_samples, s.ticks_without_imu, s.ticks_with_several_imu
    );
    println!(
        "  deadlines:            {} missed, {} late > 1 ms; lateness p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        d.missed, d.late_over_1ms, d.lateness_p50_us, d.lateness_p99_us, d.lateness_max_us
    );
    println!(
        "  tick work:            mean {:.1} us, max {:.1} us; IMU sample {:.0} us before the tick",
        d.compute_mean_us, d.compute_max_us, d.imu_phase_mean_us
    );
    println!(
        "  estimated tilt:       peak {:.3} deg, RMS {:.3} deg; saturated {:.1}% of the ticks",
        s.peak_estimated_tilt_deg,
        s.rms_estimated_tilt_deg,
        s.saturated_fraction * 100.0
    );
    let link = |name: &str, c: &CountersSummary| {
        println!(
            "  {name:<22}{} ok, {} dropped, {} missed, {} late, {} overruns, {} no reply, {} reopens",
            c.frames_ok, c.dropped, c.missed, c.late, c.overruns, c.no_reply, c.reopens
        );
    };
    link("IMU link:", &s.imu_link);
    link("motor link:", &s.motor_link);
    println!(
        "  motor feedback:       {} ticks stale, {} with faults; {} commands not sent",
        s.ticks_with_stale_feedback, s.ticks_with_motor_faults, s.commands_not_sent
    );
}

impl RunSummary {
    fn motor_driver_name(&self) -> &'static str {
        match self.motor_driver {
            MotorDriver::Board => "motor board",
            MotorDriver::Odrive => "ODrives",
        }
    }
}

/// Why the loop stopped.
enum Stop {
    Duration,
    Signal,
    Tilt(f64),
    Fault(String),
}

/// Runs `bbr run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration must be a positive number of seconds, got {d}");
        }
    }
    if !(args.max_tilt_deg.is_finite() && args.max_tilt_deg > 0.0) {
        bail!("--max-tilt-deg must be positive, got {}", args.max_tilt_deg);
    }
    if args.link_timeout_ms <= LINK_LATE_MS {
        bail!(
            "--link-timeout-ms must be above {LINK_LATE_MS} ms, got {}",
            args.link_timeout_ms
        );
    }
    let loaded = args.model.load()?;
    let profile = SensorProfile::thesis();
    let choices = LoopChoices {
        controller: match args.controller {
            RunController::Lqr => ControllerKind::Lqr,
            RunController::Siso => ControllerKind::Siso,
            RunController::Mpc => ControllerKind::Mpc,
        },
        mpc: loaded.config.mpc.clone(),
        estimator: match args.estimator {
            RunEstimator::Complementary => EstimatorKind::Complementary,
            RunEstimator::Kalman => EstimatorKind::Kalman,
        },
        ..LoopChoices::default()
    };
    let lqr = &loaded.config.lqr;
    let mut control = build_loop(&loaded.model, lqr, &choices, &profile)?;
    let rate_hz = lqr.loop_rate_hz;
    let period = Duration::from_nanos((1e9 / rate_hz).round() as u64);

    let (imu_cfg, motors_cfg) = match (&args.imu, &loaded.config.serial) {
        (Some(imu), _) => {
            let counts_per_rev = args
                .counts_per_rev
                .unwrap_or_else(|| board_counts_per_rev(&profile));
            let imu_cfg = ImuConfig {
                port: SerialPortConfig::new(imu, args.baud),
                timeout_ms: args.link_timeout_ms,
                late_ms: Some(LINK_LATE_MS),
                queue_len: 64,
            };
            (imu_cfg, motors_config(args, counts_per_rev)?)
        }
        (None, Some(serial)) => (serial.imu.clone(), serial.motors.clone()),
        (None, None) => {
            bail!("no serial ports: give --imu and --motors, or a [serial] section in the config")
        }
    };
    check_port("IMU", &imu_cfg.port.path)?;
    let (motor_paths, counts_per_rev): (Vec<&str>, Option<u32>) = match &motors_cfg {
        MotorsConfig::Board(b) => (vec![b.port.path.as_str()], Some(b.counts_per_rev)),
        MotorsConfig::Odrive(o) => (o.ports.iter().map(|p| p.path.as_str()).collect(), None),
    };
    for p in motor_paths {
        check_port("motor", p)?;
    }
    // Before the serial threads start: they inherit the policy.
    apply_realtime_priority("bbr run", args.realtime_priority)?;
    let mut imu = ImuLink::start(&imu_cfg).context("the IMU link")?;
    let mut motors = MotorLink::start(&motors_cfg).context("the motor link")?;

    let stop = stop_on_signals()?;
    let imu_path = imu_cfg.port.path.clone();
    let first_sample_at = wait_for_data(&mut imu, &mut motors, args, &imu_path)?;
    let counts = counts_per_rev.map(f64::from);
    let mut link = SerialLink::new(imu, motors, Instant::now(), counts);

    let end_ticks = args.duration.map(|d| (d * rate_hz).round() as u64);
    let max_tilt = args.max_tilt_deg.to_radians();
    let reference = Reference::default();
    let no_offset = StateVector::zeros();
    let half_ns = period.as_nanos() as i128 / 2;
    let mut timing = Timing::new();
    let (mut peak_tilt, mut sum_tilt2, mut saturated) = (0.0f64, 0.0f64, 0u64);
    // The first tick half a period after a fresh sample.
    let mut deadline = shifted(first_sample_at, half_ns);
    while deadline < Instant::now() {
        deadline += period;
    }
    let started = Instant::now();
    let mut ticks: u64 = 0;
    let stopped = loop {
        if end_ticks.is_some_and(|n| ticks >= n) {
            break Stop::Duration;
        }
        if stop.load(Ordering::Relaxed) {
            break Stop::Signal;
        }
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let woke = Instant::now();
        timing.add_lateness(woke.saturating_duration_since(deadline));
        let frame = link.sense();
        let out = control.tick(&frame, &reference, &no_offset);
        link.actuate(&out.wheel_nm);
        let done = Instant::now();
        let work = done.saturating_duration_since(woke);
        timing.compute_sum += work;
        timing.compute_max = timing.compute_max.max(work);
        ticks += 1;

        let tilt = (out.estimate[2].cos() * out.estimate[3].cos())
            .clamp(-1.0, 1.0)
            .acos();
        peak_tilt = peak_tilt.max(tilt);
        sum_tilt2 += tilt * tilt;
        saturated += u64::from(out.saturated);
        if !tilt.is_finite() || tilt > max_tilt {
            break Stop::Tilt(tilt.to_degrees());
        }
        if let Some(f) = link.imu_health(woke).fault {
            let t = woke.saturating_duration_since(started).as_secs_f64();
            break Stop::Fault(format!("IMU link on {imu_path} at {t:.2} s: {f}"));
        }
        if let Some(f) = link.motor_health(woke).fault {
            let t = woke.saturating_duration_since(started).as_secs_f64();
            break Stop::Fault(format!(
                "motor link on {} at {t:.2} s: {f}",
                args.motors.join(", ")
            ));
        }

        // The next deadline, moved towards half a period after the IMU's
        // newest sample.
        let mut next = deadline + period;
        if let Some(at) = link.newest_sample_at() {
            let phase = signed_ns(deadline, at);
            timing.phase_sum_ns += phase;
            timing.phase_count += 1;
            let max = MAX_PHASE_STEP.as_nanos() as i128;
            let step = ((phase - half_ns) / 8).clamp(-max, max);
            next = shifted(next, -step);
        }
        // More than a period behind: skip the deadlines already past
        // rather than run ticks back to back.
        while next + period < done {
            next += period;
            timing.missed += 1;
        }
        deadline = next;
    };
    let duration_s = started.elapsed().as_secs_f64();
    let _ = link.release();
    let now = Instant::now();
    let imu_health = link.imu_health(now);
    let motor_health = link.motor_health(now);
    let stats: SerialLinkStats = link.stats();
    // Dropping the links sends a last "all motors off" and stops their threads.
    drop(link);

    let stopped_by = match &stopped {
        Stop::Duration => "duration".to_string(),
        Stop::Signal => "signal".to_string(),
        Stop::Tilt(t) => format!("tilt limit ({t:.1} deg)"),
        Stop::Fault(f) => f.clone(),
    };
    let summary = RunSummary {
        controller: choices.controller.name(),
        estimator: choices.estimator.name(),
        motor_driver: args.motor_driver,
        imu_port: imu_path.clone(),
        motor_ports: args.motors.clone(),
        stopped_by,
        duration_s,
        rate_hz,
        ticks,
        imu_samples: stats.imu_samples,
        ticks_without_imu: stats.ticks_without_imu,
        ticks_with_several_imu: stats.ticks_with_several_imu,
        ticks_with_stale_feedback: stats.ticks_with_stale_feedback,
        ticks_with_motor_faults: stats.ticks_with_motor_faults,
        commands_not_sent: stats.commands_not_finite + stats.commands_disconnected,
        saturated_fraction: if ticks > 0 {
            saturated as f64 / ticks as f64
        } else {
            0.0
        },
        peak_estimated_tilt_deg: peak_tilt.to_degrees(),
        rms_estimated_tilt_deg: if ticks > 0 {
            (sum_tilt2 / ticks as f64).sqrt().to_degrees()
        } else {
            0.0
        },
        deadlines: timing.summary(ticks),
        imu_link: imu_health.counters.into(),
        motor_link: motor_health.counters.into(),
    };
    match args.summary_json.as_deref() {
        Some("-") => println!("{}", serde_json::to_string_pretty(&summary)?),
        Some(path) => {
            std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
                .with_context(|| format!("cannot write {path}"))?;
            print_summary(&summary);
        }
        None => print_summary(&summary),
    }
    match stopped {
        Stop::Duration | Stop::Signal => Ok(ExitCode::SUCCESS),
        Stop::Tilt(t) => {
            bail!(
                "stopped: the estimated tilt reached {t:.1} deg (limit {} deg)",
                args.max_tilt_deg
            )
        }
        Stop::Fault(f) => bail!("stopped: {f}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_time_arithmetic() {
        let t = Instant::now();
        let later = t + Duration::from_micros(5);
        assert_eq!(signed_ns(later, t), 5000);
        assert_eq!(signed_ns(t, later), -5000);
        assert_eq!(shifted(t, 5000), later);
        assert_eq!(shifted(later, -5000), t);
    }

    #[test]
    fn lateness_percentiles() {
        let mut t = Timing::new();
        for us in 0..100 {
            t.add_lateness(Duration::from_micros(us));
        }
        t.add_lateness(Duration::from_millis(20));
        let s = t.summary(101);
        // Upper bin edges: conservative by at most one bin (10 µs).
        assert_eq!(s.lateness_p50_us, 60.0);
        assert_eq!(s.lateness_p99_us, 100.0);
        assert_eq!(s.late_over_1ms, 1);
        assert!((s.lateness_max_us - 20_000.0).abs() < 1e-6);
    }

    #[test]
    fn motor_ports_are_checked() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            run: RunArgs,
        }
        let parse = |a: &[&str]| Cli::try_parse_from(a).unwrap().run;
        let args = parse(&["x", "--imu", "/a", "--motors", "/b,/c"]);
        assert!(motors_config(&args, 4096).is_err());
        let args = parse(&[
            "x",
            "--imu",
            "/a",
            "--motors",
            "/b,/c",
            "--motor-driver",
            "odrive",
        ]);
        let MotorsConfig::Odrive(o) = motors_config(&args, 4096).unwrap() else {
            panic!("ODrive expected")
        };
        assert_eq!(o.ports.len(), 2);
        o.validate("motors.odrive").unwrap();
        let err = check_port("IMU", "/dev/bbr-no-such-port").unwrap_err();
        assert!(err.to_string().contains("/dev/bbr-no-such-port"), "{err}");
    }
}
