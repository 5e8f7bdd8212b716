//! `bbr replay`: a logged run of the loop (estimator, controller, safety
//! ramp, a controller switch) replays identically; a changed sensor value
//! or gain is found at the right tick; bad files exit 2 naming what is
//! missing.

mod log_common;

use bbr_daemon::runtime::log_thread::DEFAULT_FLUSH_INTERVAL;
use bbr_daemon::runtime::log_thread::LogThread;
use bbr_daemon::runtime::replay::{ReplayVerdict, Replayer, replay_file};
use bbr_log::LogFile;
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
    // Armed at tick 0, balancing once the estimate has settled upright
    // (0.1 s: from the 20th tick at the earliest).
    let armed = recs.iter().take_while(|r| r.mode == Mode::Armed).count();
    assert!((19..40).contains(&armed), "armed for {armed} ticks");
    assert!(recs[armed..].iter().all(|r| r.mode == Mode::Balancing));
    assert!(recs[armed + 10].ramp < 1.0 && recs[999].ramp == 1.0);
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
    // What it holds replays identically, but a cut file is not the whole
    // log: exit 3, never "identical".
    assert_eq!(r.verdict(), ReplayVerdict::Unverified);
    let out = bbr(&["replay", cut.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{text}");
    assert!(text.contains("cut short"), "{text}");
    assert!(text.contains("NOT VERIFIED"), "{text}");

    // --recovered: a complete copy of what the cut file holds.
    let fixed = out_dir("replay").join("cut-recovered.mcap");
    let out = bbr(&[
        "replay",
        cut.to_str().unwrap(),
        "--recovered",
        fixed.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "the cut file itself is replayed"
    );
    let copy = replay_file(&fixed).unwrap();
    assert!(copy.recovery.complete);
    assert_eq!(
        copy.verdict(),
        ReplayVerdict::Identical,
        "{:?}",
        copy.problems()
    );
    assert_eq!(copy.recovery.records, r.recovery.records);
    assert!(copy.report.identical());
    let bytes = std::fs::read(&fixed).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(
        summary.channels.len(),
        bbr_log::messages::TOPICS.len() + bbr_foxglove::TOPICS.len()
    );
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

/// `bbr replay FILE`'s standard output, once it exited with `code`.
fn replay_exits(file: &Path, code: i32) -> String {
    let out = bbr(&["replay", file.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(code), "{text}");
    text
}

/// A log of 1000 ticks in many chunks (flushed every 20 ms, written in
/// bursts 30 ms apart), and the ticks of each chunk, in file order.
fn chunked_log(name: &str) -> (PathBuf, Vec<Vec<u64>>) {
    let (header, recs) = run_with_switches();
    let path = write_log_paced(
        name,
        &header,
        &recs,
        Duration::from_millis(20),
        Some(Duration::from_millis(30)),
    );
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut indexes = summary.chunk_indexes.clone();
    indexes.sort_by_key(|i| i.chunk_start_offset);
    let ticks = indexes
        .iter()
        .map(|i| {
            let mut t: Vec<u64> = summary
                .stream_chunk(&bytes, i)
                .unwrap()
                .map(|m| u64::from(m.unwrap().sequence))
                .collect();
            t.dedup();
            t
        })
        .collect::<Vec<_>>();
    assert!(ticks.len() >= 3, "{} chunks", ticks.len());
    assert_eq!(ticks.iter().map(Vec::len).sum::<usize>(), 1000);
    (path, ticks)
}

/// A copy of `path` with one bit flipped in the middle of the compressed
/// data of its chunk `k` (0-based, file order).
fn with_bit_flipped_in_chunk(path: &Path, k: usize, name: &str) -> PathBuf {
    let mut bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut indexes = summary.chunk_indexes.clone();
    indexes.sort_by_key(|i| i.chunk_start_offset);
    let i = &indexes[k];
    // The chunk record's second half is compressed data (its header is a
    // few dozen bytes).
    let at = (i.chunk_start_offset + i.chunk_length * 3 / 4) as usize;
    bytes[at] ^= 0x10;
    let out = out_dir("replay").join(name);
    std::fs::write(&out, bytes).unwrap();
    out
}

fn ticks_of(path: &Path) -> Vec<u64> {
    let mut ticks = Vec::new();
    LogFile::open(path)
        .unwrap()
        .for_each_record(|r| ticks.push(r.tick))
        .unwrap();
    ticks
}

#[test]
fn a_bit_flipped_in_the_middle_of_a_complete_log_is_not_identical() {
    let (path, chunks) = chunked_log("flip-whole.mcap");
    let middle = chunks.len() / 2;
    let bad = with_bit_flipped_in_chunk(&path, middle, "flip-middle.mcap");
    let r = replay_file(&bad).unwrap();
    assert!(r.recovery.complete);
    // The bad chunk is skipped, the chunks after it read.
    assert_eq!(
        r.recovery.bad_chunks.len(),
        1,
        "{:?}",
        r.recovery.bad_chunks
    );
    assert_eq!(r.recovery.bad_chunks[0].index, middle as u64);
    let lost = chunks[middle].len() as u64;
    assert_eq!(r.recovery.records, 1000 - lost);
    assert_eq!(r.verdict(), ReplayVerdict::Unverified);
    let text = replay_exits(&bad, 3);
    assert!(!text.contains("result:    identical"), "{text}");
    assert!(
        text.contains(&format!("{} ticks of 1000 in the file", 1000 - lost)),
        "{text}"
    );
    assert!(text.contains(&format!("chunk {} ", middle + 1)), "{text}");
    let out = bbr(&["replay", bad.to_str().unwrap(), "--summary-json", "-"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["identical"], false);
    assert_eq!(v["verdict"], "unverified");
    assert_eq!(v["records_in_file"], 1000);
    assert_eq!(v["records"], 1000 - lost);
}

#[test]
fn a_bit_flipped_in_the_first_chunk_is_not_identical() {
    let (path, chunks) = chunked_log("flip-first-whole.mcap");
    let bad = with_bit_flipped_in_chunk(&path, 0, "flip-first.mcap");
    let r = replay_file(&bad).unwrap();
    assert_eq!(r.recovery.bad_chunks.len(), 1);
    assert_eq!(r.recovery.records, 1000 - chunks[0].len() as u64);
    let text = replay_exits(&bad, 3);
    assert!(text.contains("NOT VERIFIED"), "{text}");
    assert!(text.contains("chunk 1 "), "{text}");
}

#[test]
fn a_file_cut_at_ten_percent_or_without_ticks_is_not_identical() {
    let (path, _) = chunked_log("cut10-whole.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let cut = out_dir("replay").join("cut10.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 10]).unwrap();
    let text = replay_exits(&cut, 3);
    assert!(
        text.contains("cut short") && text.contains("NOT VERIFIED"),
        "{text}"
    );
    assert!(text.contains("of an unknown number in the file"), "{text}");

    // A complete log that holds no tick.
    let (header, _) = run_with_switches();
    let empty = write_log("no-ticks.mcap", &header, &[]);
    let r = replay_file(&empty).unwrap();
    assert!(r.recovery.complete);
    assert_eq!(r.recovery.records, 0);
    assert_eq!(r.verdict(), ReplayVerdict::Unverified);
    let text = replay_exits(&empty, 3);
    assert!(text.contains("no tick was read"), "{text}");
    assert!(text.contains("0 ticks of 0 in the file"), "{text}");
}

#[test]
fn recovering_skips_a_bad_chunk_and_keeps_the_chunks_after_it() {
    let (path, chunks) = chunked_log("recover-whole.mcap");
    let k = 1;
    let bad = with_bit_flipped_in_chunk(&path, k, "recover-bad.mcap");
    let fixed = out_dir("replay").join("recover-fixed.mcap");
    let out = bbr(&[
        "replay",
        bad.to_str().unwrap(),
        "--recovered",
        fixed.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want: Vec<u64> = chunks
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != k)
        .flat_map(|(_, t)| t.iter().copied())
        .collect();
    assert_eq!(
        ticks_of(&fixed),
        want,
        "every other chunk's ticks, the last ones too"
    );
    assert_eq!(*want.last().unwrap(), 999);
}

#[test]
fn recovered_never_writes_over_its_input() {
    let (path, _) = chunked_log("self-whole.mcap");
    let bad = with_bit_flipped_in_chunk(&path, 1, "self-bad.mcap");
    let before = std::fs::read(&bad).unwrap();
    let dir = out_dir("replay");
    let link = dir.join("self-link.mcap");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&bad, &link).unwrap();
    let hard = dir.join("self-hard.mcap");
    let _ = std::fs::remove_file(&hard);
    std::fs::hard_link(&bad, &hard).unwrap();
    let dotted = dir.join(".").join("self-bad.mcap");
    for out in [&bad, &link, &hard, &dotted] {
        let res = bbr(&[
            "replay",
            bad.to_str().unwrap(),
            "--recovered",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{}: {err}", out.display());
        assert!(
            err.contains("--recovered") && err.contains("self-bad.mcap"),
            "{err}"
        );
        assert_eq!(
            std::fs::read(&bad).unwrap(),
            before,
            "{} left alone",
            out.display()
        );
    }
}
