//! A killed daemon's iceoryx2 resources: they block a new daemon until
//! `remove_stale_resources` removes them.
//!
//! The test runs in an iceoryx2 configuration of its own (a unique file
//! prefix) in which iceoryx2 does not clean up dead nodes by itself when
//! nodes are created, dropped or services opened, so that only the function
//! under test can, and no other process on the machine interferes.

use std::io::{BufRead, BufReader};
use std::process::{Command as Process, Stdio};

use bbr_telemetry::{
    CommandServer, CreateFailure, IpcConfig, TelemetryPublisher, remove_stale_resources_with_config,
};
use iceoryx2::prelude::{FileName, SemanticString};

const CHILD_ENV: &str = "BBR_TELEMETRY_STALE_CHILD";

/// The isolated configuration of a prefix; iceoryx2's own clean-ups of
/// dead nodes off unless the prefix starts with "auto".
fn config(prefix: &str) -> IpcConfig {
    let mut c = IpcConfig::default();
    c.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    let auto = prefix.starts_with("auto");
    c.global.node.cleanup_dead_nodes_on_creation = auto;
    c.global.node.cleanup_dead_nodes_on_destruction = auto;
    c.global.service.cleanup_dead_nodes_on_open = auto;
    c
}

/// Starts the child daemon in the configuration of `prefix`, waits until
/// it holds its ports, and SIGKILLs it.
fn kill_a_daemon(prefix: &str) {
    let mut child = Process::new(std::env::current_exe().expect("test binary"))
        .args(["--exact", "child_daemon", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, prefix)
        .stdout(Stdio::piped())
        .spawn()
        .expect("child");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            stdout.read_line(&mut line).expect("child output") > 0,
            "child ended"
        );
        if line.trim_end().ends_with("CHILD-READY") {
            break;
        }
    }
    // SIGKILL: the child cannot clean anything up.
    child.kill().expect("kill");
    child.wait().expect("reap");
}

/// Removes this prefix's global management segment, which iceoryx2 keeps
/// in /dev/shm for good (16 bytes).
fn remove_global_segment(prefix: &str) {
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// In the child: become the daemon's publisher and server, say so, and
/// wait to be killed.
#[test]
fn child_daemon() {
    let Ok(prefix) = std::env::var(CHILD_ENV) else {
        return; // not the child
    };
    let c = config(&prefix);
    let _publisher = TelemetryPublisher::create_with_config("stale", &c).expect("publisher");
    let _server = CommandServer::create_with_config("stale", &c).expect("server");
    // The harness prints "test child_daemon ... " without a newline first.
    println!("CHILD-READY");
    loop {
        std::thread::park();
    }
}

#[test]
fn a_killed_daemons_ports_are_removed_and_a_new_daemon_can_start() {
    let prefix = format!("bbrtest{}_", std::process::id());
    let c = config(&prefix);

    kill_a_daemon(&prefix);

    // Its publisher and server are still registered: a new daemon cannot
    // take their places (each service takes one).
    let err = TelemetryPublisher::create_with_config("stale", &c).expect_err("stale publisher");
    assert!(matches!(err.source, CreateFailure::Publisher(_)), "{err}");
    let err = CommandServer::create_with_config("stale", &c).expect_err("stale server");
    assert!(matches!(err.source, CreateFailure::Server(_)), "{err}");

    let report = remove_stale_resources_with_config(&c).expect("cleanup");
    // The child's two nodes (one per port), and the two nodes of the
    // failed attempts just above (dropped without cleaning up: not dead).
    assert!(report.removed >= 1, "{report:?}");
    assert_eq!(report.removed, 2, "{report:?}");
    assert_eq!(report.failed, 0, "{report:?}");

    let _publisher = TelemetryPublisher::create_with_config("stale", &c).expect("new publisher");
    let _server = CommandServer::create_with_config("stale", &c).expect("new server");
    assert_eq!(
        remove_stale_resources_with_config(&c)
            .expect("cleanup")
            .removed,
        0,
        "nothing left to remove, and live nodes are not touched"
    );
    drop((_publisher, _server));
    remove_global_segment(&prefix);
}

/// With iceoryx2's default settings a new node already removes dead
/// nodes' resources when it is created: the explicit call at the daemon's
/// start is a second line (and finds nothing left).
#[test]
fn with_iceoryx2_defaults_a_new_daemon_starts_after_a_killed_one() {
    let prefix = format!("autotest{}_", std::process::id());
    let c = config(&prefix);
    kill_a_daemon(&prefix);
    let _publisher = TelemetryPublisher::create_with_config("stale", &c).expect("new publisher");
    let _server = CommandServer::create_with_config("stale", &c).expect("new server");
    let report = remove_stale_resources_with_config(&c).expect("cleanup");
    assert_eq!(report.removed, 0, "{report:?}");
    drop((_publisher, _server));
    remove_global_segment(&prefix);
}

#[test]
fn the_global_cleanup_runs() {
    // Whatever other processes left, it lists and cleans without error.
    bbr_telemetry::remove_stale_resources().expect("cleanup in the global configuration");
}
