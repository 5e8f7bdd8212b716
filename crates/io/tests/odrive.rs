//! The ODrive backend against pty peers that answer as an ODrive does
//! (ASCII protocol: no echo, replies end in `\r\n`, `*N` checksums when
//! the command had one, an ignored line when its checksum is wrong), and
//! that can be told to misbehave.

use bbr_io::odrive::xor;
use bbr_io::{
    LinkFault, LinkMonitor, MotorFeedbackSource, MotorLink, MotorReading, MotorSink, MotorsConfig,
    OdriveAxisConfig, OdriveConfig, SerialPortConfig, TorqueCommand,
};
use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::f64::consts::TAU;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How the peer answers one `f` request.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// Garbage bytes instead of the reply.
    Garbage,
    /// One number only.
    Partial,
    /// The ODrive's own error reply.
    ErrorText,
    /// No reply at all.
    Silent,
    /// The reply 1.5 reply-timeouts late (and every later reply with it).
    Late,
    /// A wrong `*N` (only meaningful with checksums on).
    BadChecksum,
    /// `nan` for the position.
    NotFinite,
    /// An unsolicited line first, then the right reply.
    StrayThenGood,
}

#[derive(Default)]
struct PeerState {
    /// Every line received (checksum stripped), in order.
    log: Vec<String>,
    /// Position (turns) and velocity (turns/s) of axes 0 and 1.
    feedback: [(f32, f32); 2],
    /// The error word of axes 0 and 1.
    errors: [u32; 2],
    /// Faults to inject, one per `f` request, front first.
    script: VecDeque<Fault>,
    /// Lines whose checksum was wrong (ignored, as the ODrive does).
    bad_checksums: usize,
    /// Answer nothing at all.
    mute: bool,
}

struct Peer {
    state: Arc<Mutex<PeerState>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    path: String,
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

const REPLY_TIMEOUT_MS: u64 = 20;

fn reply(master: &mut TTYPort, text: &str, checksum: bool) {
    let mut line = text.to_owned();
    if checksum {
        line.push_str(&format!("*{}", xor(text.as_bytes())));
    }
    line.push_str("\r\n");
    master.write_all(line.as_bytes()).unwrap();
}

fn peer(feedback: [(f32, f32); 2]) -> Peer {
    let (mut master, slave) = TTYPort::pair().unwrap();
    master.set_timeout(Duration::from_millis(5)).unwrap();
    let path = slave.name().unwrap();
    let state = Arc::new(Mutex::new(PeerState {
        feedback,
        ..Default::default()
    }));
    let stop = Arc::new(AtomicBool::new(false));
    let (st, sp) = (Arc::clone(&state), Arc::clone(&stop));
    let thread = std::thread::spawn(move || {
        let _slave = slave;
        let mut pending = Vec::new();
        let mut buf = [0u8; 256];
        while !sp.load(Ordering::Relaxed) {
            let n = match master.read(&mut buf) {
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(_) => return,
            };
            pending.extend_from_slice(&buf[..n]);
            while let Some(end) = pending.iter().position(|&b| b == b'\n') {
                let raw: Vec<u8> = pending.drain(..=end).collect();
                let raw = String::from_utf8(raw).unwrap();
                let raw = raw.trim_end_matches(['\r', '\n']);
                let mut s = st.lock().unwrap();
                let (cmd, checksum) = match raw.rsplit_once('*') {
                    Some((body, sum)) => {
                        if sum.parse::<u8>().ok() != Some(xor(body.as_bytes())) {
                            s.bad_checksums += 1;
                            continue;
                        }
                        (body.trim_end().to_owned(), true)
                    }
                    None => (raw.to_owned(), false),
                };
                s.log.push(cmd.clone());
                if s.mute {
                    continue;
                }
                let words: Vec<&str> = cmd.split_whitespace().collect();
                match words.as_slice() {
                    ["f", axis] => {
                        let a: usize = axis.parse().unwrap();
                        let (pos, vel) = s.feedback[a];
                        let good = format!("{pos:.6} {vel:.6}");
                        match s.script.pop_front() {
                            None => reply(&mut master, &good, checksum),
                            Some(Fault::Garbage) => master.write_all(b"\x13\xff#%&\r\n").unwrap(),
                            Some(Fault::Partial) => {
                                reply(&mut master, &format!("{pos:.6}"), checksum)
                            }
                            Some(Fault::ErrorText) => {
                                reply(&mut master, "invalid command format", checksum)
                            }
                            Some(Fault::Silent) => {}
                            Some(Fault::Late) => {
                                // As an ODrive would be: busy, answering
                                // everything after this later too.
                                drop(s);
                                std::thread::sleep(Duration::from_millis(3 * REPLY_TIMEOUT_MS / 2));
                                reply(&mut master, &good, checksum);
                            }
                            Some(Fault::BadChecksum) => master
                                .write_all(format!("{good}*0\r\n").as_bytes())
                                .unwrap(),
                            Some(Fault::NotFinite) => {
                                reply(&mut master, &format!("nan {vel:.6}"), checksum)
                            }
                            Some(Fault::StrayThenGood) => {
                                reply(&mut master, "invalid property", checksum);
                                reply(&mut master, &good, checksum);
                            }
                        }
                    }
                    ["r", "vbus_voltage"] => reply(&mut master, "24.000000", checksum),
                    ["r", prop] if prop.starts_with("axis") && prop.ends_with(".error") => {
                        let a: usize = prop[4..5].parse().unwrap();
                        reply(&mut master, &s.errors[a].to_string(), checksum);
                    }
                    ["c", _, _] | ["w", _, _] => {}
                    _ => reply(&mut master, "unknown command", checksum),
                }
            }
        }
    });
    Peer {
        state,
        stop,
        thread: Some(thread),
        path,
    }
}

/// Wheels 1, 2 on axes 0, 1 of the first ODrive; wheel 3 on axis 0 of the
/// second, inverted.
fn config(a: &Peer, b: &Peer, checksum: bool) -> OdriveConfig {
    let port = |p: &Peer| SerialPortConfig::new(&p.path, 115_200);
    let mut cfg = OdriveConfig::new(
        vec![port(a), port(b)],
        [
            OdriveAxisConfig {
                port: 0,
                axis: 0,
                invert: false,
            },
            OdriveAxisConfig {
                port: 0,
                axis: 1,
                invert: false,
            },
            OdriveAxisConfig {
                port: 1,
                axis: 0,
                invert: true,
            },
        ],
        50,
    );
    cfg.reply_timeout_ms = REPLY_TIMEOUT_MS;
    cfg.error_poll_ms = 20;
    cfg.checksum = checksum;
    cfg
}

fn wait_until(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    cond()
}

fn expected_reading(r: &MotorReading) {
    let t = |turns: f32| f64::from(turns) * TAU;
    assert_eq!(r.wheel_angle_rad, [t(1.25), t(-3.5), t(-0.75)], "{r:?}");
    let v = |x: f32| (f64::from(x) * TAU) as f32;
    assert_eq!(r.wheel_velocity_rad_s, [v(0.5), v(-1.0), v(-2.0)], "{r:?}");
    assert_eq!(r.current_a, None);
    assert_eq!(r.device_time_us, None);
}

fn two_peers() -> (Peer, Peer) {
    (
        peer([(1.25, 0.5), (-3.5, -1.0)]),
        peer([(0.75, 2.0), (0.0, 0.0)]),
    )
}

#[test]
fn commands_feedback_and_errors_over_two_odrives() {
    let (a, b) = two_peers();
    b.state.lock().unwrap().errors[0] = 0x40;
    let mut link = MotorLink::start(&MotorsConfig::Odrive(config(&a, &b, false))).unwrap();

    // Start-up: torque control mode on every axis, then the bus voltage.
    assert!(wait_until(Duration::from_secs(2), || {
        a.state.lock().unwrap().log.len() >= 3 && !b.state.lock().unwrap().log.is_empty()
    }));
    assert_eq!(
        a.state.lock().unwrap().log[..3],
        [
            "w axis0.controller.config.control_mode 1",
            "w axis1.controller.config.control_mode 1",
            "r vbus_voltage"
        ]
    );

    // Idle polls bring feedback before any command, and send no `c`.
    assert!(wait_until(Duration::from_secs(2), || link
        .latest()
        .is_some()));
    expected_reading(&link.latest().unwrap());
    assert!(
        !a.state
            .lock()
            .unwrap()
            .log
            .iter()
            .any(|l| l.starts_with('c'))
    );

    // A command: closed loop once, then torques (wheel 3 inverted).
    let cmd = TorqueCommand {
        torque_nm: [0.5, -0.25, 0.125],
        enable: [true, true, true],
    };
    for _ in 0..3 {
        link.send(&cmd).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(wait_until(Duration::from_secs(1), || {
        b.state
            .lock()
            .unwrap()
            .log
            .iter()
            .filter(|l| l.starts_with("c "))
            .count()
            >= 3
    }));
    {
        let la = &a.state.lock().unwrap().log;
        let lb = &b.state.lock().unwrap().log;
        let count = |log: &[String], s: &str| log.iter().filter(|l| *l == s).count();
        assert_eq!(count(la, "w axis0.requested_state 8"), 1);
        assert_eq!(count(la, "w axis1.requested_state 8"), 1);
        assert_eq!(count(lb, "w axis0.requested_state 8"), 1);
        assert_eq!(count(la, "c 0 0.500000"), 3);
        assert_eq!(count(la, "c 1 -0.250000"), 3);
        assert_eq!(count(lb, "c 0 -0.125000"), 3);
        // Every torque line comes right before its axis's feedback request.
        let i = la.iter().position(|l| l == "c 1 -0.250000").unwrap();
        assert_eq!(la[i + 1], "f 1");
    }

    // The error poll maps axis errors to wheel faults.
    assert!(wait_until(Duration::from_secs(1), || {
        link.latest().unwrap().wheel_faults == [0, 0, 0x40]
    }));

    // Disabling one wheel idles its axis and stops its torques.
    let off = TorqueCommand {
        torque_nm: [0.5, -0.25, 0.125],
        enable: [true, false, true],
    };
    link.send(&off).unwrap();
    assert!(wait_until(Duration::from_secs(1), || {
        a.state
            .lock()
            .unwrap()
            .log
            .iter()
            .any(|l| l == "w axis1.requested_state 1")
    }));
    let c1_before = a
        .state
        .lock()
        .unwrap()
        .log
        .iter()
        .filter(|l| l.starts_with("c 1"))
        .count();
    link.send(&off).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    let c1_after = a
        .state
        .lock()
        .unwrap()
        .log
        .iter()
        .filter(|l| l.starts_with("c 1"))
        .count();
    assert_eq!(c1_before, c1_after);

    // (The peers answer every request; a machine loaded enough to delay a
    // reply past its timeout would show here as no_reply, which is why the
    // counters are only printed.)
    let h = link.health(Instant::now());
    eprintln!("two ODrives: {:?}", h.counters);
    assert!(h.counters.frames_ok > 20, "{:?}", h.counters);
    assert_eq!(h.counters.crc_errors, 0);

    // Dropping the link idles every axis.
    let (na, nb) = (
        a.state.lock().unwrap().log.len(),
        b.state.lock().unwrap().log.len(),
    );
    drop(link);
    let idled = |p: &Peer, from: usize, axes: &[&str]| {
        wait_until(Duration::from_secs(1), || {
            let log = &p.state.lock().unwrap().log;
            axes.iter().all(|a| log[from..].iter().any(|l| l == a))
        })
    };
    assert!(idled(
        &a,
        na,
        &["w axis0.requested_state 1", "w axis1.requested_state 1"]
    ));
    assert!(idled(&b, nb, &["w axis0.requested_state 1"]));
}

fn run_faults(checksum: bool, faults: &[Fault]) -> bbr_io::LinkCounters {
    let (a, b) = two_peers();
    a.state.lock().unwrap().script = faults.iter().copied().collect();
    let mut cfg = config(&a, &b, checksum);
    cfg.error_poll_ms = 0;
    let mut link = MotorLink::start(&MotorsConfig::Odrive(cfg)).unwrap();
    // Run the loop at 200 Hz until the script is used up and a few more
    // readings came; every reading must be right.
    let mut readings = 0;
    let mut last_seq = None;
    let end = Instant::now() + Duration::from_secs(5);
    let cmd = TorqueCommand {
        torque_nm: [0.1, 0.2, 0.3],
        enable: [true; 3],
    };
    while Instant::now() < end {
        link.send(&cmd).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        if let Some(r) = link.latest() {
            expected_reading(&r);
            if last_seq != Some(r.seq) {
                readings += 1;
                last_seq = Some(r.seq);
            }
        }
        if a.state.lock().unwrap().script.is_empty() && readings > 40 {
            break;
        }
    }
    assert!(a.state.lock().unwrap().script.is_empty());
    assert!(readings > 40, "{readings} readings");
    let c = link.health(Instant::now()).counters;
    eprintln!("checksum {checksum}, {} faults: {c:?}", faults.len());
    c
}

#[test]
fn malformed_replies_are_dropped_and_counted() {
    use Fault::*;
    let faults = [
        Garbage,
        Partial,
        ErrorText,
        Silent,
        NotFinite,
        StrayThenGood,
        Late,
        Silent,
        Garbage,
    ];
    let c = run_faults(false, &faults);
    // Each refused line is dropped and counted once: garbage ×2, partial,
    // error text, nan, the stray line, and the late reply (discarded when
    // the port gets back in step). Each fault but the stray line leaves a
    // request unanswered. (At least: on a loaded machine a slow reply may
    // add to both; what must never happen is a wrong reading, which
    // `run_faults` checks at every tick.)
    assert!(c.framing_errors >= 7, "{c:?}");
    assert!(c.no_reply >= 8, "{c:?}");
    assert_eq!(c.crc_errors, 0);
    assert_eq!(c.dropped, c.framing_errors);
    assert_eq!(c.reopens, 0);
}

#[test]
fn checksums_are_sent_and_checked() {
    use Fault::*;
    let c = run_faults(true, &[BadChecksum, Garbage, BadChecksum, StrayThenGood]);
    // Two wrong checksums; the garbage and the stray line are refused too
    // (the garbage has no checksum either); three requests go unanswered.
    assert!(c.crc_errors >= 1, "{c:?}");
    assert!(c.dropped >= 4, "{c:?}");
    assert!(c.no_reply >= 3, "{c:?}");
    assert_eq!(c.dropped, c.crc_errors + c.framing_errors);
}

#[test]
fn the_odrive_accepts_our_checksums() {
    let (a, b) = two_peers();
    let mut link = MotorLink::start(&MotorsConfig::Odrive(config(&a, &b, true))).unwrap();
    link.send(&TorqueCommand {
        torque_nm: [0.5; 3],
        enable: [true; 3],
    })
    .unwrap();
    assert!(wait_until(Duration::from_secs(2), || {
        a.state
            .lock()
            .unwrap()
            .log
            .iter()
            .any(|l| l == "c 0 0.500000")
    }));
    assert!(wait_until(Duration::from_secs(2), || link
        .latest()
        .is_some()));
    assert_eq!(a.state.lock().unwrap().bad_checksums, 0);
    assert_eq!(b.state.lock().unwrap().bad_checksums, 0);
}

#[test]
fn a_mute_odrive_faults_the_link() {
    let (a, b) = two_peers();
    let mut link = MotorLink::start(&MotorsConfig::Odrive(config(&a, &b, false))).unwrap();
    assert!(wait_until(Duration::from_secs(2), || link
        .latest()
        .is_some()));
    assert_eq!(link.health(Instant::now()).fault, None);
    b.state.lock().unwrap().mute = true;
    let muted = Instant::now();
    assert!(wait_until(Duration::from_secs(2), || {
        matches!(
            link.health(Instant::now()).fault,
            Some(LinkFault::Silent { timeout_ms: 50, .. })
        )
    }));
    let seen = muted.elapsed();
    assert!(seen < Duration::from_millis(50 + 20), "{seen:?}");
    assert!(link.health(Instant::now()).counters.no_reply > 0);
    // It answers again: the fault clears.
    b.state.lock().unwrap().mute = false;
    assert!(wait_until(Duration::from_secs(2), || {
        link.health(Instant::now()).fault.is_none()
    }));
}

#[test]
fn the_axis_mapping_is_validated() {
    let (a, b) = two_peers();
    let mut cfg = config(&a, &b, false);
    cfg.wheels[2] = OdriveAxisConfig {
        port: 0,
        axis: 1,
        invert: false,
    };
    let err = MotorLink::start(&MotorsConfig::Odrive(cfg))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("motors.odrive.wheels[2]") && err.contains("wheels[1]"),
        "{err}"
    );
    let mut cfg = config(&a, &b, false);
    cfg.wheels[0].axis = 2;
    let err = MotorLink::start(&MotorsConfig::Odrive(cfg))
        .unwrap_err()
        .to_string();
    assert!(err.contains("motors.odrive.wheels[0].axis"), "{err}");
    let mut cfg = config(&a, &b, false);
    cfg.ports[1].path = "/dev/bbr-no-odrive".into();
    let err = MotorLink::start(&MotorsConfig::Odrive(cfg))
        .unwrap_err()
        .to_string();
    assert!(err.contains("/dev/bbr-no-odrive"), "{err}");
}
