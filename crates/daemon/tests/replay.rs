//! `bbr replay`: a logged run of the loop (estimator, controller, safety
//! ramp, a controller switch) replays identically; a changed sensor value
//! or gain is found at the right tick; bad files exit 2 naming what is
//! missing.

mod log_common;

use bbr_daemon::runtime::log_thread::DEFAULT_FLUSH_INTERVAL;
use bbr_daemon::runtime::log_thread::LogThread;
use bbr_daemon::runtime::replay::{Replayer, replay_file};
use bbr_log::LogHeader;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::EstimatorKind;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::Mode;
use log_common::{SimLoop, out_dir};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn write_log(name: &str, header: &LogHeader, recs: &[LoopRecord]) -> PathBuf {
    write_log_paced(name, header, recs, DEFAULT_FLUSH_INTERVAL, None)
}

/// The log of `recs`, flushed every `flush`; with `pause`, 50 records at
/// a time with that pause between.
fn write_log_paced(
    name: &str,
    header: &LogHeader,
    recs: &[LoopRecord],
    flush: Duration,
    pause: Option<Duration>,
) -> PathBuf {
    let path = out_dir("replay").join(name);
    let (thread, mut queue) =
        LogThread::start(&path, header.clone(), recs.len() + 1, flush).unwrap();
    for (i, r) in recs.iter().enumerate() {
        assert!(queue.push(r));
        if let Some(p) = pause.filter(|_| i % 50 == 49) {
            std::thread::sleep(p);
        }
    }
    thread.finish().unwrap();
    path
}

/// 5 s of the complementary filter with the LQR and the torque filter,
/// switched to the SISO cascade at 3 s and back to the LQR at 4 s.
fn run_with_switches() -> (LogHeader, Vec<LoopRecord>) {
    let choices = LoopChoices {
        estimator: EstimatorKind::Complementary,
        torque_filter: true,
        ..LoopChoices::default()
    };
    let mut sim = SimLoop::new(choices, 21);
    sim.switch_at = Some((600, ControllerKind::Siso));
    let mut recs = sim.run(800);
    sim.switch_at = Some((800, ControllerKind::Lqr));
    recs.extend(sim.run(200));
    (sim.header.clone(), recs)
}

fn bbr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bbr"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_logged_run_replays_identically_through_its_controller_switches() {
    let (header, recs) = run_with_switches();
    // The run is a real one: it balanced, ramped in, and used both laws.
    assert!(recs.iter().all(|r| r.mode == Mode::Balancing));
    assert!(recs[10].ramp < 1.0 && recs[999].ramp == 1.0);
    assert_eq!(recs[700].controller, ControllerKind::Siso);
    assert!(recs.iter().any(|r| r.output.wheel_nm.norm() > 0.01));
    let path = write_log("identical.mcap", &header, &recs);
    let r = replay_file(&path).unwrap();
    assert!(r.recovery.complete);
    assert_eq!(r.report.ticks_compared, 1000);
    assert_eq!(r.report.controller_switches, 2);
    assert!(r.report.identical(), "{:?}", r.report.first_mismatch);

    // The command line: exit 0, "identical", and the JSON summary.
    let p = path.to_str().unwrap();
    let out = bbr(&["replay", p]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("identical"), "{text}");
    assert!(text.contains("1000 ticks, 2 controller switches"), "{text}");
    let out = bbr(&["replay", p, "--summary-json", "-"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["identical"], true);
    assert_eq!(v["ticks_compared"], 1000);
}

#[test]
fn replaying_without_the_switch_differs_at_the_switch() {
    // The switch matters: the same records claimed to be all-LQR differ
    // from tick 600 on.
    let (header, mut recs) = run_with_switches();
    for r in &mut recs {
        r.controller = ControllerKind::Lqr;
    }
    let mut replayer = Replayer::new(&header, "in memory").unwrap();
    for r in &recs {
        replayer.tick(r).unwrap();
    }
    let m = replayer.report().first_mismatch.clone().unwrap();
    assert_eq!(m.tick, 600, "{m:?}");
}

#[test]
fn a_changed_sensor_value_is_found_at_its_tick() {
    let (header, mut recs) = run_with_switches();
    // One accelerometer reading off by 1 mm/s² at tick 321: the estimate
    // of that very tick differs.
    recs[321].frame.accel_m_s2[0] += 1e-3;
    let path = write_log("sensor_changed.mcap", &header, &recs);
    let r = replay_file(&path).unwrap();
    assert!(!r.report.identical());
    let m = r.report.first_mismatch.clone().unwrap();
    assert_eq!(m.tick, 321, "{m:?}");
    assert!(m.field.starts_with("estimate."), "{m:?}");
    assert_ne!(m.logged, m.replayed);
    let out = bbr(&["replay", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("first at tick 321"), "{text}");
}

#[test]
fn a_changed_command_or_gain_is_found() {
    let (header, mut recs) = run_with_switches();
    // A command that the safety ramp does not explain.
    recs[450].command_nm[2] += 1e-9;
    let mut replayer = Replayer::new(&header, "in memory").unwrap();
    for r in &recs {
        replayer.tick(r).unwrap();
    }
    let m = replayer.report().first_mismatch.clone().unwrap();
    assert_eq!((m.tick, m.field.as_str()), (450, "command_3"));
    assert_eq!(replayer.report().ticks_mismatched, 1);

    // A config whose LQR weights differ: the first balancing tick differs
    // (in the torques: the estimate does not depend on the gains at tick 0).
    let (header, recs) = run_with_switches();
    let mut changed = header.clone();
    changed.config_toml = changed
        .config_toml
        .replacen("\nrho = 0.25", "\nrho = 0.3", 1);
    assert_ne!(
        changed.config_toml, header.config_toml,
        "the config sets rho = 0.25"
    );
    let mut replayer = Replayer::new(&changed, "in memory").unwrap();
    for r in &recs {
        replayer.tick(r).unwrap();
    }
    let m = replayer.report().first_mismatch.clone().unwrap();
    assert_eq!(m.tick, 0, "{m:?}");
    assert!(m.field.starts_with("tau_virtual"), "{m:?}");
}

#[test]
fn bad_files_exit_2_naming_the_file_and_what_is_missing() {
    let dir = out_dir("replay");
    let missing = dir.join("does-not-exist.mcap");
    let out = bbr(&["replay", missing.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("does-not-exist.mcap"), "{err}");

    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let out = bbr(&["replay", junk.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("junk.mcap") && err.contains("MCAP"), "{err}");

    // An MCAP file that is not a bbr log (no header metadata).
    let sim_log = dir.join("sim.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&sim_log).unwrap(),
    ))
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let out = bbr(&["replay", sim_log.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sim.mcap") && err.contains("bbr.header"),
        "{err}"
    );

    // A header without its config.
    let (mut header, recs) = run_with_switches();
    header.config_toml = "[robot]\nnonsense = 1\n".into();
    let path = write_log("bad_config.mcap", &header, &recs[..10]);
    let out = bbr(&["replay", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad_config.mcap") && err.contains("configuration"),
        "{err}"
    );
}

#[test]
fn a_cut_file_replays_what_it_recovers() {
    let (header, recs) = run_with_switches();
    // Flushed every 20 ms, written in 20 bursts 30 ms apart: many chunks.
    let path = write_log_paced(
        "whole.mcap",
        &header,
        &recs,
        Duration::from_millis(20),
        Some(Duration::from_millis(30)),
    );
    let bytes = std::fs::read(&path).unwrap();
    let cut = out_dir("replay").join("cut.mcap");
    // Cut in the middle: the footer, the summary and part of the data lost.
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let r = replay_file(Path::new(&cut)).unwrap();
    assert!(!r.recovery.complete);
    assert!(r.recovery.records > 0 && r.recovery.records < 1000);
    assert!(r.report.identical());
    let out = bbr(&["replay", cut.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("cut short"), "{text}");

    // --recovered: a complete copy of what the cut file holds.
    let fixed = out_dir("replay").join("cut-recovered.mcap");
    let out = bbr(&[
        "replay",
        cut.to_str().unwrap(),
        "--recovered",
        fixed.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0));
    let copy = replay_file(&fixed).unwrap();
    assert!(copy.recovery.complete);
    assert_eq!(copy.recovery.records, r.recovery.records);
    assert!(copy.report.identical());
    let bytes = std::fs::read(&fixed).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), 8);
    // The copy's messages are the cut file's, byte for byte.
    let messages = |b: &[u8]| -> Vec<(String, u64, Vec<u8>)> {
        mcap::MessageStream::new_with_options(b, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap()
            .map_while(|m| m.ok())
            .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
            .collect()
    };
    let cut_bytes = std::fs::read(&cut).unwrap();
    let from_cut = messages(&cut_bytes);
    let from_copy = messages(&bytes);
    assert_eq!(from_copy.len() as u64, copy.recovery.messages);
    assert_eq!(from_copy[..], from_cut[..from_copy.len()]);
}
