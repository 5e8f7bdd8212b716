//! `bbr run`: the daemon. The control loop of `bbr sim` under the safety
//! state machine, paced in real time on absolute deadlines, against the
//! robot's serial lines or (with `--virtual`) the simulated robot in this
//! process; observable and commanded over iceoryx2, and logged to MCAP.
//!
//! The loop runs on its own thread ("bbr-loop", SCHED_FIFO, memory locked
//! and pinned as `[realtime]` asks, each refusal a warning); logging,
//! commands and serial I/O run on best-effort threads that it never waits
//! for. It starts in idle (zero torque) unless `--arm` (implied by
//! `--virtual`); it stops at `--duration` or on SIGINT/SIGTERM with zero
//! torque and the motors disabled, the log finished, exit status 0. A fault
//! (tilt, a silent sensor, motor fault bits, a current mismatch, NaN, an
//! overrun streak) zeroes the torque in the same tick and holds it at zero
//! until `bbr cmd reset`.

use super::model::ModelArgs;
use crate::daemon_config::RealtimeSection;
use crate::runtime::command_bridge::CommandBridge;
use crate::runtime::injection::InjectableLink;
use crate::runtime::log_thread::LogThread;
use crate::runtime::loop_thread::{Accumulate, LoopResult, LoopThread, TelemetryFactory};
use crate::runtime::serial_link::{SerialLink, SerialLinkStats};
use crate::runtime::telemetry_port::TelemetryPort;
use anyhow::{Context, Result, bail};
use bbr_io::{
    AxisMap, ImuConfig, ImuLink, ImuProtocol, ImuReading, ImuSource, LinkCounters,
    MotorBoardConfig, MotorFeedbackSource, MotorLink, MotorsConfig, OdriveAxisConfig, OdriveConfig,
    SerialPortConfig,
};
use bbr_plant::model3d::State;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::driver::{CommandSource, LoopEnd, RecordSink, TelemetrySink};
use bbr_robot::estimator::{AccelCompensation, EstimatorKind};
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::Mode;
use bbr_robot::supervisor::{DaemonCommand, Supervisor};
use bbr_robot::timing_stats::TimingSummary;
use bbr_sim::noise::NoiseKind;
use bbr_sim::robot::SimRobot;
use bbr_sim::scenario::{Scenario, ScenarioKind};
use bbr_sim::summary::{LoopJudge, Summary};
use bbr_sim::virtual_link::VirtualLink;
use bbr_sim::virtual_robot::board_counts_per_rev;
use bbr_tools::design::gains_file::load_gains;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// A frame later than this after the previous one is counted late \[ms\].
pub(crate) const LINK_LATE_MS: u64 = 8;
/// How long to wait for the first IMU sample and motor feedback.
const START_TIMEOUT: Duration = Duration::from_secs(3);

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
    /// Run against the simulated robot in this process, in real time (no
    /// serial ports); it starts balancing at once, as `bbr sim` does.
    #[arg(long = "virtual", conflicts_with_all = ["imu", "motors"])]
    virtual_robot: bool,
    /// Arm at start: balancing begins at the first tick within the tilt limit.
    #[arg(long)]
    arm: bool,
    /// The IMU board's serial port, e.g. /dev/ttyUSB0 (default: the config's
    /// `[serial]` section; with --imu, --motors is needed too).
    #[arg(long, requires = "motors")]
    imu: Option<String>,
    /// The motor drivers' serial port(s): the motor board's, or the ODrives'
    /// (comma-separated or repeated).
    #[arg(long, value_delimiter = ',', requires = "imu")]
    motors: Vec<String>,
    /// What the IMU on --imu speaks: `bbr` (the IMU board) or `witmotion`
    /// (a WitMotion WT901/HWT905 at 200 Hz, 16 g, 2000 deg/s).
    #[arg(long, default_value = "bbr", requires = "imu", value_parser = super::wiring_args::imu_protocol)]
    imu_protocol: ImuProtocol,
    /// How the IMU on --imu is mounted: body x, y, z from the sensor's axes
    /// (`y,-x,z` for a WT901 whose printed Y points to the robot's front).
    #[arg(long, default_value = "x,y,z", requires = "imu", allow_hyphen_values = true, value_parser = super::wiring_args::axis_map)]
    imu_axes: AxisMap,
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
    /// A link with no good frame for this long is faulted [ms] (with --imu).
    #[arg(long, default_value_t = 50, value_parser = super::number::link_timeout_ms)]
    link_timeout_ms: u64,
    /// How long to run [s] (default: until SIGINT or SIGTERM).
    #[arg(long, value_parser = super::number::duration_s)]
    duration: Option<f64>,
    /// The controller at start (default: the config's [controller] kind).
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// The estimator (default: the config's).
    #[arg(long, value_enum)]
    estimator: Option<EstimatorKind>,
    /// The tilt beyond which the loop faults [deg] (default: the config's
    /// [safety] max_tilt_deg, 20).
    #[arg(long, value_parser = super::number::max_tilt_deg)]
    max_tilt_deg: Option<f64>,
    /// SCHED_FIFO priority of the loop thread, 1 to 99 (default: the
    /// config's [realtime] priority).
    #[arg(long)]
    realtime_priority: Option<u8>,
    /// Pin the loop thread to this CPU (default: the config's).
    #[arg(long)]
    cpu: Option<usize>,
    /// Write the MCAP log here (default: the config's [logging] mcap).
    #[arg(long)]
    log: Option<PathBuf>,
    /// The iceoryx2 instance name (default: the config's [telemetry] instance).
    #[arg(long)]
    ipc_instance: Option<String>,
    /// No iceoryx2 telemetry or commands.
    #[arg(long)]
    no_telemetry: bool,
    /// The virtual robot's sensor noise.
    #[arg(long, value_enum, default_value = "thesis")]
    noise: NoiseKind,
    /// Simulate (with --virtual) a robot that differs from the one the
    /// controller is designed on: FILE's `[robot]` and `[plant]` for the
    /// plant, `--config`'s for the design (default: the same robot).
    #[arg(long, requires = "virtual_robot")]
    plant_config: Option<PathBuf>,
    /// Run the config's `[excite]` test signal on the virtual torques for
    /// SECONDS, from its `start_s` after the loop starts (for `bbr
    /// identify`); it ends with balancing.
    #[arg(long, value_name = "SECONDS", value_parser = super::number::duration_s)]
    excite: Option<f64>,
    /// The virtual robot's noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The virtual robot's initial tilt about x [deg] (default: the
    /// scenario's, else 0).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = super::number::tilt_deg)]
    initial_tilt_deg: f64,
    /// The virtual robot under a `bbr sim` scenario's initial state and
    /// disturbances (its pushes, its torque offset); the reference stays
    /// the commanded one.
    #[arg(long, value_enum, requires = "virtual_robot")]
    scenario: Option<ScenarioKind>,
    /// Write the summary as JSON to this file, or - for standard output.
    #[arg(long)]
    summary_json: Option<String>,
    /// Hang the virtual robot in a harness: the body is caught when the
    /// loop commands zero torque for two ticks (a fault, a stop), stood up
    /// at 20 deg/s, and let go at the next torque; so a fault does not end
    /// in a fall, and reset and arm recover (the arm waits for the estimate
    /// to settle upright).
    #[arg(long, requires = "virtual_robot")]
    harness: bool,
    /// For tests (the soak): read faults to inject into the virtual robot
    /// from standard input, one a line (silent_imu, silent_motors,
    /// stale_imu, stale_motors, motor_fault BITS, current_offset_a A,
    /// nan_gyro, push FX_N FY_N, slow_ticks_ms MS; clear ends it).
    #[arg(long, requires = "virtual_robot")]
    inject_stdin: bool,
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
    /// … of which were repeats or older frames, not taken.
    pub stale_sequence: u64,
    /// … of which were the sender's restart.
    pub restarts: u64,
    /// Good frames whose values cannot have been measured, not taken.
    pub out_of_range: u64,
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
            stale_sequence: c.stale_sequence,
            restarts: c.restarts,
            out_of_range: c.out_of_range,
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

/// The serial links' counters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SerialSummary {
    /// The motor drivers.
    pub motor_driver: MotorDriver,
    /// The IMU's port.
    pub imu_port: String,
    /// The motors' ports.
    pub motor_ports: Vec<String>,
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
    /// The IMU link's counters.
    pub imu_link: CountersSummary,
    /// The motor link's counters.
    pub motor_link: CountersSummary,
}

/// The MCAP log of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogSummary {
    /// The file.
    pub path: PathBuf,
    /// Records written.
    pub records: u64,
    /// Records the queue dropped (it was full).
    pub dropped: u64,
    /// Chunk flushes.
    pub flushes: u64,
    /// The longest flush (on the log thread) \[ms\].
    pub flush_max_ms: f64,
}

/// Telemetry and commands of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IpcSummary {
    /// The instance: services `bbr/<instance>/telemetry` and `.../command`.
    pub instance: String,
    /// Stale resources of dead daemons removed at start.
    pub stale_removed: usize,
    /// Samples published.
    pub published: u64,
    /// Samples the loop's queue dropped (the publisher thread was behind).
    pub dropped: u64,
    /// Samples iceoryx2 refused.
    pub publish_errors: u64,
    /// Commands received.
    pub commands_received: u64,
    /// Commands answered with the loop's verdict.
    pub commands_answered: u64,
    /// Commands the bridge refused itself (invalid, loop silent).
    pub commands_refused_by_bridge: u64,
}

/// What `bbr run` prints at the end: `bbr sim`'s keys (from the virtual
/// robot's truth, or from the estimate on the robot) and the daemon's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The loop's figures, as `bbr sim` gives them.
    #[serde(flatten)]
    pub loop_figures: Summary,
    /// `virtual` or `serial`.
    pub link: &'static str,
    /// Why the loop stopped: `duration` or `signal`.
    pub stopped_by: &'static str,
    /// The mode at the end.
    pub final_mode: Mode,
    /// The loop rate \[Hz\].
    pub rate_hz: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks balancing.
    pub balancing_ticks: u64,
    /// The timing (wake latency, compute, missed ticks, overruns).
    #[serde(flatten)]
    pub timing: TimingSummary,
    /// SCHED_FIFO priority in effect.
    pub fifo_priority: Option<u8>,
    /// Whether memory was locked.
    pub memory_locked: bool,
    /// The CPU the loop was pinned to.
    pub cpu: Option<usize>,
    /// What the real-time set-up could not get.
    pub realtime_warnings: Vec<String>,
    /// Log records dropped because the queue was full.
    pub log_dropped: u64,
    /// The MCAP log, if one was written.
    pub log: Option<LogSummary>,
    /// Telemetry and commands over iceoryx2, if on.
    pub ipc: Option<IpcSummary>,
    /// The serial links' counters (on the robot).
    pub serial: Option<SerialSummary>,
}

/// The summary's judge, run in the tick (no allocation): `bbr sim`'s.
struct RunAccumulator(LoopJudge);

impl Accumulate for RunAccumulator {
    fn add(&mut self, r: &LoopRecord) {
        self.0.add(r);
    }
}

pub(crate) fn check_port(what: &str, path: &str) -> Result<()> {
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
                wheels: None,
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
/// not a backlog) and the motors a reading.
pub(crate) fn wait_for_data(
    imu: &mut ImuLink,
    motors: &mut MotorLink,
    imu_path: &str,
) -> Result<()> {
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
            return Ok(());
        }
        if start.elapsed() > START_TIMEOUT {
            if got_imu {
                bail!(
                    "no motor feedback within {} s (IMU on {imu_path} is talking)",
                    START_TIMEOUT.as_secs()
                );
            }
            bail!(
                "no IMU sample on {imu_path} within {} s",
                START_TIMEOUT.as_secs()
            );
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// A flag that SIGINT and SIGTERM set, for the loop to poll; a second
/// signal while it is set ends the process at once (exit status 1).
pub(crate) fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&stop))
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&stop)))
            .context("cannot install the signal handlers")?;
    }
    Ok(stop)
}

/// Puts the calling thread, and the threads it starts from now on, under
/// SCHED_FIFO at `priority`, or says on standard error why it could not
/// (`bbr virtual-robot`'s real-time threads).
pub(crate) fn apply_realtime_priority(command: &str, priority: Option<i32>) -> Result<()> {
    let Some(p) = priority else { return Ok(()) };
    if !(1..=99).contains(&p) {
        bail!("--realtime-priority must be 1 to 99, got {p}");
    }
    let report = crate::runtime::rt_setup::apply(&RealtimeSection {
        priority: p as u8,
        cpu: None,
        mlockall: false,
        spin_us: 0,
    });
    for w in report.warnings {
        eprintln!("{command}: warning: {w}");
    }
    Ok(())
}

/// The robot's link: the virtual robot or the serial lines (built once).
#[allow(clippy::large_enum_variant)]
enum RunLink {
    Virtual(InjectableLink),
    Serial(Box<SerialLink<ImuLink, MotorLink>>, SerialSummary),
}

/// The loop's choices from the config and the flags.
fn loop_choices(args: &RunArgs, loaded: &super::model::Loaded) -> Result<LoopChoices> {
    let c = &loaded.config.controller;
    let controller = args.controller.unwrap_or(c.kind);
    let estimator = args.estimator.unwrap_or(c.estimator);
    let lqr_gains = match &c.gains_file {
        Some(path) => {
            let path = match (path.is_relative(), args.model.config_path()) {
                (true, Some(cfg)) => cfg.parent().unwrap_or(Path::new(".")).join(path),
                _ => path.clone(),
            };
            Some(load_gains(
                &path,
                &loaded.model,
                loaded.config.lqr.loop_rate_hz,
            )?)
        }
        None => None,
    };
    Ok(LoopChoices {
        controller,
        siso_design: c.siso_design,
        estimator,
        torque_filter: c.torque_filter,
        average_gyro: c.average_gyro,
        lqr_gains,
        flip_lqr_sign: false,
        lqr_feedforward: c.lqr_feedforward,
        allocation: c.allocation_method(),
        mpc: loaded.config.mpc.clone(),
        max_torque_nm: loaded.config.motors.max_torque_nm,
        calibration: loaded.config.controller.calibration(&loaded.config.motors),
        accel_compensation: AccelCompensation::default(),
    })
}

/// Builds the supervised loop of a run: the controller at start (the MPC's
/// planner on its own thread), the others to switch to, the safety limits,
/// the reference.
pub fn build_supervisor(
    loaded: &super::model::Loaded,
    choices: &LoopChoices,
    profile: &SensorProfile,
    max_tilt_deg: Option<f64>,
) -> Result<Supervisor> {
    let mut safety = loaded.config.safety;
    if let Some(t) = max_tilt_deg {
        safety.max_tilt_deg = t;
        safety
            .validate()
            .map_err(|e| anyhow::anyhow!("--max-tilt-deg: {e}"))?;
    }
    let limits = loaded.config.reference.limits()?;
    let unstable = super::design::unstable_controllers(loaded, choices)?;
    if let Some((kind, why)) = unstable.iter().find(|(k, _)| *k == choices.controller) {
        anyhow::bail!(
            "refusing to run the {} controller: {why}; change [controller] torque_filter, average_gyro or computation_delay_ticks, or choose another controller",
            kind.name()
        );
    }
    let excluded: Vec<_> = unstable.iter().map(|(k, _)| *k).collect();
    crate::runtime::supervised::build_supervisor(
        &loaded.model,
        &loaded.config.lqr,
        choices,
        profile,
        safety.limits(),
        limits,
        &excluded,
    )
}

fn open_link(
    args: &RunArgs,
    loaded: &super::model::Loaded,
    profile: &SensorProfile,
) -> Result<RunLink> {
    let rate_hz = loaded.config.lqr.loop_rate_hz;
    if args.virtual_robot {
        let scenario = match args.scenario {
            Some(kind) => Some(Scenario::new(
                kind,
                args.duration,
                None,
                None,
                &loaded.config.reference.limits()?,
            )?),
            None => None,
        };
        let mut x0 = match &scenario {
            Some(s) => s.initial_state(),
            None => State::zeros(),
        };
        if args.initial_tilt_deg != 0.0 {
            x0[2] = args.initial_tilt_deg.to_radians();
        }
        let plant = super::plant_config::load(
            "bbr run --virtual",
            args.plant_config.as_deref(),
            &loaded.config,
        )?;
        let robot = SimRobot::new(
            plant.params.unwrap_or(loaded.params.model),
            loaded.model.kinematics(),
            profile,
            args.seed,
            x0,
            rate_hz,
        )?
        .with_effects(&plant.effects, profile, args.seed)?;
        let link = VirtualLink::new(
            robot,
            profile.motor.wheel_torque_constant_nm_a,
            bbr_sim::run::followed_delay_samples(profile, &plant.effects),
        );
        let link = match scenario {
            Some(s) => link.with_scenario(s),
            None => link,
        };
        let link = if args.harness {
            link.with_harness()
        } else {
            link
        };
        return Ok(RunLink::Virtual(if args.inject_stdin {
            InjectableLink::from_stdin(link)?
        } else {
            InjectableLink::new(link)
        }));
    }
    let (imu_cfg, motors_cfg) = match (&args.imu, &loaded.config.serial) {
        (Some(imu), _) => {
            if args.link_timeout_ms <= LINK_LATE_MS {
                bail!(
                    "--link-timeout-ms must be above {LINK_LATE_MS} ms, got {}",
                    args.link_timeout_ms
                );
            }
            let counts_per_rev = args
                .counts_per_rev
                .unwrap_or_else(|| board_counts_per_rev(profile));
            let counts_rad_s2 = crate::config::encoder_counts_accel_rad_s2(
                counts_per_rev,
                loaded.config.lqr.loop_rate_hz,
            );
            let limit = loaded.config.safety.slip_accel_limit_rad_s2;
            if limit < counts_rad_s2 {
                bail!(
                    "--counts-per-rev {counts_per_rev}: the encoders read a steadily turning wheel's acceleration {counts_rad_s2:.0} rad/s^2 off at {} Hz (two counts a tick squared), above [safety] slip_accel_limit_rad_s2 = {limit}: the slip detector would fire on the counts; raise the limit (at most 1000) or use finer encoders",
                    loaded.config.lqr.loop_rate_hz
                );
            }
            let imu_cfg = ImuConfig {
                protocol: args.imu_protocol,
                witmotion: None,
                axes: args.imu_axes,
                port: SerialPortConfig::new(imu, args.baud),
                timeout_ms: args.link_timeout_ms,
                late_ms: Some(LINK_LATE_MS),
                queue_len: 64,
            };
            imu_cfg.validate("--imu").map_err(|e| {
                anyhow::anyhow!("{e} (from --imu, --imu-protocol, --baud, --link-timeout-ms)")
            })?;
            (imu_cfg, motors_config(args, counts_per_rev)?)
        }
        (None, Some(serial)) => (serial.imu.clone(), serial.motors.clone()),
        (None, None) => bail!(
            "no robot: give --virtual, or --imu and --motors, or a [serial] section in the config"
        ),
    };
    check_port("IMU", &imu_cfg.port.path)?;
    let (motor_paths, counts_per_rev, driver): (Vec<String>, Option<u32>, MotorDriver) =
        match &motors_cfg {
            MotorsConfig::Board(b) => (
                vec![b.port.path.clone()],
                Some(b.counts_per_rev),
                MotorDriver::Board,
            ),
            MotorsConfig::Odrive(o) => (
                o.ports.iter().map(|p| p.path.clone()).collect(),
                None,
                MotorDriver::Odrive,
            ),
        };
    for p in &motor_paths {
        check_port("motor", p)?;
    }
    let mut imu = ImuLink::start(&imu_cfg).context("the IMU link")?;
    let mut motors = MotorLink::start(&motors_cfg).context("the motor link")?;
    wait_for_data(&mut imu, &mut motors, &imu_cfg.port.path)?;
    let link = SerialLink::new(imu, motors, Instant::now(), counts_per_rev.map(f64::from))
        .with_torque_constant(profile.motor.wheel_torque_constant_nm_a);
    let serial = SerialSummary {
        motor_driver: driver,
        imu_port: imu_cfg.port.path.clone(),
        motor_ports: motor_paths,
        imu_samples: 0,
        ticks_without_imu: 0,
        ticks_with_several_imu: 0,
        ticks_with_stale_feedback: 0,
        ticks_with_motor_faults: 0,
        commands_not_sent: 0,
        imu_link: LinkCounters::default().into(),
        motor_link: LinkCounters::default().into(),
    };
    Ok(RunLink::Serial(Box::new(link), serial))
}

fn serial_figures(mut s: SerialSummary, link: &SerialLink<ImuLink, MotorLink>) -> SerialSummary {
    let stats: SerialLinkStats = link.stats();
    let now = Instant::now();
    s.imu_samples = stats.imu_samples;
    s.ticks_without_imu = stats.ticks_without_imu;
    s.ticks_with_several_imu = stats.ticks_with_several_imu;
    s.ticks_with_stale_feedback = stats.ticks_with_stale_feedback;
    s.ticks_with_motor_faults = stats.ticks_with_motor_faults;
    s.commands_not_sent = stats.commands_not_finite + stats.commands_disconnected;
    s.imu_link = link.imu_health(now).counters.into();
    s.motor_link = link.motor_health(now).counters.into();
    s
}

fn print_summary(s: &RunSummary) {
    let t = &s.timing;
    let f = &s.loop_figures;
    println!(
        "bbr run: {} robot with {} ({} estimator), {:.1} s at {:.0} Hz, stopped by {}, ends {:?}",
        s.link, f.controller, f.estimator, f.duration_s, s.rate_hz, s.stopped_by, s.final_mode
    );
    println!(
        "  ticks:          {} ({} balancing); {} missed, {} overruns",
        s.ticks, s.balancing_ticks, t.missed_ticks, t.overruns
    );
    println!(
        "  wake latency:   p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us",
        t.wake_latency_p50_us, t.wake_latency_p99_us, t.wake_latency_p999_us, t.wake_latency_max_us
    );
    println!(
        "  tick work:      p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        t.compute_p50_us, t.compute_p99_us, t.compute_max_us
    );
    println!(
        "  tilt:           peak {:.3} deg, RMS {:.3} deg; saturated {:.1}% of the ticks",
        f.peak_tilt_deg,
        f.rms_tilt_deg,
        f.saturated_fraction * 100.0
    );
    println!(
        "  real time:      SCHED_FIFO {}, memory {}, CPU {}",
        s.fifo_priority
            .map_or("off".to_string(), |p| format!("priority {p}")),
        if s.memory_locked {
            "locked"
        } else {
            "not locked"
        },
        s.cpu.map_or("any".to_string(), |c| c.to_string())
    );
    for fault in &s.loop_figures.faults {
        println!(
            "  fault:          tick {} ({:.2} s): {}",
            fault.tick, fault.t_s, fault.reason
        );
    }
    if let Some(ipc) = &s.ipc {
        println!(
            "  telemetry:      bbr/{}/telemetry: {} samples published, {} dropped; {} commands ({} answered)",
            ipc.instance, ipc.published, ipc.dropped, ipc.commands_received, ipc.commands_answered
        );
    }
    if let Some(log) = &s.log {
        println!(
            "  log:            {} ({} records, {} dropped, {} flushes, longest {:.1} ms)",
            log.path.display(),
            log.records,
            log.dropped,
            log.flushes,
            log.flush_max_ms
        );
    }
    if let Some(serial) = &s.serial {
        let link = |name: &str, c: &CountersSummary| {
            println!(
                "  {name:<16}{} ok, {} dropped, {} missed, {} late, {} overruns, {} no reply, {} reopens",
                c.frames_ok, c.dropped, c.missed, c.late, c.overruns, c.no_reply, c.reopens
            );
        };
        link("IMU link:", &serial.imu_link);
        link("motor link:", &serial.motor_link);
    }
}

fn summarize<L>(
    r: &LoopResult<L, RunAccumulator>,
    link: &'static str,
    serial: Option<SerialSummary>,
    choices: &LoopChoices,
    loaded: &super::model::Loaded,
    noise: &str,
    seed: u64,
) -> RunSummary {
    let judge = &r.accumulator.0;
    let mut loop_figures = judge.builder().finish(
        if link == "virtual" {
            "virtual"
        } else {
            "robot"
        },
        r.supervisor.controller().name(),
        choices.estimator.name(),
        noise,
        loaded.model.kinematics().name(),
        seed,
        None,
        false,
        1.0,
    );
    loop_figures.faults = judge.faults();
    loop_figures.mpc = r.supervisor.control().mpc_counters();
    RunSummary {
        loop_figures,
        link,
        stopped_by: match r.end {
            LoopEnd::Duration => "duration",
            LoopEnd::Signal => "signal",
        },
        final_mode: r.supervisor.mode(),
        rate_hz: loaded.config.lqr.loop_rate_hz,
        ticks: r.supervisor.ticks(),
        balancing_ticks: judge.balancing_ticks(),
        timing: r.timing.summary(),
        fifo_priority: r.rt.fifo_priority,
        memory_locked: r.rt.memory_locked,
        cpu: r.rt.cpu,
        realtime_warnings: r.rt.warnings.clone(),
        log_dropped: r.log.as_ref().map_or(0, |l| l.dropped()),
        log: None,
        ipc: None,
        serial,
    }
}

/// Whether the flags ask for the true state (only a simulated robot has it).
fn choices_need_truth(args: &RunArgs) -> bool {
    args.estimator == Some(EstimatorKind::Truth)
}

/// Runs `bbr run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let loaded = args.model.load()?;
    let mut realtime = loaded.config.realtime;
    if let Some(p) = args.realtime_priority {
        realtime.priority = p;
    }
    if args.cpu.is_some() {
        realtime.cpu = args.cpu;
    }
    realtime
        .validate()
        .map_err(|e| anyhow::anyhow!("--realtime-priority/--cpu: {e}"))?;
    // On the robot the profile is the thesis's: the estimators' noise model.
    let noise_kind = if args.virtual_robot {
        args.noise
    } else {
        NoiseKind::Thesis
    };
    let profile = noise_kind.profile(loaded.config.motors.max_torque_nm);
    if choices_need_truth(args) && !args.virtual_robot {
        bail!("--estimator truth needs the simulated robot (--virtual)");
    }
    let choices = loop_choices(args, &loaded)?;
    let mut supervisor = build_supervisor(&loaded, &choices, &profile, args.max_tilt_deg)?;
    if let Some(seconds) = args.excite {
        supervisor.set_excitation(Some(
            loaded
                .config
                .excitation(seconds)
                .map_err(|e| anyhow::anyhow!("--excite {seconds}: {e}"))?,
        ));
    }
    // The simulated robot is let go balancing, as `bbr sim` starts; the
    // robot is armed and starts balancing once upright.
    let start = if args.virtual_robot {
        Some(DaemonCommand::Release)
    } else if args.arm {
        Some(DaemonCommand::Arm)
    } else {
        None
    };
    if let Some(command) = start
        && let bbr_robot::supervisor::Verdict::Refused(why) = supervisor.command(command)
    {
        bail!("cannot start: {why}");
    }
    let rate_hz = loaded.config.lqr.loop_rate_hz;
    let period_ns = (1e9 / rate_hz).round() as u64;
    let max_ticks = args.duration.map(|d| (d * rate_hz).round() as u64);
    let stop = stop_on_signals()?;
    let link = open_link(args, &loaded, &profile)?;
    let noise = if args.virtual_robot {
        args.noise.name()
    } else {
        "robot"
    };
    let dt_s = 1.0 / rate_hz;
    let log_path = args.log.clone().or(loaded.config.logging.mcap.clone());
    let (log_thread, log_queue) = match &log_path {
        Some(path) => {
            let mut header = args.model.log_header(&loaded, &profile, &choices)?;
            if args.virtual_robot {
                header.seed = Some(args.seed);
            }
            let (thread, queue) = LogThread::start(
                path,
                header,
                loaded.config.logging.queue_len,
                Duration::from_millis(loaded.config.logging.flush_interval_ms),
            )?;
            let queue: Box<dyn RecordSink + Send> = Box::new(queue);
            (Some(thread), Some(queue))
        }
        None => (None, None),
    };
    let ipc = if loaded.config.telemetry.enabled && !args.no_telemetry {
        let instance = args
            .ipc_instance
            .clone()
            .unwrap_or_else(|| loaded.config.telemetry.instance.clone());
        bbr_telemetry::check_instance(&instance)
            .map_err(|e| anyhow::anyhow!("--ipc-instance: {e}"))?;
        let stale = match bbr_telemetry::remove_stale_resources() {
            Ok(c) => {
                if c.failed > 0 {
                    eprintln!(
                        "bbr run: warning: {} dead iceoryx2 nodes could not be cleaned up ({:?})",
                        c.failed, c.first_failure
                    );
                }
                c.removed
            }
            Err(e) => {
                eprintln!("bbr run: warning: cannot list iceoryx2 nodes: {e:#}");
                0
            }
        };
        let (port, loop_telemetry) =
            TelemetryPort::start(&instance).map_err(|e| instance_taken(e, &instance))?;
        let (bridge, loop_commands) =
            CommandBridge::start(&instance).map_err(|e| instance_taken(e, &instance))?;
        Some((instance, stale, port, bridge, loop_telemetry, loop_commands))
    } else {
        None
    };
    let (ipc_handles, telemetry, commands) = match ipc {
        Some((instance, stale, port, bridge, t, c)) => {
            let factory: TelemetryFactory =
                Box::new(move || Ok(Box::new(t) as Box<dyn TelemetrySink>));
            let commands: Box<dyn CommandSource + Send> = Box::new(c);
            (
                Some((instance, stale, port, bridge)),
                Some(factory),
                Some(commands),
            )
        }
        None => (None, None, None),
    };
    let (mut summary, telemetry_dropped) = match link {
        RunLink::Virtual(link) => {
            let thread = LoopThread {
                supervisor,
                link,
                period_ns,
                max_ticks,
                stop,
                phase_lock: false,
                realtime,
                telemetry,
                log: log_queue,
                commands,
                accumulator: RunAccumulator(LoopJudge::new(dt_s, true, None, None)),
            };
            let r = join(thread.spawn()?)?;
            let s = summarize(&r, "virtual", None, &choices, &loaded, noise, args.seed);
            (s, r.telemetry_dropped)
        }
        RunLink::Serial(link, serial) => {
            let thread = LoopThread {
                supervisor,
                link: *link,
                period_ns,
                max_ticks,
                stop,
                phase_lock: true,
                realtime,
                telemetry,
                log: log_queue,
                commands,
                accumulator: RunAccumulator(LoopJudge::new(dt_s, false, None, None)),
            };
            let r = join(thread.spawn()?)?;
            let serial = serial_figures(serial, &r.link);
            let s = summarize(&r, "serial", Some(serial), &choices, &loaded, noise, 0);
            let dropped = r.telemetry_dropped;
            // Dropping the links sends a last "all motors off" and stops
            // their threads.
            drop(r);
            (s, dropped)
        }
    };
    if let (Some(thread), Some(path)) = (log_thread, log_path) {
        let stats = thread
            .finish()
            .with_context(|| format!("the log {}", path.display()))?;
        summary.log = Some(LogSummary {
            path,
            records: stats.writer.records,
            dropped: stats.dropped,
            flushes: stats.writer.flushes,
            flush_max_ms: stats.writer.flush_max_ns as f64 * 1e-6,
        });
    }
    if let Some((instance, stale_removed, port, bridge)) = ipc_handles {
        let t = port.stop()?;
        let b = bridge.stop()?;
        summary.ipc = Some(IpcSummary {
            instance,
            stale_removed,
            published: t.published,
            dropped: telemetry_dropped,
            publish_errors: t.errors,
            commands_received: b.received,
            commands_answered: b.answered,
            commands_refused_by_bridge: b.refused_by_bridge,
        });
    }
    for w in &summary.realtime_warnings {
        eprintln!("bbr run: warning: {w}");
    }
    match args.summary_json.as_deref() {
        Some("-") => println!("{}", serde_json::to_string_pretty(&summary)?),
        Some(path) => {
            std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
                .with_context(|| format!("cannot write {path}"))?;
            print_summary(&summary);
        }
        None => print_summary(&summary),
    }
    Ok(ExitCode::SUCCESS)
}

/// A port that another daemon already holds on `instance` becomes an error
/// that says so and names the way out, `--ipc-instance`; other errors pass.
fn instance_taken(e: anyhow::Error, instance: &str) -> anyhow::Error {
    if e.downcast_ref::<bbr_telemetry::CreateError>()
        .is_some_and(bbr_telemetry::CreateError::is_taken)
    {
        e.context(format!(
            "the iceoryx2 instance {instance:?} is in use by another `bbr run`: \
             stop it, or start this daemon on another with --ipc-instance NAME"
        ))
    } else {
        e
    }
}

fn join<T>(h: std::thread::JoinHandle<Result<T>>) -> Result<T> {
    match h.join() {
        Ok(r) => r,
        Err(_) => bail!("the loop thread panicked"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(Cli::try_parse_from(["x", "--virtual", "--imu", "/a", "--motors", "/b"]).is_err());
    }
}
