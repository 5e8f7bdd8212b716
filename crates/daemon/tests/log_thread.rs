//! The daemon's MCAP log on its thread: records of the real loop against
//! the simulated robot written and read back exactly; a full queue drops,
//! counts and never blocks; a SIGKILLed writer loses at most the last
//! second.

mod log_common;

use bbr_daemon::runtime::log_thread::DEFAULT_FLUSH_INTERVAL;
use bbr_daemon::runtime::log_thread::LogThread;
use bbr_daemon::runtime::replay::replay_file;
use bbr_log::LogFile;
use bbr_log::messages::TOPICS;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::{FaultReason, Mode};
use log_common::{SimLoop, out_dir};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::time::{Duration, Instant};

fn read_all(path: &Path) -> (Vec<LoopRecord>, bbr_log::Recovery) {
    let log = LogFile::open(path).unwrap();
    let mut out = Vec::new();
    let rec = log.for_each_record(|r| out.push(*r)).unwrap();
    (out, rec)
}

/// 5 s of the loop, with awkward values and every optional part set on some ticks.
fn records() -> (SimLoop, Vec<LoopRecord>) {
    let mut sim = SimLoop::new(LoopChoices::default(), 7);
    let mut recs = sim.run(1000);
    // Values whose decimal text is long or special: they must come back
    // bit for bit.
    let awkward = [
        0.1 + 0.2,
        1e-310,
        f64::MAX,
        -0.0,
        f64::MIN_POSITIVE,
        5e-324,
        -1.0 / 3.0,
        123_456_789.123_456_79,
    ];
    for (i, v) in awkward.iter().enumerate() {
        recs[10].reference.state[i] = *v;
        recs[11].frame.gyro_rad_s[0][i % 3] = *v;
        recs[12].output.estimate[i] = -*v;
    }
    recs[20].fault = Some(FaultReason::TiltLimit {
        tilt_rad: 0.4,
        limit_rad: 0.349,
    });
    recs[20].mode = Mode::Fault;
    recs[21].fault = Some(FaultReason::SensorSilent { sensor: "motors" });
    recs[22].fault = Some(FaultReason::CurrentMismatch {
        wheel: 2,
        commanded_a: 1.5,
        measured_a: -0.25,
    });
    recs[23].fault = Some(FaultReason::OverrunStreak { ticks: 6 });
    recs[24].fault = Some(FaultReason::MotorFault { bits: 0x81 });
    recs[25].fault = Some(FaultReason::NonFinite);
    // The slip detector's findings and fault, and a simulated wheel slipping.
    let spin_up = bbr_core::estimate::WheelSlip {
        wheel: Some(2),
        cause: bbr_core::estimate::SlipCause::SpinUp,
        accel_rad_s2: -1234.5678,
        spin_rad_s: 0.1 + 0.2,
    };
    recs[29].slip = Some(spin_up);
    recs[29].fault = Some(FaultReason::WheelSlip {
        wheel: Some(2),
        cause: "spin_up",
        accel_rad_s2: -1234.5678,
        spin_rad_s: 0.1 + 0.2,
    });
    recs[30].slip = Some(bbr_core::estimate::WheelSlip {
        wheel: None,
        cause: bbr_core::estimate::SlipCause::Slide,
        ..spin_up
    });
    recs[30].fault = Some(FaultReason::WheelSlip {
        wheel: None,
        cause: "slide",
        accel_rad_s2: 3.0,
        spin_rad_s: -2.5,
    });
    if let Some(t) = &mut recs[31].frame.truth {
        t.wheel_slipping = [true, false, true];
    }
    recs[26].link.silent_sensor = Some("imu");
    recs[26].link.motor_fault_bits = 0xdead;
    recs[27].frame.truth = None;
    // No new sample: the loop reads slot 0 only, and the log keeps that
    // one (the unused slots read back as zero).
    recs[28].frame.gyro_count = 0;
    for g in &mut recs[28].frame.gyro_rad_s[1..] {
        *g = nalgebra::Vector3::zeros();
    }
    (sim, recs)
}

#[test]
fn every_record_reads_back_exactly_and_opens_as_json_with_schemas() {
    let (sim, recs) = records();
    let n = recs.len() as u64;
    let path = out_dir("log_thread").join("five_seconds.mcap");
    let (thread, mut queue) =
        LogThread::start(&path, sim.header.clone(), 2048, DEFAULT_FLUSH_INTERVAL).unwrap();
    for r in &recs {
        assert!(queue.push(r));
    }
    assert_eq!(queue.dropped(), 0);
    let stats = thread.finish().unwrap();
    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.writer.records, n);
    eprintln!(
        "{} records, {} flushes, flush max {:.0} us, total {:.0} us",
        stats.writer.records,
        stats.writer.flushes,
        stats.writer.flush_max_ns as f64 * 1e-3,
        stats.writer.flush_total_ns as f64 * 1e-3
    );

    // With the mcap crate alone: channels, schemas, counts, times.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_seq: BTreeMap<String, u32> = BTreeMap::new();
    let mut loop_zero: Option<u64> = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        if bbr_foxglove::TOPICS.contains(&topic.as_str()) {
            // The 3D view's, protobuf (`foxglove_view.rs`).
            assert_eq!(m.channel.message_encoding, "protobuf");
            continue;
        }
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema");
        let schema: Value = serde_json::from_slice(&schema.data).unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        let tick = v["tick"].as_u64().unwrap();
        let rec = &recs[tick as usize];
        // A wall-clock log: UTC log times, spaced as the ticks.
        let zero = *loop_zero.get_or_insert(m.log_time - rec.t_ns);
        assert!(
            zero > 1_600_000_000_000_000_000,
            "{topic}: {zero} is no UTC time"
        );
        assert_eq!(m.log_time, zero + rec.t_ns, "{topic}");
        assert_eq!(m.publish_time, m.log_time, "{topic}");
        assert_eq!(m.sequence, tick as u32, "{topic}");
        assert_eq!(
            v["timestamp"]["sec"].as_u64().unwrap(),
            rec.t_ns / 1_000_000_000
        );
        assert_eq!(
            v["timestamp"]["nsec"].as_u64().unwrap(),
            rec.t_ns % 1_000_000_000
        );
        // Foxglove: the message's keys are its schema's properties, all required.
        let props = schema["properties"].as_object().unwrap();
        let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
        let mut required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        required.sort_unstable();
        let mut key_strs: Vec<&str> = keys.iter().map(|k| k.as_str()).collect();
        key_strs.sort_unstable();
        // `measurement_offset` is the one optional property: only a
        // scenario's measurement disturbance sets it.
        let mut prop_keys: Vec<&str> = props
            .keys()
            .map(|k| k.as_str())
            .filter(|k| *k != "measurement_offset" || keys.iter().any(|m| m.as_str() == *k))
            .collect();
        prop_keys.sort_unstable();
        assert_eq!(key_strs, prop_keys, "{topic}");
        assert_eq!(key_strs, required, "{topic}");
        if let Some(prev) = last_seq.insert(topic.clone(), m.sequence) {
            // Tick 27 has no truth.
            let step = if topic == "/truth" && tick == 28 {
                2
            } else {
                1
            };
            assert_eq!(m.sequence, prev + step, "{topic}: in order");
        }
        *counts.entry(topic).or_default() += 1;
    }
    for topic in TOPICS {
        let want = if topic == "/truth" { n - 1 } else { n };
        assert_eq!(counts[topic], want, "{topic}");
        assert_eq!(stats.writer.messages[topic], want, "{topic}");
    }
    assert_eq!(
        summary.channels.len(),
        TOPICS.len() + bbr_foxglove::TOPICS.len()
    );
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );

    // Our reader: every record back, equal field for field, floats bit for bit.
    let (back, recovery) = read_all(&path);
    assert!(recovery.complete);
    assert_eq!(recovery.stopped_by, None);
    assert_eq!(recovery.records, n);
    assert_eq!(back.len(), recs.len());
    for (a, b) in back.iter().zip(&recs) {
        assert_eq!(a, b, "tick {}", b.tick);
    }
    for i in 0..8 {
        assert_eq!(
            back[10].reference.state[i].to_bits(),
            recs[10].reference.state[i].to_bits()
        );
        assert_eq!(
            back[12].output.estimate[i].to_bits(),
            recs[12].output.estimate[i].to_bits()
        );
    }
    assert_eq!(back[10].reference.state[3].to_bits(), (-0.0f64).to_bits());
    assert_eq!(back[10].reference.state[1], 1e-310);
    let end = recovery.end_stats.unwrap();
    assert_eq!(end["dropped"], "0");
    assert_eq!(end["records"], n.to_string());
    // The header reads back as written.
    assert_eq!(LogFile::open(&path).unwrap().header(), &sim.header);
}

#[test]
fn non_finite_values_are_null_and_read_back_as_nan() {
    let (sim, mut recs) = records();
    recs.truncate(5);
    recs[3].output.tau_virtual_nm[1] = f64::INFINITY;
    recs[3].output.estimate[4] = f64::NAN;
    let path = out_dir("log_thread").join("non_finite.mcap");
    let (thread, mut queue) =
        LogThread::start(&path, sim.header.clone(), 16, DEFAULT_FLUSH_INTERVAL).unwrap();
    for r in &recs {
        queue.push(r);
    }
    thread.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let torques = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/torques")
        .nth(3)
        .unwrap();
    let v: Value = serde_json::from_slice(&torques.data).unwrap();
    assert_eq!(v["tau_virtual_y"], Value::Null);
    let (back, _) = read_all(&path);
    assert!(back[3].output.tau_virtual_nm[1].is_nan());
    assert!(back[3].output.estimate[4].is_nan());
    assert_eq!(back[2], recs[2]);
}

#[test]
fn a_full_queue_drops_counts_and_never_blocks() {
    let mut sim = SimLoop::new(LoopChoices::default(), 3);
    let recs = sim.run(20);
    let path = out_dir("log_thread").join("drops.mcap");
    let (thread, mut queue) =
        LogThread::start(&path, sim.header.clone(), 4, DEFAULT_FLUSH_INTERVAL).unwrap();
    thread.pause(true);
    let mut slowest = Duration::ZERO;
    let mut queued = Vec::new();
    for r in &recs[..10] {
        let t = Instant::now();
        let ok = queue.push(r);
        slowest = slowest.max(t.elapsed());
        queued.push(ok);
    }
    assert_eq!(
        queued,
        [
            true, true, true, true, false, false, false, false, false, false
        ]
    );
    assert_eq!(queue.dropped(), 6);
    assert_eq!(thread.dropped(), 6);
    // A push on a full queue returns at once (no waiting for the thread).
    assert!(
        slowest < Duration::from_millis(2),
        "a push took {slowest:?}"
    );
    thread.pause(false);
    let start = Instant::now();
    while thread.written() < 4 {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the thread does not resume"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(queue.push(&recs[10]));
    let stats = thread.finish().unwrap();
    assert_eq!(stats.dropped, 6);
    assert_eq!(stats.writer.records, 5);

    // The log shows the drops: the record after them carries the count,
    // on /loop_timing, and the end metadata has the total.
    let (back, recovery) = read_all(&path);
    let ticks: Vec<u64> = back.iter().map(|r| r.tick).collect();
    assert_eq!(ticks, [0, 1, 2, 3, 10]);
    let dropped: Vec<u64> = back.iter().map(|r| r.log_dropped).collect();
    assert_eq!(dropped, [0, 0, 0, 0, 6]);
    assert_eq!(recovery.end_stats.unwrap()["dropped"], "6");
    let bytes = std::fs::read(&path).unwrap();
    let last_timing = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/loop_timing")
        .last()
        .unwrap();
    let v: Value = serde_json::from_slice(&last_timing.data).unwrap();
    assert_eq!(v["log_dropped"], 6);
    // The replay sees the gap the drops left.
    let r = replay_file(&path).unwrap();
    assert!(!r.report.identical());
    let gap = r.report.gap.unwrap();
    assert_eq!((gap.expected, gap.found), (4, 10));
    assert_eq!(r.report.ticks_compared, 4);
    assert_eq!(r.report.ticks_mismatched, 0);
}

#[test]
fn settings_out_of_range_are_refused_naming_the_file() {
    let sim = SimLoop::new(LoopChoices::default(), 1);
    let path = out_dir("log_thread").join("refused.mcap");
    for (len, every) in [
        (16, Duration::from_millis(1001)),
        (16, Duration::ZERO),
        (0, Duration::from_secs(1)),
    ] {
        let e = LogThread::start(&path, sim.header.clone(), len, every).unwrap_err();
        assert!(e.to_string().contains("refused.mcap"), "{e}");
    }
    let e = LogThread::start(
        Path::new("/nonexistent-dir/x.mcap"),
        sim.header.clone(),
        16,
        Duration::from_secs(1),
    )
    .unwrap_err();
    assert!(e.to_string().contains("/nonexistent-dir/x.mcap"), "{e}");
}

/// The child of [`sigkill_loses_at_most_the_last_second`]: the loop in real
/// time (a record every 5 ms) into a log, printing each pushed record's
/// tick and time, until killed.
#[test]
fn sigkill_child() {
    let Ok(path) = std::env::var("BBR_LOG_KILL_CHILD") else {
        return;
    };
    let mut sim = SimLoop::new(LoopChoices::default(), 11);
    let (thread, mut queue) = LogThread::start(
        Path::new(&path),
        sim.header.clone(),
        1000,
        DEFAULT_FLUSH_INTERVAL,
    )
    .unwrap();
    let start = Instant::now();
    let mut out = std::io::stdout().lock();
    for k in 0u64..(20 * 200) {
        let deadline = start + Duration::from_millis(5 * k);
        if let Some(d) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let rec = sim.step();
        queue.push(&rec);
        writeln!(out, "pushed {} {}", rec.tick, rec.t_ns).unwrap();
        out.flush().unwrap();
    }
    drop(thread);
}

#[test]
fn sigkill_loses_at_most_the_last_second() {
    let path = out_dir("log_thread").join("killed.mcap");
    let _ = std::fs::remove_file(&path);
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sigkill_child",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("BBR_LOG_KILL_CHILD", &path)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<(u64, u64)>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let line = line.unwrap();
            if let Some(rest) = line.strip_prefix("pushed ") {
                let mut it = rest.split(' ');
                let tick: u64 = it.next().unwrap().parse().unwrap();
                let t_ns: u64 = it.next().unwrap().parse().unwrap();
                if tx.send((tick, t_ns)).is_err() {
                    break;
                }
            }
        }
    });
    // Run until the child has pushed 3.55 s of records. The flushes come
    // every 0.9 s from the start: 3.55 s is just before the fourth, the
    // worst moment for a kill.
    let start = Instant::now();
    let last = loop {
        let last = rx.recv_timeout(Duration::from_secs(20)).unwrap();
        if last.1 >= 3_550_000_000 {
            break last;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the child is too slow"
        );
    };
    let pid = child.id() as libc::pid_t;
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let status = child.wait().unwrap();
    assert!(!status.success());
    reader.join().unwrap();
    // Everything the child printed before it died: its last push.
    let (last_tick, last_t_ns) = rx.try_iter().last().unwrap_or(last);

    let (back, recovery) = read_all(&path);
    eprintln!(
        "killed after tick {last_tick} ({:.3} s); recovered {} ticks in {} chunks, last at {:.3} s; stopped by {:?}",
        last_t_ns as f64 * 1e-9,
        recovery.records,
        recovery.chunks,
        recovery.last_t_ns.unwrap_or(0) as f64 * 1e-9,
        recovery.stopped_by
    );
    assert!(!recovery.complete, "a killed writer leaves no footer");
    let recovered_t = recovery.last_t_ns.unwrap();
    // README, "Logs": the flushes come every 0.9 s, so at most 0.9 s (and a
    // tick) is lost; killed at 3.55 s, the 0.85 s since the flush at 2.7 s.
    let lost_s = (last_t_ns - recovered_t) as f64 * 1e-9;
    println!("lost {lost_s:.3} s");
    assert!(
        lost_s <= 0.9 + 0.005,
        "lost more than 0.9 s: last push {last_t_ns} ns, last recovered {recovered_t} ns"
    );
    assert!(recovery.chunks >= 2);
    // The ticks are whole and contiguous from 0, and replay identically.
    for (i, r) in back.iter().enumerate() {
        assert_eq!(r.tick, i as u64);
    }
    let r = replay_file(&path).unwrap();
    assert!(r.report.identical(), "{:?}", r.report);
    assert_eq!(r.report.ticks_compared, recovery.records);
}

/// At the loop's pace (a record every 5 ms, 3 s), with `fdatasync` after
/// each flush: the chunks each hold less than a second, and the flush's
/// cost is measured (printed with --nocapture).
#[test]
fn chunks_end_within_a_second_and_flushes_are_timed() {
    let mut sim = SimLoop::new(LoopChoices::default(), 5);
    let path = out_dir("log_thread").join("paced.mcap");
    let (thread, mut queue) =
        LogThread::start_with(&path, &sim.header, 1000, DEFAULT_FLUSH_INTERVAL, true).unwrap();
    let start = Instant::now();
    let mut slowest_push = Duration::ZERO;
    for k in 0u64..600 {
        let deadline = start + Duration::from_millis(5 * k);
        if let Some(d) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let rec = sim.step();
        let t = Instant::now();
        assert!(queue.push(&rec));
        slowest_push = slowest_push.max(t.elapsed());
    }
    let stats = thread.finish().unwrap();
    let w = &stats.writer;
    eprintln!(
        "{} records in {:.2} s; {} flushes: mean {:.0} us, max {:.0} us; fdatasync mean {:.0} us, max {:.0} us; slowest push {:.1} us",
        w.records,
        start.elapsed().as_secs_f64(),
        w.flushes,
        w.flush_total_ns as f64 / w.flushes.max(1) as f64 * 1e-3,
        w.flush_max_ns as f64 * 1e-3,
        w.sync_total_ns as f64 / w.flushes.max(1) as f64 * 1e-3,
        w.sync_max_ns as f64 * 1e-3,
        slowest_push.as_secs_f64() * 1e6
    );
    assert!(w.flushes >= 3, "{w:?}");
    assert!(w.sync_max_ns > 0 && w.flush_max_ns > 0);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() >= 3);
    for c in &summary.chunk_indexes {
        let span = c.message_end_time - c.message_start_time;
        assert!(span < 1_000_000_000, "a chunk spans {span} ns");
    }
}

/// The child of [`sigint_leaves_a_complete_file`]: like [`sigkill_child`],
/// but it stops on SIGINT as the daemon does (a flag the loop polls) and
/// finishes the log.
#[test]
fn sigint_child() {
    let Ok(path) = std::env::var("BBR_LOG_INT_CHILD") else {
        return;
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, std::sync::Arc::clone(&stop)).unwrap();
    let mut sim = SimLoop::new(LoopChoices::default(), 13);
    let (thread, mut queue) = LogThread::start(
        Path::new(&path),
        sim.header.clone(),
        1000,
        DEFAULT_FLUSH_INTERVAL,
    )
    .unwrap();
    let start = Instant::now();
    let mut out = std::io::stdout().lock();
    for k in 0u64.. {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
        let deadline = start + Duration::from_millis(5 * k);
        if let Some(d) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let rec = sim.step();
        queue.push(&rec);
        writeln!(out, "pushed {} {}", rec.tick, rec.t_ns).unwrap();
        out.flush().unwrap();
        assert!(k < 20 * 200, "no SIGINT came");
    }
    let stats = thread.finish().unwrap();
    writeln!(out, "finished {} {}", stats.writer.records, stats.dropped).unwrap();
}

#[test]
fn sigint_leaves_a_complete_file() {
    let path = out_dir("log_thread").join("interrupted.mcap");
    let _ = std::fs::remove_file(&path);
    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sigint_child",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("BBR_LOG_INT_CHILD", &path)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let last_push: u64 = text
        .lines()
        .filter_map(|l| l.strip_prefix("pushed "))
        .next_back()
        .and_then(|l| l.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    let finished = text
        .lines()
        .find_map(|l| l.strip_prefix("finished "))
        .unwrap();
    assert_eq!(finished, format!("{} 0", last_push + 1));
    let (back, recovery) = read_all(&path);
    assert!(recovery.complete, "{recovery:?}");
    assert_eq!(recovery.stopped_by, None);
    assert_eq!(
        back.len() as u64,
        last_push + 1,
        "every pushed record is in the file"
    );
    // mcap's own reader takes it whole too, with its summary.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(
        stats.message_count,
        mcap::MessageStream::new(&bytes).unwrap().count() as u64
    );
}

/// A log thread dropped without `finish` (an early return, a panic
/// unwinding) still drains its queue and completes the file.
#[test]
fn dropping_the_thread_unfinished_still_completes_the_file() {
    let mut sim = SimLoop::new(LoopChoices::default(), 17);
    let recs = sim.run(300);
    let path = out_dir("log_thread").join("dropped.mcap");
    {
        let (thread, mut queue) =
            LogThread::start(&path, sim.header.clone(), 512, DEFAULT_FLUSH_INTERVAL).unwrap();
        thread.pause(true);
        for r in &recs {
            assert!(queue.push(r));
        }
        // Dropped while paused, the queue full of unwritten records.
        drop(thread);
    }
    let (back, recovery) = read_all(&path);
    assert!(recovery.complete);
    assert_eq!(back, recs);
}
