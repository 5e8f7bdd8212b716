//! The daemon does not run a controller whose loop, as the configuration
//! runs it, `bbr design check` finds unstable (issue 14): the thesis's SISO
//! cascade with the torque FIR's 10 ms (largest closed-loop |z| 1.0024)
//! throws the robot over at the first arm. `bbr run` refuses to start with
//! it, naming the settings that make it so, and a daemon started with the
//! LQR refuses to switch to it; with the shipped settings (no FIR) both
//! controllers are there.

use bbr_daemon::commands::model::Loaded;
use bbr_daemon::commands::run::build_supervisor;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::supervisor::{DaemonCommand, Verdict};
use std::process::Command;

fn with_fir(controller: ControllerKind) -> (Loaded, LoopChoices) {
    let mut loaded = Loaded::embedded().unwrap();
    loaded.config.controller.torque_filter = true;
    let choices = LoopChoices {
        controller,
        torque_filter: true,
        ..LoopChoices::default()
    };
    (loaded, choices)
}

#[test]
fn the_siso_cascade_with_the_fir_is_refused_at_start_and_as_a_switch() {
    let profile = SensorProfile::thesis();
    let (loaded, choices) = with_fir(ControllerKind::Siso);
    let err = build_supervisor(&loaded, &choices, &profile, None)
        .err()
        .expect("refused")
        .to_string();
    println!("{err}");
    for part in [
        "refusing to run the siso controller",
        "the SISO pitch loop is unstable",
        "5-tap torque FIR",
        "largest closed-loop |z| 1.0024",
        "[controller] torque_filter",
    ] {
        assert!(err.contains(part), "{part:?} not in {err}");
    }
    // The LQR with the FIR is stable (27.5° of phase margin): it runs, and
    // refuses the switch to the SISO cascade.
    let (loaded, choices) = with_fir(ControllerKind::Lqr);
    let mut sup = build_supervisor(&loaded, &choices, &profile, None).unwrap();
    match sup.command(DaemonCommand::Controller(ControllerKind::Siso)) {
        Verdict::Refused(why) => assert!(why.contains("unstable as configured"), "{why}"),
        v => panic!("{v:?}"),
    }
    assert!(matches!(
        sup.command(DaemonCommand::Controller(ControllerKind::None)),
        Verdict::Accepted
    ));
    // Shipped: no FIR, both there.
    let loaded = Loaded::embedded().unwrap();
    let mut sup = build_supervisor(&loaded, &LoopChoices::default(), &profile, None).unwrap();
    assert!(matches!(
        sup.command(DaemonCommand::Controller(ControllerKind::Siso)),
        Verdict::Accepted
    ));
}

/// The same from the command line: `bbr run --virtual` with such a config
/// exits 1 before the loop starts, with the reason.
#[test]
fn bbr_run_refuses_the_unstable_loop_before_it_starts() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let shipped = std::fs::read_to_string(root.join("config/robot.toml")).unwrap();
    let text = shipped
        .replacen("kind = \"lqr\" ", "kind = \"siso\"", 1)
        .replacen("torque_filter = false", "torque_filter = true ", 1);
    assert_ne!(text, shipped);
    let dir = std::env::temp_dir().join(format!("bbr-unstable-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.toml");
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args([
            "run",
            "--virtual",
            "--duration",
            "1",
            "--no-telemetry",
            "--config",
        ])
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("refusing to run the siso controller"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
