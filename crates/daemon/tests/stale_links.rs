//! Link health counts fresh data, not heartbeats (issue 19): the daemon's
//! loop over `bbr-io`'s serial links, with a fake IMU board and a fake
//! motor board on pseudo-terminals. When one board's data stop while its
//! heartbeats go on, the loop faults `stale_data` naming the sensor, with
//! zero torque from that tick, at the link's timeout.

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_daemon::runtime::serial_link::SerialLink;
use bbr_io::protocol::{Frame, Heartbeat, ImuSample, MAX_WIRE_LEN, MotorFeedback, Payload};
use bbr_io::{ImuConfig, ImuLink, MotorBoardConfig, MotorLink, SerialPortConfig};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::link::RobotLink;
use bbr_robot::loop_record::{LoopRecord, TickTiming};
use bbr_robot::safety::{FaultReason, Mode};
use bbr_robot::supervisor::{DaemonCommand, Verdict};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Both links' timeout: above the pty's stalls on a loaded machine.
const TIMEOUT_MS: u64 = 150;
/// The data of one board stop this long after the start.
const STALL_S: f64 = 1.0;
const PERIOD: Duration = Duration::from_millis(5);

/// Which board's data stop (its heartbeats go on).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stall {
    Imu,
    Motors,
}

fn wire(seq: u16, t_us: u32, payload: Payload) -> Vec<u8> {
    let mut w = [0u8; MAX_WIRE_LEN];
    let n = Frame {
        seq,
        device_time_us: t_us,
        payload,
    }
    .encode(&mut w);
    w[..n].to_vec()
}

struct Board {
    master: TTYPort,
    _slave: TTYPort,
    path: String,
    seq: u16,
}

impl Board {
    fn new() -> Self {
        let (mut master, slave) = TTYPort::pair().unwrap();
        master.set_timeout(Duration::from_millis(1)).unwrap();
        let path = slave.name().unwrap();
        Self {
            master,
            _slave: slave,
            path,
            seq: 0,
        }
    }

    fn send(&mut self, t_us: u32, payload: Payload) {
        let w = wire(self.seq, t_us, payload);
        self.seq = self.seq.wrapping_add(1);
        self.master.write_all(&w).unwrap();
        // Take what the host sent (commands, heartbeats), so that its
        // writes never block on a full pty.
        let mut buf = [0u8; 1024];
        let _ = self.master.read(&mut buf);
    }
}

/// Plays both boards at 200 Hz with heartbeats every 50 ms, until `stop`;
/// the stalled board's data end at [`STALL_S`]. Returns when the stalled
/// board sent its last data, in seconds since `start`: on a loaded machine
/// this thread runs late, and its last sample can leave well before
/// [`STALL_S`] (the timeout runs from it).
fn play(
    mut imu: Board,
    mut motors: Board,
    stall: Stall,
    stop: Arc<AtomicBool>,
    start: Instant,
) -> f64 {
    let t0 = Instant::now();
    let mut last_data_s = 0.0;
    let tilt = 2f32.to_radians();
    let mut k = 0u32;
    while !stop.load(Ordering::Relaxed) {
        let due = t0 + PERIOD * k;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let t_us = 5000 * k;
        let stalled = t0.elapsed().as_secs_f64() >= STALL_S;
        if !(stalled && stall == Stall::Imu) {
            // Leaning 2°: the controller commands a torque.
            let g = 9.81f32;
            let sample = ImuSample {
                gyro_rad_s: [0.0; 3],
                accel_m_s2: [g * tilt.sin(), 0.0, g * tilt.cos()],
                temperature_c: 30.0,
                averaged: 4,
            };
            imu.send(t_us, Payload::ImuSample(sample));
            if stall == Stall::Imu {
                last_data_s = start.elapsed().as_secs_f64();
            }
        }
        if !(stalled && stall == Stall::Motors) {
            let fb = MotorFeedback {
                encoder_counts: [0; 3],
                velocity_rad_s: [0.0; 3],
                current_a: [0.0; 3],
                faults: 0,
            };
            motors.send(t_us, Payload::MotorFeedback(fb));
            if stall == Stall::Motors {
                last_data_s = start.elapsed().as_secs_f64();
            }
        }
        if k.is_multiple_of(10) {
            let hb = Payload::Heartbeat(Heartbeat {
                status: 0,
                rx_dropped: 0,
            });
            imu.send(t_us, hb);
            motors.send(t_us, hb);
        }
        k += 1;
    }
    last_data_s
}

/// The loop (balancing from the start) over the serial links for 1.8 s,
/// one record per 5 ms tick, and the time of each tick \[s\]; and when the
/// stalled board sent its last data \[s\].
fn run(stall: Stall) -> (Vec<(f64, LoopRecord)>, f64) {
    let loaded = Loaded::embedded().unwrap();
    let profile = SensorProfile::thesis();
    let mut sup = build_supervisor(&loaded, &LoopChoices::default(), &profile, None).unwrap();
    let (imu_board, motor_board) = (Board::new(), Board::new());
    let mut imu_cfg = ImuConfig::new(&imu_board.path, 460_800, TIMEOUT_MS);
    imu_cfg.queue_len = 256;
    let motor_cfg = MotorBoardConfig {
        port: SerialPortConfig::new(&motor_board.path, 460_800),
        timeout_ms: TIMEOUT_MS,
        late_ms: None,
        counts_per_rev: 4096,
        heartbeat_ms: 50,
        wheels: None,
    };
    let imu = ImuLink::start(&imu_cfg).unwrap();
    let motors = MotorLink::start_board(&motor_cfg).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let start = Instant::now();
    let boards = std::thread::spawn(move || play(imu_board, motor_board, stall, flag, start));
    // No torque constant: the fake board measures no current, so the
    // current check stays out of this test.
    let mut link = SerialLink::new(imu, motors, start, Some(4096.0));
    // Let the first samples arrive, then balance at full torque.
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(sup.command(DaemonCommand::Release), Verdict::Accepted);
    let mut out = Vec::new();
    for tick in 0..360u32 {
        let due = start + Duration::from_millis(50) + PERIOD * tick;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let frame = link.sense();
        let status = link.status();
        let t_ns = u64::from(tick) * 5_000_000;
        let rec = sup.tick(t_ns, &frame, &status, &TickTiming::default());
        link.actuate(&rec.command_nm);
        out.push((start.elapsed().as_secs_f64(), rec));
    }
    stop.store(true, Ordering::Relaxed);
    let last_data_s = boards.join().unwrap();
    (out, last_data_s)
}

fn check(stall: Stall, sensor: &'static str) {
    let (recs, last_data_s) = run(stall);
    let first_fault = recs
        .iter()
        .position(|(_, r)| r.mode == Mode::Fault)
        .unwrap_or_else(|| panic!("the {sensor} link's stall made no fault"));
    let (at_s, rec) = &recs[first_fault];
    assert_eq!(
        rec.fault,
        Some(FaultReason::StaleData { sensor }),
        "at {at_s:.3} s"
    );
    assert_eq!(rec.link.stale_sensor, Some(sensor));
    assert_eq!(
        rec.link.silent_sensor, None,
        "heartbeats kept the link alive"
    );
    // Not before the last data and the timeout, and soon after (the last
    // data left at most a tick before the stall on an idle machine).
    let timeout_s = TIMEOUT_MS as f64 * 1e-3;
    assert!(
        last_data_s <= STALL_S + 0.01,
        "data until {last_data_s:.3} s"
    );
    assert!(
        *at_s > last_data_s + timeout_s - 0.01 && *at_s < last_data_s + timeout_s + 0.12,
        "faulted at {at_s:.3} s, the last data sent at {last_data_s:.3} s"
    );
    // Balancing with a torque before, zero from the fault's tick on.
    let before = &recs[..first_fault];
    assert!(before.iter().all(|(_, r)| r.mode == Mode::Balancing));
    assert!(
        before.iter().any(|(_, r)| r.command_nm.norm() > 0.01),
        "a torque was commanded before the stall"
    );
    for (t, r) in &recs[first_fault..] {
        assert_eq!(r.command_nm.norm(), 0.0, "at {t:.3} s");
        assert_eq!(r.mode, Mode::Fault);
    }
    eprintln!(
        "{sensor} data stopped at {last_data_s:.3} s: fault stale_data at {at_s:.3} s (timeout {TIMEOUT_MS} ms)"
    );
}

#[test]
fn an_imu_without_fresh_samples_faults_though_its_heartbeats_come() {
    check(Stall::Imu, "imu");
}

#[test]
fn motors_without_fresh_feedback_fault_though_their_heartbeats_come() {
    check(Stall::Motors, "motors");
}
