//! A long `bbr sim` shows its progress on standard error when that is a
//! terminal (here a pseudo-terminal), and draws nothing when it is not.

use std::io::Read;
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Command, Stdio};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

/// What the bar prints (`SimulatedTime`'s template).
const BAR_TEXT: &str = "ms simulated";

const SIM: [&str; 6] = ["sim", "--controller", "mpc", "--duration", "1.5", "--noise"];

/// A pseudo-terminal pair of 40 × 120 characters: (master, slave).
fn pty() -> (OwnedFd, OwnedFd) {
    let (mut master, mut slave) = (-1, -1);
    let size = libc::winsize {
        ws_row: 40,
        ws_col: 120,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two descriptors into the integers given and
    // reads the size; no name buffer or termios is passed.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            &size,
        )
    };
    assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors are fresh and owned by nothing else.
    unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) }
}

#[test]
fn a_simulation_on_a_terminal_shows_a_bar() {
    let (master, slave) = pty();
    let mut child = Command::new(BBR)
        .args(SIM)
        .arg("off")
        .stdout(Stdio::null())
        .stderr(Stdio::from(slave))
        .spawn()
        .expect("start bbr sim");
    // Read the terminal while it runs (its buffer is small); the read ends
    // with an error (EIO) once the child, the slave's last holder, is gone.
    let reader = std::thread::spawn(move || {
        let mut master = std::fs::File::from(master);
        let mut text = Vec::new();
        let mut buf = [0u8; 4096];
        while let Ok(n) = master.read(&mut buf) {
            if n == 0 {
                break;
            }
            text.extend_from_slice(&buf[..n]);
        }
        String::from_utf8_lossy(&text).to_string()
    });
    let status = child.wait().expect("wait for bbr sim");
    let text = reader.join().expect("reader");
    assert!(status.success(), "{text}");
    assert!(
        text.contains(BAR_TEXT),
        "no progress bar on the terminal: {text:?}"
    );
}

#[test]
fn a_simulation_with_stderr_piped_draws_no_bar() {
    let out = Command::new(BBR)
        .args(SIM)
        .arg("off")
        .output()
        .expect("bbr sim");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains(BAR_TEXT), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "terminal escapes: {stderr:?}");
}
