//! Issue 17, must-show 1: the robot in 3D in every log. A `bbr sim` log
//! and a `bbr run --virtual` log carry `foxglove.FrameTransforms`,
//! `foxglove.SceneUpdate` and `foxglove.Log` messages, each decoded with
//! the schema it declares (protobuf, its FileDescriptorSet naming the
//! message); the body's pose in the transforms is the logged estimate's
//! (and the true body's the logged true state's); a fault injected into
//! the virtual robot has its `foxglove.Log` entry, an error, at the tick
//! the `/mode` channel records the fault.

use bbr_plant::kinematics::Frames;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use nalgebra::UnitQuaternion;
use prost::Message as _;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

#[path = "layout_common/mod.rs"]
mod layout_common;

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn out_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A log's messages: per topic, (log time, sequence, data).
struct Read {
    schemas: BTreeMap<String, (String, String, Vec<u8>)>,
    messages: BTreeMap<String, Vec<(u64, u32, Vec<u8>)>>,
}

fn read(path: &Path) -> Read {
    let bytes = std::fs::read(path).unwrap();
    let mut schemas = BTreeMap::new();
    let mut messages: BTreeMap<String, Vec<(u64, u32, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let s = m.channel.schema.as_ref().unwrap();
        schemas.insert(
            m.channel.topic.clone(),
            (
                s.name.clone(),
                format!("{}/{}", s.encoding, m.channel.message_encoding),
                s.data.to_vec(),
            ),
        );
        messages.entry(m.channel.topic.clone()).or_default().push((
            m.log_time,
            m.sequence,
            m.data.to_vec(),
        ));
    }
    Read { schemas, messages }
}

/// The schema is Foxglove's, protobuf, and its descriptor set defines the
/// message it names.
fn check_schema(r: &Read, topic: &str, name: &str) {
    let (schema_name, encodings, data) = &r.schemas[topic];
    assert_eq!(schema_name, name);
    assert_eq!(encodings, "protobuf/protobuf");
    let set = prost_types::FileDescriptorSet::decode(&data[..]).unwrap();
    let (package, message) = name.split_once('.').unwrap();
    assert!(
        set.file
            .iter()
            .any(|f| f.package() == package && f.message_type.iter().any(|m| m.name() == message)),
        "{topic}: the descriptor set does not define {name}"
    );
}

/// The rotation of `child` in a FrameTransforms message, as a quaternion.
fn rotation(tf: &FrameTransforms, child: &str) -> UnitQuaternion<f64> {
    let t = tf
        .transforms
        .iter()
        .find(|t| t.child_frame_id == child)
        .unwrap_or_else(|| panic!("no {child}"));
    let q = t.rotation.unwrap();
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
}

fn translation(tf: &FrameTransforms, child: &str) -> [f64; 3] {
    let t = tf
        .transforms
        .iter()
        .find(|t| t.child_frame_id == child)
        .unwrap()
        .translation
        .unwrap();
    [t.x, t.y, t.z]
}

/// Every tick's body (and true body) pose in `/tf` against the logged
/// state of `/estimate` (and `/truth`).
fn check_poses(r: &Read, with_truth: bool) -> usize {
    let states = |topic: &str| -> BTreeMap<u32, Value> {
        r.messages[topic]
            .iter()
            .map(|(_, seq, d)| (*seq, serde_json::from_slice(d).unwrap()))
            .collect()
    };
    let estimate = states("/estimate");
    let truth = with_truth.then(|| states("/truth"));
    let mut checked = 0;
    for (_, seq, data) in &r.messages["/tf"] {
        let tf = FrameTransforms::decode(&data[..]).unwrap();
        let mut pairs = vec![("ball", "body", &estimate[seq])];
        if let Some(t) = &truth {
            pairs.push(("true_ball", "true_body", &t[seq]));
        }
        for (ball, body, v) in pairs {
            // After a NaN gyro the estimate is NaN (null in JSON): no pose.
            if ["x_s", "y_s", "psi_x", "psi_y", "psi_z"]
                .iter()
                .any(|k| v[*k].is_null())
            {
                continue;
            }
            let f = |k: &str| v[k].as_f64().unwrap();
            let want = Frames::new(f("psi_x"), f("psi_y"), f("psi_z")).world_from_body;
            let got = rotation(&tf, body).to_rotation_matrix().into_inner();
            assert!((got - want).amax() < 1e-12, "tick {seq} {body}");
            let p = translation(&tf, ball);
            assert_eq!([p[0], p[1]], [f("x_s"), f("y_s")], "tick {seq} {ball}");
        }
        // The wheels ride on the body.
        for w in ["wheel_1", "wheel_2", "wheel_3"] {
            let t = tf
                .transforms
                .iter()
                .find(|t| t.child_frame_id == w)
                .unwrap();
            assert_eq!(t.parent_frame_id, "body");
        }
        checked += 1;
    }
    checked
}

fn check_scene(r: &Read, with_truth: bool) {
    let scenes: Vec<SceneUpdate> = r.messages["/scene"]
        .iter()
        .map(|(_, _, d)| SceneUpdate::decode(&d[..]).unwrap())
        .collect();
    let robot = &scenes[0];
    let ids: Vec<&str> = robot.entities.iter().map(|e| e.id.as_str()).collect();
    let want: &[&str] = if with_truth {
        &["ball", "body", "true_ball", "true_body"]
    } else {
        &["ball", "body"]
    };
    assert_eq!(ids, want);
    let body = &robot.entities[1];
    assert_eq!(body.frame_id, "body");
    assert!(body.frame_locked);
    assert_eq!(body.cubes.len(), 2, "the two cuboids of Sec. 2.7.2");
    assert_eq!(body.cylinders.len(), 3, "the wheels");
    let ball = &robot.entities[0].spheres[0];
    assert!(
        (ball.size.unwrap().x - 0.23).abs() < 1e-12,
        "the 0.115 m ball"
    );
    assert!(
        scenes[1..].iter().all(|s| s.entities[0].id == "reference"),
        "then the reference's path"
    );
}

#[test]
fn a_sim_log_carries_the_robot_in_3d() {
    let path = out_dir("foxglove_view").join("sim.mcap");
    let out = Command::new(BBR)
        .args([
            "sim",
            "--scenario",
            "move",
            "--duration",
            "3",
            "--noise",
            "thesis",
            "--log",
        ])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = read(&path);
    check_schema(&r, "/tf", "foxglove.FrameTransforms");
    check_schema(&r, "/scene", "foxglove.SceneUpdate");
    check_schema(&r, "/log", "foxglove.Log");
    assert_eq!(check_poses(&r, true), 600, "one /tf a tick");
    check_scene(&r, true);
    let logs: Vec<Log> = r.messages["/log"]
        .iter()
        .map(|(_, _, d)| Log::decode(&d[..]).unwrap())
        .collect();
    let texts: Vec<&str> = logs.iter().map(|l| l.message.as_str()).collect();
    // The simulated robot is let go (the release command) balancing.
    assert_eq!(
        texts,
        [
            "command release: accepted",
            "controller lqr",
            "mode balancing"
        ]
    );
    // The shipped layout reads only topics the log has: the 3D view, the
    // tilt, torque, path and timing plots and the log entries.
    let layout = layout_common::layout();
    assert_eq!(layout_common::panels(&layout).len(), 6);
    for t in layout_common::topics(&layout) {
        assert!(
            r.messages.contains_key(&t),
            "the layout reads {t}, not in the log"
        );
    }
}

#[test]
fn a_virtual_run_s_log_has_the_fault_at_its_tick() {
    let path = out_dir("foxglove_view").join("run.mcap");
    let instance = format!("fxv{}", std::process::id());
    let mut child = Command::new(BBR)
        .args([
            "run",
            "--virtual",
            "--duration",
            "3",
            "--ipc-instance",
            &instance,
            "--inject-stdin",
            "--log",
        ])
        .arg(&path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    child
        .stdin
        .as_mut()
        .unwrap()
        .write_all(b"nan_gyro\n")
        .unwrap();
    // A command, once the fault has come: its entry at the tick it acted.
    std::thread::sleep(std::time::Duration::from_millis(400));
    let reset = Command::new(BBR)
        .args(["cmd", "--instance", &instance, "reset"])
        .output()
        .unwrap();
    assert!(
        reset.status.success(),
        "{}",
        String::from_utf8_lossy(&reset.stdout)
    );
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = read(&path);
    check_schema(&r, "/tf", "foxglove.FrameTransforms");
    check_schema(&r, "/log", "foxglove.Log");
    assert!(check_poses(&r, true) >= 590);
    check_scene(&r, true);
    // The tick the fault came, from /mode.
    let fault = r.messages["/mode"]
        .iter()
        .find_map(|(t, seq, d)| {
            let v: Value = serde_json::from_slice(d).unwrap();
            (v["mode"] == "fault").then_some((
                *t,
                *seq,
                v["fault_text"].as_str().unwrap().to_string(),
            ))
        })
        .expect("the injected fault");
    let logs: Vec<(u64, u32, Log)> = r.messages["/log"]
        .iter()
        .map(|(t, seq, d)| (*t, *seq, Log::decode(&d[..]).unwrap()))
        .collect();
    let entry = logs
        .iter()
        .find(|(_, _, l)| l.message.starts_with("mode fault"))
        .expect("a log entry for the fault");
    println!("fault at tick {}: {:?}", fault.1, entry.2.message);
    assert_eq!(
        (entry.0, entry.1),
        (fault.0, fault.1),
        "at the fault's tick"
    );
    assert_eq!(entry.2.level, foxglove::messages::log::Level::Error as i32);
    assert!(
        entry.2.message.contains(&fault.2),
        "{} / {}",
        entry.2.message,
        fault.2
    );
    let ts = entry.2.timestamp.unwrap();
    let tf_time = r.messages["/tf"]
        .iter()
        .find(|(_, seq, _)| *seq == fault.1)
        .map(|(_, _, d)| {
            FrameTransforms::decode(&d[..]).unwrap().transforms[0]
                .timestamp
                .unwrap()
        })
        .unwrap();
    assert_eq!(ts, tf_time, "the entry's timestamp is its tick's");
    // The reset: noted on /mode and in the log at the same tick.
    let reset_tick = r.messages["/mode"]
        .iter()
        .find_map(|(_, seq, d)| {
            let v: Value = serde_json::from_slice(d).unwrap();
            (v["command"] == "reset").then_some((*seq, v["command_accepted"].clone()))
        })
        .expect("the reset on /mode");
    assert_eq!(reset_tick.1, Value::Bool(true));
    let entry = logs
        .iter()
        .find(|(_, _, l)| l.message == "command reset: accepted")
        .expect("a log entry for the reset");
    assert_eq!(entry.1, reset_tick.0);
    assert!(
        logs.iter()
            .any(|(_, seq, l)| l.message == "mode idle" && *seq == reset_tick.0),
        "the reset's mode change at its tick"
    );
}
