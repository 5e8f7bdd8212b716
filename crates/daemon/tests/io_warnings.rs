//! bbr-io's `tracing` events reach the daemon's standard error (issue 19):
//! `bbr run` on two pseudo-terminals whose IMU side goes away warns that
//! the serial port was lost, naming it; `--log-level error` silences it.

use serialport::{SerialPort, TTYPort};
use std::io::Read;
use std::os::fd::AsRawFd;
use std::process::{Command, Stdio};
use std::time::Duration;

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

/// A pty pair whose descriptors the child does not inherit (serialport
/// opens them without `O_CLOEXEC`: a child holding the master would keep
/// the device alive after the test closed it).
fn pty_pair() -> (TTYPort, TTYPort) {
    let (master, slave) = TTYPort::pair().unwrap();
    for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
        // SAFETY: fcntl on descriptors this process owns and keeps open.
        let r = unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        assert_eq!(r, 0, "fcntl(FD_CLOEXEC)");
    }
    (master, slave)
}

/// `bbr run` on a fake IMU and motor board whose IMU port closes after
/// 0.5 s; its standard error.
fn stderr_of_a_run_whose_imu_port_closes(extra: &[&str]) -> (String, String) {
    let (imu_master, imu_slave) = pty_pair();
    let (_motor_master, motor_slave) = pty_pair();
    let imu_path = imu_slave.name().unwrap();
    let motor_path = motor_slave.name().unwrap();
    let mut child = Command::new(BBR)
        .args(["run", "--imu", &imu_path, "--motors", &motor_path])
        .args([
            "--no-telemetry",
            "--duration",
            "1.5",
            "--link-timeout-ms",
            "250",
        ])
        .args(extra)
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    // The device goes away: both sides of its pty closed.
    drop(imu_master);
    drop(imu_slave);
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let _ = child.wait();
    (err, imu_path)
}

#[test]
fn a_lost_serial_port_is_a_warning_on_the_daemons_stderr() {
    let (err, imu) = stderr_of_a_run_whose_imu_port_closes(&[]);
    let lost = err
        .lines()
        .find(|l| l.contains("WARN") && l.contains("serial port") && l.contains(&imu))
        .unwrap_or_else(|| panic!("no warning naming {imu}:\n{err}"));
    eprintln!("{lost}");

    let (quiet, _) = stderr_of_a_run_whose_imu_port_closes(&["--log-level", "error"]);
    assert!(!quiet.contains("WARN"), "{quiet}");
}
