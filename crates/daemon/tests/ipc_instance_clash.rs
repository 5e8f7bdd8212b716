//! Two daemons on one iceoryx2 instance: the second ends at once with an
//! error that names the instance and the way out, `--ipc-instance`.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

#[test]
fn a_second_daemon_on_the_same_instance_is_told_to_use_ipc_instance() {
    let instance = format!("t{}-clash", std::process::id());
    let mut first = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "6",
            "--ipc-instance",
            &instance,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the first bbr run");
    // Wait until the first one's command service answers.
    let start = Instant::now();
    loop {
        let out = Command::new(BBR)
            .args(["cmd", "--instance", &instance, "arm"])
            .output()
            .expect("bbr cmd");
        if out.status.code() != Some(2) {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no first daemon");
        std::thread::sleep(Duration::from_millis(200));
    }
    let second = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "2",
            "--ipc-instance",
            &instance,
        ])
        .output()
        .expect("start the second bbr run");
    let _ = first.kill();
    let _ = first.wait();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "{stderr}");
    let first_line = stderr.lines().find(|l| l.contains("error")).unwrap_or("");
    assert!(first_line.contains("--ipc-instance"), "{stderr}");
    assert!(first_line.contains(&format!("\"{instance}\"")), "{stderr}");
    assert!(first_line.contains("in use"), "{stderr}");
}
