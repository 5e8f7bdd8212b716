//! The MCAP log of `bbr sim`: 2 s of synthetic ticks written and read back
//! with the mcap crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use bbr_daemon::sim::mcap_log::{LogError, McapLogger, TOPICS};
use bbr_daemon::sim::record::TickRecord;
use serde_json::Value;

/// The loop's period \[ns\] (200 Hz).
const TICK_NS: u64 = 5_000_000;

/// `n` ticks of a made-up run: every field different and varying.
fn records(n: u64) -> Vec<TickRecord> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.005;
            let s = (3.0 * t).sin();
            let c = (2.0 * t).cos();
            let mut truth = [0.0; 10];
            let mut estimate = [0.0; 10];
            let mut reference = [0.0; 10];
            for i in 0..10 {
                let f = i as f64 + 1.0;
                truth[i] = 0.01 * f * s;
                estimate[i] = 0.01 * f * s + 1e-4 * f * c;
                reference[i] = 0.02 * f * c;
            }
            TickRecord {
                t_ns: 1_000_000_000 + k * TICK_NS,
                tick: k,
                truth,
                estimate,
                reference,
                reference_accel_m_s2: [0.1 * s, -0.1 * c],
                tau_virtual_nm: [s, c, 0.1 * s * c],
                tau_command_nm: [1.5 * s, -1.5 * c, 0.5 * s],
                tau_applied_nm: [1.4 * s, -1.4 * c, 0.45 * s],
                saturated: k % 7 == 0,
                gyro_rad_s: [0.3 * c, 0.2 * s, 0.01],
                accel_m_s2: [0.5 * s, 0.4 * c, 9.81],
                encoder_counts: [k as i64 * 3, -(k as i64) * 2, k as i64 - 200],
                // Not ψx, ψy's: the log must take the simulator's value.
                tilt_rad: 0.3 + 0.1 * s,
            }
        })
        .collect()
}

fn out_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mcap_log");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(path: &std::path::Path, recs: &[TickRecord]) -> BTreeMap<String, u64> {
    let mut log = McapLogger::create(path).unwrap();
    for r in recs {
        log.log(r).unwrap();
    }
    log.finish().unwrap().messages
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

#[test]
fn two_seconds_of_ticks_read_back() {
    let recs = records(400);
    let path = out_dir().join("two_seconds.mcap");
    let stats = write(&path, &recs);
    for topic in TOPICS {
        assert_eq!(stats[topic], 400, "{topic}");
    }
    assert_eq!(stats.len(), 5);
    let bytes = std::fs::read(&path).unwrap();

    // The summary: the channels, their schemas, chunked and compressed.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: BTreeSet<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    let expected: BTreeSet<&str> = TOPICS.into_iter().collect();
    assert_eq!(topics, expected);
    let mut schemas = BTreeMap::new();
    for channel in summary.channels.values() {
        assert_eq!(channel.message_encoding, "json", "{}", channel.topic);
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema", "{}", channel.topic);
        let parsed: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(parsed["type"], "object");
        schemas.insert(channel.topic.clone(), parsed);
    }
    assert_eq!(
        summary
            .channels
            .values()
            .filter(|c| c.schema.as_ref().unwrap().name == "bbr.State")
            .count(),
        2,
        "/truth and /estimate share bbr.State"
    );
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 2000);
    assert_eq!(stats.message_start_time, recs[0].t_ns);
    assert_eq!(stats.message_end_time, recs[399].t_ns);
    assert!(!summary.chunk_indexes.is_empty());
    for chunk in &summary.chunk_indexes {
        assert_eq!(chunk.compression, "zstd");
        assert!(chunk.compressed_size < chunk.uncompressed_size);
    }

    // The messages, in file order.
    let mut by_topic: BTreeMap<String, Vec<(u64, u64, Value)>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let payload: Value = serde_json::from_slice(&message.data).unwrap();
        by_topic
            .entry(message.channel.topic.clone())
            .or_default()
            .push((message.log_time, message.publish_time, payload));
    }
    assert_eq!(by_topic.len(), 5);
    for (topic, messages) in &by_topic {
        // 200 per simulated second, at the records' times.
        assert_eq!(messages.len(), 400, "{topic}");
        for (i, (log_time, publish_time, payload)) in messages.iter().enumerate() {
            assert_eq!(*log_time, recs[i].t_ns, "{topic} #{i}");
            assert_eq!(*publish_time, recs[i].t_ns, "{topic} #{i}");
            assert_eq!(payload["timestamp"]["sec"], recs[i].t_ns / 1_000_000_000);
            assert_eq!(payload["timestamp"]["nsec"], recs[i].t_ns % 1_000_000_000);
        }
        assert!(messages.windows(2).all(|w| w[0].0 < w[1].0), "{topic}");
        let per_second = messages
            .iter()
            .filter(|m| m.0 < recs[0].t_ns + 1_000_000_000)
            .count();
        assert_eq!(per_second, 200, "{topic}");

        // Every field of the message is a property of the schema, with a
        // description, and every property is in the message.
        let schema = &schemas[topic];
        let props = schema["properties"].as_object().unwrap();
        let keys: BTreeSet<&String> = messages[0].2.as_object().unwrap().keys().collect();
        let names: BTreeSet<&String> = props.keys().collect();
        assert_eq!(keys, names, "{topic}");
        for (name, prop) in props {
            assert!(prop["description"].is_string(), "{topic}.{name}");
        }
    }

    // A sample record's values under their names.
    let k = 123;
    let r = &recs[k];
    let state_names = [
        "x_s", "y_s", "psi_x", "psi_y", "psi_z", "dx_s", "dy_s", "dpsi_x", "dpsi_y", "dpsi_z",
    ];
    let num = |topic: &str, field: &str| -> f64 {
        by_topic[topic][k].2[field]
            .as_f64()
            .unwrap_or_else(|| panic!("{topic}.{field} is not a number"))
    };
    for (i, name) in state_names.iter().enumerate() {
        assert!(close(num("/truth", name), r.truth[i]), "/truth.{name}");
        assert!(
            close(num("/estimate", name), r.estimate[i]),
            "/estimate.{name}"
        );
        assert!(
            close(num("/reference", name), r.reference[i]),
            "/reference.{name}"
        );
    }
    assert!(close(num("/truth", "tilt_rad"), r.tilt_rad));
    let est_tilt = (r.estimate[2].cos() * r.estimate[3].cos()).acos();
    assert!(close(num("/estimate", "tilt_rad"), est_tilt));
    assert!(close(num("/reference", "ddx_s"), r.reference_accel_m_s2[0]));
    assert!(close(num("/reference", "ddy_s"), r.reference_accel_m_s2[1]));
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        assert!(close(
            num("/torques", &format!("tau_virtual_{axis}")),
            r.tau_virtual_nm[i]
        ));
        assert!(close(
            num("/sensors", &format!("gyro_{axis}")),
            r.gyro_rad_s[i]
        ));
        assert!(close(
            num("/sensors", &format!("accel_{axis}")),
            r.accel_m_s2[i]
        ));
    }
    for w in 1..=3 {
        assert!(close(
            num("/torques", &format!("tau_command_{w}")),
            r.tau_command_nm[w - 1]
        ));
        assert!(close(
            num("/torques", &format!("tau_applied_{w}")),
            r.tau_applied_nm[w - 1]
        ));
        assert_eq!(
            by_topic["/sensors"][k].2[format!("encoder_{w}")].as_i64(),
            Some(r.encoder_counts[w - 1])
        );
    }
    for (i, m) in by_topic["/torques"].iter().enumerate() {
        assert_eq!(m.2["saturated"], Value::Bool(recs[i].saturated));
    }
}

#[test]
fn identical_records_give_identical_files() {
    let recs = records(400);
    let dir = out_dir();
    let (a, b) = (dir.join("same_a.mcap"), dir.join("same_b.mcap"));
    write(&a, &recs);
    write(&b, &recs);
    let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(a.len() > 1000);
    assert!(a == b, "two logs of the same records differ");

    // And a different record changes the file.
    let mut other = recs.clone();
    other[200].truth[0] += 1e-6;
    let c = dir.join("same_c.mcap");
    write(&c, &other);
    assert!(std::fs::read(c).unwrap() != a);
}

#[test]
fn the_logger_runs_on_another_thread() {
    let recs = records(50);
    let path = out_dir().join("thread.mcap");
    let (tx, rx) = std::sync::mpsc::sync_channel::<TickRecord>(16);
    let log = McapLogger::create(&path).unwrap();
    let worker = std::thread::spawn(move || -> Result<u64, LogError> {
        let mut log = log;
        for r in rx {
            log.log(&r)?;
        }
        Ok(log.finish()?.total())
    });
    for r in recs {
        tx.send(r).unwrap();
    }
    drop(tx);
    assert_eq!(worker.join().unwrap().unwrap(), 250);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 250);
}

#[test]
fn an_empty_log_is_a_valid_file() {
    let path = out_dir().join("empty.mcap");
    let stats = write(&path, &[]);
    assert!(stats.values().all(|&n| n == 0));
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), 5);
}

#[test]
fn errors_name_the_file() {
    let path = out_dir().join("no such dir").join("run.mcap");
    let err = McapLogger::create(&path).unwrap_err();
    assert!(matches!(err, LogError::Create { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.contains("no such dir"), "{text}");
    assert!(text.contains("run.mcap"), "{text}");
}
