//! The log's channels: one JSON message per channel per tick (`/truth` only
//! when the frame carries the true state), with JSON schemas for Foxglove,
//! and the decoding of a tick's messages back into its [`LoopRecord`].
//!
//! Every message has the Foxglove `timestamp` `{sec, nsec}` (the tick's
//! time on the loop's clock) and `tick` (the loop's tick number). A
//! non-finite number is written as `null` and read back as NaN.
//!
//! | topic | schema | fields |
//! | --- | --- | --- |
//! | `/sensors` | `bbr.Sensors` | `t_ns`, `gyro_count` (new samples; 0: none), `gyro` (the tick's samples, `{x, y, z}` \[rad/s\]; with `gyro_count` 0 the last one again), `accel_x..z` \[m/s²\], `wheel_angle_1..3` \[rad\], `encoder_1..3` \[counts\] |
//! | `/truth` | `bbr.Truth` | the true state `x_s .. dpsi_z`, `tilt_rad`, `applied_1..3` (the simulated motors' torques) \[N m\] and `slipping_1..3` (whether the simulated wheel slips on the ball) |
//! | `/reference` | `bbr.Reference` | the reference state and `ddx_s`, `ddy_s` \[m/s²\] |
//! | `/estimate` | `bbr.State` | the estimate (measurement offsets included) and `tilt_rad` |
//! | `/torques` | `bbr.Torques` | `tau_virtual_x..z`, `excitation_x..z` (the test signal added to them; absent in logs from before it, read as zero), `wheel_1..3` (allocated), `command_1..3` (after safety) \[N m\], `ramp`, `saturated`, `non_finite` |
//! | `/mode` | `bbr.Mode` | `mode`, `controller`, `fault_kind`, `fault_text`, `fault` (the reason's fields, or null), `command`, `command_accepted` (the last command taken since the tick before, or null), `slip` (the slip detector's finding this tick: `wheel` 1-3 or null, `cause` `spin_up` or `slide`, `accel_rad_s2`, `spin_rad_s`; or null) |
//! | `/loop_timing` | `bbr.LoopTiming` | `deadline_ns`, `wake_latency_ns`, `compute_ns`, `overran`, `missed_ticks`, `overruns`, `log_dropped` |
//! | `/link` | `bbr.Link` | `silent_sensor`, `stale_sensor`, `motor_fault_bits`, `currents_commanded_a`, `currents_measured_a` |

use crate::json_schema::{STATE_FIELDS, Timestamp, number, state_properties, tilt_rad};
use bbr_core::control::{Reference, StateVector};
use bbr_core::estimate::{SlipCause, WheelSlip};
use bbr_robot::control_loop::{ControllerKind, TickOutput};
use bbr_robot::frame::{MAX_GYRO_SAMPLES, SensorFrame, SimTruth};
use bbr_robot::loop_record::{CommandKind, CommandNote, LinkStatus, LoopRecord, TickTiming};
use bbr_robot::safety::{FaultReason, Mode};
use nalgebra::Vector3;
use serde::Serialize;
use serde_json::{Map, Value, json};

/// The topic of the sensor readings (everything the estimator reads).
pub const TOPIC_SENSORS: &str = "/sensors";
/// The topic of the true state (simulated robots only).
pub const TOPIC_TRUTH: &str = "/truth";
/// The topic of the reference.
pub const TOPIC_REFERENCE: &str = "/reference";
/// The topic of the estimate.
pub const TOPIC_ESTIMATE: &str = "/estimate";
/// The topic of the torques.
pub const TOPIC_TORQUES: &str = "/torques";
/// The topic of the safety mode, the fault and the controller.
pub const TOPIC_MODE: &str = "/mode";
/// The topic of the loop's timing and the log's drops.
pub const TOPIC_LOOP_TIMING: &str = "/loop_timing";
/// The topic of the links' health.
pub const TOPIC_LINK: &str = "/link";
/// Every topic, in the order the channels are added and a tick's messages
/// written.
pub const TOPICS: [&str; 8] = [
    TOPIC_SENSORS,
    TOPIC_TRUTH,
    TOPIC_REFERENCE,
    TOPIC_ESTIMATE,
    TOPIC_TORQUES,
    TOPIC_MODE,
    TOPIC_LOOP_TIMING,
    TOPIC_LINK,
];

const TIME_DESCRIPTION: &str = "Time of the tick on the loop's clock (since the loop started)";

/// A gyro sample.
#[derive(Serialize)]
pub(crate) struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct SensorsMsg<'a> {
    timestamp: Timestamp,
    tick: u64,
    t_ns: u64,
    gyro_count: usize,
    gyro: &'a [Xyz],
    accel_x: f64,
    accel_y: f64,
    accel_z: f64,
    wheel_angle_1: f64,
    wheel_angle_2: f64,
    wheel_angle_3: f64,
    encoder_1: i64,
    encoder_2: i64,
    encoder_3: i64,
}

#[derive(Serialize)]
struct StateMsg {
    timestamp: Timestamp,
    tick: u64,
    x_s: f64,
    y_s: f64,
    psi_x: f64,
    psi_y: f64,
    psi_z: f64,
    dx_s: f64,
    dy_s: f64,
    dpsi_x: f64,
    dpsi_y: f64,
    dpsi_z: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    tilt_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ddx_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ddy_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    measurement_offset: Option<[f64; 10]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    applied_1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    applied_2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    applied_3: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    slipping_1: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    slipping_2: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    slipping_3: Option<bool>,
}

impl StateMsg {
    fn new(timestamp: Timestamp, tick: u64, x: &StateVector) -> Self {
        Self {
            timestamp,
            tick,
            x_s: x[0],
            y_s: x[1],
            psi_x: x[2],
            psi_y: x[3],
            psi_z: x[4],
            dx_s: x[5],
            dy_s: x[6],
            dpsi_x: x[7],
            dpsi_y: x[8],
            dpsi_z: x[9],
            tilt_rad: None,
            ddx_s: None,
            ddy_s: None,
            measurement_offset: None,
            applied_1: None,
            applied_2: None,
            applied_3: None,
            slipping_1: None,
            slipping_2: None,
            slipping_3: None,
        }
    }

    fn with_tilt(mut self, x: &StateVector) -> Self {
        self.tilt_rad = Some(tilt_rad(x[2], x[3]));
        self
    }
}

/// A `bbr.State` message (`/estimate`, `/reference`, `/truth`'s schema) of
/// `state` at `t_ns`, tick `tick`, as JSON: what the live view
/// (`bbr foxglove`) sends on the log's topics, so that one layout plots a
/// log and a running daemon alike. `with_tilt` adds `tilt_rad` (as the
/// log's `/estimate` has it).
pub fn state_json(t_ns: u64, tick: u64, state: &StateVector, with_tilt: bool) -> Vec<u8> {
    let m = StateMsg::new(Timestamp::from_ns(t_ns), tick, state);
    let m = if with_tilt { m.with_tilt(state) } else { m };
    // A struct of numbers: serializing it cannot fail.
    serde_json::to_vec(&m).unwrap_or_default()
}

/// The JSON schema of `topic` (one of [`TOPICS`]): its name and its text.
pub fn schema_of(topic: &str) -> Option<(&'static str, Vec<u8>)> {
    let i = TOPICS.iter().position(|t| *t == topic)?;
    let (name, schema) = schemas().into_iter().nth(i)?;
    Some((name, serde_json::to_vec(&schema).ok()?))
}

#[derive(Serialize)]
struct TorquesMsg {
    timestamp: Timestamp,
    tick: u64,
    tau_virtual_x: f64,
    tau_virtual_y: f64,
    tau_virtual_z: f64,
    excitation_x: f64,
    excitation_y: f64,
    excitation_z: f64,
    wheel_1: f64,
    wheel_2: f64,
    wheel_3: f64,
    command_1: f64,
    command_2: f64,
    command_3: f64,
    ramp: f64,
    saturated: bool,
    non_finite: bool,
}

#[derive(Serialize)]
struct ModeMsg {
    timestamp: Timestamp,
    tick: u64,
    mode: Mode,
    controller: ControllerKind,
    fault_kind: &'static str,
    fault_text: String,
    fault: Option<FaultReason>,
    command: Option<&'static str>,
    command_accepted: Option<bool>,
    slip: Option<SlipMsg>,
}

/// The slip detector's finding (`/mode`'s `slip`).
#[derive(Serialize)]
struct SlipMsg {
    /// 1-3, or none (a slide names no wheel).
    wheel: Option<usize>,
    cause: &'static str,
    accel_rad_s2: f64,
    spin_rad_s: f64,
}

impl SlipMsg {
    fn of(s: &WheelSlip) -> Self {
        Self {
            wheel: s.wheel.map(|w| w + 1),
            cause: s.cause.name(),
            accel_rad_s2: s.accel_rad_s2,
            spin_rad_s: s.spin_rad_s,
        }
    }
}

#[derive(Serialize)]
struct TimingMsg {
    timestamp: Timestamp,
    tick: u64,
    deadline_ns: u64,
    wake_latency_ns: u64,
    compute_ns: u64,
    overran: bool,
    missed_ticks: u64,
    overruns: u64,
    log_dropped: u64,
}

#[derive(Serialize)]
struct LinkMsg {
    timestamp: Timestamp,
    tick: u64,
    silent_sensor: Option<&'static str>,
    stale_sensor: Option<&'static str>,
    motor_fault_bits: u32,
    currents_commanded_a: Option<[f64; 3]>,
    currents_measured_a: Option<[f64; 3]>,
}

/// The `fault_kind` of a fault (`none` without one).
fn fault_kind(f: Option<&FaultReason>) -> &'static str {
    match f {
        None => "none",
        Some(FaultReason::TiltLimit { .. }) => "tilt_limit",
        Some(FaultReason::SensorSilent { .. }) => "sensor_silent",
        Some(FaultReason::StaleData { .. }) => "stale_data",
        Some(FaultReason::MotorFault { .. }) => "motor_fault",
        Some(FaultReason::CurrentMismatch { .. }) => "current_mismatch",
        Some(FaultReason::NonFinite) => "non_finite",
        Some(FaultReason::NonFiniteCurrent { .. }) => "non_finite_current",
        Some(FaultReason::OverrunStreak { .. }) => "overrun_streak",
        Some(FaultReason::WheelSlip { .. }) => "wheel_slip",
    }
}

/// Encodes a record's messages: calls `emit(topic index in [`TOPICS`],
/// JSON bytes)` for each, in [`TOPICS`] order. `buf` and `gyro` are reused
/// between calls.
pub(crate) fn encode(
    rec: &LoopRecord,
    buf: &mut Vec<u8>,
    gyro: &mut Vec<Xyz>,
    mut emit: impl FnMut(usize, &[u8]) -> Result<(), super::LogError>,
    encode_err: impl Fn(serde_json::Error) -> super::LogError,
) -> Result<(), super::LogError> {
    let ts = Timestamp::from_ns(rec.t_ns);
    let tick = rec.tick;
    let f = &rec.frame;
    let mut put = |index: usize, msg: &dyn erased::Msg| -> Result<(), super::LogError> {
        buf.clear();
        msg.write(buf).map_err(&encode_err)?;
        emit(index, buf)
    };
    gyro.clear();
    gyro.extend(f.gyro_samples().iter().map(|g| Xyz {
        x: g[0],
        y: g[1],
        z: g[2],
    }));
    put(
        0,
        &SensorsMsg {
            timestamp: ts,
            tick,
            t_ns: f.t_ns,
            gyro_count: f.gyro_count,
            gyro,
            accel_x: f.accel_m_s2[0],
            accel_y: f.accel_m_s2[1],
            accel_z: f.accel_m_s2[2],
            wheel_angle_1: f.wheel_angle_rad[0],
            wheel_angle_2: f.wheel_angle_rad[1],
            wheel_angle_3: f.wheel_angle_rad[2],
            encoder_1: f.encoder_counts[0],
            encoder_2: f.encoder_counts[1],
            encoder_3: f.encoder_counts[2],
        },
    )?;
    if let Some(truth) = &f.truth {
        let mut m = StateMsg::new(ts, tick, &truth.state).with_tilt(&truth.state);
        m.applied_1 = Some(truth.applied_torque_nm[0]);
        m.applied_2 = Some(truth.applied_torque_nm[1]);
        m.applied_3 = Some(truth.applied_torque_nm[2]);
        m.slipping_1 = Some(truth.wheel_slipping[0]);
        m.slipping_2 = Some(truth.wheel_slipping[1]);
        m.slipping_3 = Some(truth.wheel_slipping[2]);
        put(1, &m)?;
    }
    let r = &rec.reference;
    let mut reference = StateMsg::new(ts, tick, &r.state);
    reference.ddx_s = Some(r.accel_m_s2[0]);
    reference.ddy_s = Some(r.accel_m_s2[1]);
    if rec.measurement_offset.iter().any(|v| *v != 0.0) {
        let mut o = [0.0; 10];
        o.copy_from_slice(rec.measurement_offset.as_slice());
        reference.measurement_offset = Some(o);
    }
    put(2, &reference)?;
    let o = &rec.output;
    put(
        3,
        &StateMsg::new(ts, tick, &o.estimate).with_tilt(&o.estimate),
    )?;
    put(
        4,
        &TorquesMsg {
            timestamp: ts,
            tick,
            tau_virtual_x: o.tau_virtual_nm[0],
            tau_virtual_y: o.tau_virtual_nm[1],
            tau_virtual_z: o.tau_virtual_nm[2],
            excitation_x: o.excitation_nm[0],
            excitation_y: o.excitation_nm[1],
            excitation_z: o.excitation_nm[2],
            wheel_1: o.wheel_nm[0],
            wheel_2: o.wheel_nm[1],
            wheel_3: o.wheel_nm[2],
            command_1: rec.command_nm[0],
            command_2: rec.command_nm[1],
            command_3: rec.command_nm[2],
            ramp: rec.ramp,
            saturated: o.saturated,
            non_finite: o.non_finite,
        },
    )?;
    put(
        5,
        &ModeMsg {
            timestamp: ts,
            tick,
            mode: rec.mode,
            controller: rec.controller,
            fault_kind: fault_kind(rec.fault.as_ref()),
            fault_text: rec.fault.map(|f| f.to_string()).unwrap_or_default(),
            fault: rec.fault,
            command: rec.command.map(|c| c.kind.name()),
            command_accepted: rec.command.map(|c| c.accepted),
            slip: rec.slip.as_ref().map(SlipMsg::of),
        },
    )?;
    let t = &rec.timing;
    put(
        6,
        &TimingMsg {
            timestamp: ts,
            tick,
            deadline_ns: t.deadline_ns,
            wake_latency_ns: t.wake_latency_ns,
            compute_ns: t.compute_ns,
            overran: t.overran,
            missed_ticks: t.missed_ticks,
            overruns: t.overruns,
            log_dropped: rec.log_dropped,
        },
    )?;
    let l = &rec.link;
    put(
        7,
        &LinkMsg {
            timestamp: ts,
            tick,
            silent_sensor: l.silent_sensor,
            stale_sensor: l.stale_sensor,
            motor_fault_bits: l.motor_fault_bits,
            currents_commanded_a: l.currents_a.map(|(c, _)| c.into()),
            currents_measured_a: l.currents_a.map(|(_, m)| m.into()),
        },
    )
}

/// Object-safe serialization of the message structs.
mod erased {
    pub(crate) trait Msg {
        fn write(&self, buf: &mut Vec<u8>) -> Result<(), serde_json::Error>;
    }

    impl<T: serde::Serialize> Msg for T {
        fn write(&self, buf: &mut Vec<u8>) -> Result<(), serde_json::Error> {
            serde_json::to_writer(buf, self)
        }
    }
}

// ---------------------------------------------------------------- schemas

fn integer(description: &str) -> Value {
    json!({"type": "integer", "description": description})
}

fn boolean(description: &str) -> Value {
    json!({"type": "boolean", "description": description})
}

fn string(description: &str) -> Value {
    json!({"type": "string", "description": description})
}

fn schema(title: &str, description: &str, mut props: Vec<(&str, Value)>) -> Value {
    props.insert(
        0,
        ("tick", integer("The loop's tick number, from 0 [ticks]")),
    );
    crate::json_schema::timed_object_schema(title, description, TIME_DESCRIPTION, &props)
}

/// The schema (name, JSON schema) of each topic, in [`TOPICS`] order.
pub(crate) fn schemas() -> [(&'static str, Value); 8] {
    let mut sensors = vec![
        (
            "t_ns",
            integer("When the readings were taken, on the loop's clock [ns]"),
        ),
        (
            "gyro_count",
            integer(
                "New gyro samples the tick carried; 0: none, the gyro array then holds the last one again [samples]",
            ),
        ),
        (
            "gyro",
            json!({
                "type": "array",
                "description": "The tick's raw gyro samples, oldest first, body frame [rad/s]",
                "items": {
                    "type": "object",
                    "properties": {
                        "x": number("Rate about the body x axis [rad/s]"),
                        "y": number("Rate about the body y axis [rad/s]"),
                        "z": number("Rate about the body z axis [rad/s]"),
                    },
                    "required": ["x", "y", "z"]
                }
            }),
        ),
    ];
    for (name, axis) in [("accel_x", "x"), ("accel_y", "y"), ("accel_z", "z")] {
        sensors.push((
            name,
            number(&format!(
                "Accelerometer specific force along the body {axis} axis [m/s^2]"
            )),
        ));
    }
    for (name, w) in [
        ("wheel_angle_1", 1),
        ("wheel_angle_2", 2),
        ("wheel_angle_3", 3),
    ] {
        sensors.push((
            name,
            number(&format!(
                "Wheel {w} angle relative to the body, from its encoder [rad]"
            )),
        ));
    }
    for (name, w) in [("encoder_1", 1), ("encoder_2", 2), ("encoder_3", 3)] {
        sensors.push((name, integer(&format!("Encoder {w} raw count [counts]"))));
    }
    let mut state = state_properties();
    state.push((
        "tilt_rad",
        number("Tilt of the body axis from the vertical, acos(cos psi_x cos psi_y) [rad]"),
    ));
    let mut truth = state.clone();
    for w in 1..=3 {
        truth.push((
            ["applied_1", "applied_2", "applied_3"][w - 1],
            number(&format!(
                "Wheel {w} torque the simulated motor applied over the last tick [N m]"
            )),
        ));
    }
    for w in 1..=3 {
        truth.push((
            ["slipping_1", "slipping_2", "slipping_3"][w - 1],
            boolean(&format!(
                "Whether simulated wheel {w} slips on the ball ([plant.contact])"
            )),
        ));
    }
    let mut reference = state_properties();
    reference.push((
        "ddx_s",
        number("Reference ball acceleration along x [m/s^2]"),
    ));
    reference.push((
        "ddy_s",
        number("Reference ball acceleration along y [m/s^2]"),
    ));
    let mut reference_schema = schema(
        "bbr.Reference",
        "Reference state and ball acceleration (world frame), SI units and radians",
        reference,
    );
    // Optional: only a scenario's measurement disturbance sets it.
    reference_schema["properties"]["measurement_offset"] = json!({
        "type": "array",
        "description": "Offset added to the estimate before the controller (a scenario's disturbance on the measurement), state order [SI, rad]",
        "items": {"type": "number"},
        "minItems": 10,
        "maxItems": 10
    });
    let mut torques = Vec::new();
    for (name, axis) in [
        ("tau_virtual_x", "x"),
        ("tau_virtual_y", "y"),
        ("tau_virtual_z", "z"),
    ] {
        torques.push((
            name,
            number(&format!(
                "Controller's virtual torque about {axis}, before the filter and the allocation [N m]"
            )),
        ));
    }
    for (name, axis) in [
        ("excitation_x", "x"),
        ("excitation_y", "y"),
        ("excitation_z", "z"),
    ] {
        torques.push((
            name,
            number(&format!(
                "Test signal added to the virtual torque about {axis} after the filter (bbr identify's excitation; 0 when none runs) [N m]"
            )),
        ));
    }
    for (name, w) in [("wheel_1", 1), ("wheel_2", 2), ("wheel_3", 3)] {
        torques.push((
            name,
            number(&format!(
                "Wheel {w} torque from the allocation, before the safety state machine [N m]"
            )),
        ));
    }
    for (name, w) in [("command_1", 1), ("command_2", 2), ("command_3", 3)] {
        torques.push((
            name,
            number(&format!(
                "Wheel {w} torque sent to the motor, after the safety state machine [N m]"
            )),
        ));
    }
    torques.push((
        "ramp",
        number("Safety ramp factor applied, 0 to 1 [dimensionless]"),
    ));
    torques.push((
        "saturated",
        boolean("Whether the allocation limited a wheel torque"),
    ));
    torques.push((
        "non_finite",
        boolean("Whether the estimate or the torque was not finite (torque then zero)"),
    ));
    let mode = vec![
        (
            "mode",
            string("Safety mode after the tick: idle, armed, balancing, stopped, fault"),
        ),
        ("controller", string("Controller in use: lqr, siso, none")),
        (
            "fault_kind",
            string(
                "The fault's kind (none, tilt_limit, sensor_silent, stale_data, motor_fault, current_mismatch, non_finite, overrun_streak, non_finite_current, wheel_slip)",
            ),
        ),
        (
            "fault_text",
            string("The fault's description (empty without one)"),
        ),
        (
            "fault",
            json!({
                "type": ["object", "null"],
                "description": "The fault's reason with its fields (kind, and e.g. tilt_rad, limit_rad), or null"
            }),
        ),
        (
            "command",
            json!({
                "type": ["string", "null"],
                "description": "The last command taken since the tick before (arm, disarm, reset, release, goto, trajectory, controller), or null"
            }),
        ),
        (
            "command_accepted",
            json!({
                "type": ["boolean", "null"],
                "description": "Whether that command was accepted (null without one)"
            }),
        ),
        (
            "slip",
            json!({
                "type": ["object", "null"],
                "description": "The slip detector's finding this tick: wheel (1-3, or null for a slide, which names none), cause (spin_up, slide), accel_rad_s2 [rad/s^2], spin_rad_s (the ball's spin about the vertical the wheels imply) [rad/s]; null without one"
            }),
        ),
    ];
    let timing = vec![
        (
            "deadline_ns",
            integer("The tick's deadline on the loop's clock [ns]"),
        ),
        (
            "wake_latency_ns",
            integer("How late the loop woke after the deadline [ns]"),
        ),
        (
            "compute_ns",
            integer("The previous tick's work, waking to command sent [ns]"),
        ),
        (
            "overran",
            boolean("Whether the previous tick ran past this tick's deadline"),
        ),
        (
            "missed_ticks",
            integer("Deadlines skipped so far (the loop was a period behind) [ticks]"),
        ),
        ("overruns", integer("Overruns so far [ticks]")),
        (
            "log_dropped",
            integer("Records the log's queue dropped so far because it was full [records]"),
        ),
    ];
    let three = |d: &str| {
        json!({
            "type": ["array", "null"],
            "items": {"type": "number"},
            "minItems": 3,
            "maxItems": 3,
            "description": d
        })
    };
    let link = vec![
        (
            "silent_sensor",
            json!({
                "type": ["string", "null"],
                "description": "A sensor link silent past its timeout (imu, motors), or null"
            }),
        ),
        (
            "stale_sensor",
            json!({
                "type": ["string", "null"],
                "description": "A sensor link whose frames come without fresh data past its timeout (imu, motors), or null"
            }),
        ),
        (
            "motor_fault_bits",
            integer("The motor drivers' fault bits (0: none) [bits]"),
        ),
        (
            "currents_commanded_a",
            three("Commanded wheel currents, when the drivers report them [A]"),
        ),
        (
            "currents_measured_a",
            three("Measured wheel currents, when the drivers report them [A]"),
        ),
    ];
    [
        (
            "bbr.Sensors",
            schema(
                "bbr.Sensors",
                "Everything the estimator read this tick",
                sensors,
            ),
        ),
        (
            "bbr.Truth",
            schema(
                "bbr.Truth",
                "The simulated robot's true state, tilt and applied wheel torques, SI units and radians",
                truth,
            ),
        ),
        ("bbr.Reference", reference_schema),
        (
            "bbr.State",
            schema(
                "bbr.State",
                "State of the robot (true or estimated), SI units and radians",
                state,
            ),
        ),
        (
            "bbr.Torques",
            schema(
                "bbr.Torques",
                "Virtual torques, allocated wheel torques and the commands after safety",
                torques,
            ),
        ),
        (
            "bbr.Mode",
            schema("bbr.Mode", "Safety mode, fault and controller", mode),
        ),
        (
            "bbr.LoopTiming",
            schema(
                "bbr.LoopTiming",
                "The loop's timing and the log's drops",
                timing,
            ),
        ),
        ("bbr.Link", schema("bbr.Link", "The links' health", link)),
    ]
}

// ---------------------------------------------------------------- decoding

/// A message that does not decode: its topic, tick and field.
#[derive(Debug, thiserror::Error)]
#[error("{topic} message (tick {tick}): {message}")]
pub struct DecodeError {
    /// The topic.
    pub topic: String,
    /// The tick (the message's `tick`, or its MCAP sequence number when the
    /// field is missing).
    pub tick: u64,
    /// What is wrong, naming the field.
    pub message: String,
}

/// The fields of one message.
pub(crate) struct Fields<'a> {
    topic: &'a str,
    tick: u64,
    obj: &'a Map<String, Value>,
}

impl<'a> Fields<'a> {
    /// The message's fields; `sequence` stands for the tick in errors
    /// until `tick` is read.
    pub(crate) fn new(topic: &'a str, sequence: u64, v: &'a Value) -> Result<Self, DecodeError> {
        let obj = v.as_object().ok_or_else(|| DecodeError {
            topic: topic.to_string(),
            tick: sequence,
            message: "not a JSON object".into(),
        })?;
        let mut f = Self {
            topic,
            tick: sequence,
            obj,
        };
        f.tick = f.u64("tick")?;
        Ok(f)
    }

    pub(crate) fn tick(&self) -> u64 {
        self.tick
    }

    fn err(&self, message: String) -> DecodeError {
        DecodeError {
            topic: self.topic.to_string(),
            tick: self.tick,
            message,
        }
    }

    fn has(&self, name: &str) -> bool {
        self.obj.contains_key(name)
    }

    fn get(&self, name: &str) -> Result<&'a Value, DecodeError> {
        self.obj
            .get(name)
            .ok_or_else(|| self.err(format!("no field `{name}`")))
    }

    /// A number; `null` (a non-finite value) reads as NaN.
    fn f64_of(&self, name: &str, v: &Value) -> Result<f64, DecodeError> {
        match v {
            Value::Null => Ok(f64::NAN),
            Value::Number(n) => n
                .as_f64()
                .ok_or_else(|| self.err(format!("`{name}` is not an f64"))),
            _ => Err(self.err(format!("`{name}` is not a number"))),
        }
    }

    fn f64(&self, name: &str) -> Result<f64, DecodeError> {
        self.f64_of(name, self.get(name)?)
    }

    fn u64(&self, name: &str) -> Result<u64, DecodeError> {
        self.get(name)?
            .as_u64()
            .ok_or_else(|| self.err(format!("`{name}` is not a non-negative integer")))
    }

    fn i64(&self, name: &str) -> Result<i64, DecodeError> {
        self.get(name)?
            .as_i64()
            .ok_or_else(|| self.err(format!("`{name}` is not an integer")))
    }

    fn bool(&self, name: &str) -> Result<bool, DecodeError> {
        self.get(name)?
            .as_bool()
            .ok_or_else(|| self.err(format!("`{name}` is not a boolean")))
    }

    /// A boolean that may be absent (false then).
    fn bool_or_false(&self, name: &str) -> Result<bool, DecodeError> {
        match self.obj.get(name) {
            None => Ok(false),
            Some(_) => self.bool(name),
        }
    }

    fn str(&self, name: &str) -> Result<&'a str, DecodeError> {
        self.get(name)?
            .as_str()
            .ok_or_else(|| self.err(format!("`{name}` is not a string")))
    }

    fn vec3(&self, names: [&str; 3]) -> Result<Vector3<f64>, DecodeError> {
        Ok(Vector3::new(
            self.f64(names[0])?,
            self.f64(names[1])?,
            self.f64(names[2])?,
        ))
    }

    fn state(&self) -> Result<StateVector, DecodeError> {
        let mut x = StateVector::zeros();
        for (i, (name, _)) in STATE_FIELDS.iter().enumerate() {
            x[i] = self.f64(name)?;
        }
        Ok(x)
    }

    fn three_or_null(&self, name: &str) -> Result<Option<Vector3<f64>>, DecodeError> {
        match self.get(name)? {
            Value::Null => Ok(None),
            Value::Array(a) if a.len() == 3 => Ok(Some(Vector3::new(
                self.f64_of(name, &a[0])?,
                self.f64_of(name, &a[1])?,
                self.f64_of(name, &a[2])?,
            ))),
            _ => Err(self.err(format!("`{name}` is not null or an array of 3 numbers"))),
        }
    }
}

/// The sensor names the loop uses (`&'static str` in the records).
fn sensor_name(s: &str) -> Option<&'static str> {
    match s {
        "imu" => Some("imu"),
        "motors" => Some("motors"),
        _ => None,
    }
}

fn mode_of(s: &str) -> Option<Mode> {
    Some(match s {
        "idle" => Mode::Idle,
        "armed" => Mode::Armed,
        "balancing" => Mode::Balancing,
        "stopped" => Mode::Stopped,
        "fault" => Mode::Fault,
        _ => return None,
    })
}

/// `/torques` as read.
#[derive(Debug)]
struct Torques {
    tau_virtual_nm: Vector3<f64>,
    excitation_nm: Vector3<f64>,
    wheel_nm: Vector3<f64>,
    command_nm: Vector3<f64>,
    ramp: f64,
    saturated: bool,
    non_finite: bool,
}

/// The messages of one tick, as they are read.
#[derive(Debug, Default)]
pub(crate) struct TickParts {
    frame: Option<SensorFrame>,
    truth: Option<SimTruth>,
    slip: Option<WheelSlip>,
    reference: Option<Reference>,
    measurement_offset: StateVector,
    estimate: Option<StateVector>,
    torques: Option<Torques>,
    mode: Option<(Mode, ControllerKind, Option<FaultReason>)>,
    command: Option<CommandNote>,
    timing: Option<(TickTiming, u64)>,
    link: Option<LinkStatus>,
    t_ns: u64,
}

impl TickParts {
    /// Adds a message on topic index `index` (in [`TOPICS`]) with log time
    /// `log_time_ns`.
    pub(crate) fn add(
        &mut self,
        index: usize,
        log_time_ns: u64,
        f: &Fields<'_>,
    ) -> Result<(), DecodeError> {
        // The tick's time on the loop's clock (the log time is UTC on a
        // wall-clock run).
        let _ = log_time_ns;
        let ts = f.get("timestamp")?;
        let part = |k: &str| {
            ts.get(k)
                .and_then(Value::as_u64)
                .ok_or_else(|| f.err(format!("`timestamp.{k}` is not an integer")))
        };
        let (sec, nsec) = (part("sec")?, part("nsec")?);
        self.t_ns = sec
            .checked_mul(1_000_000_000)
            .and_then(|s| s.checked_add(nsec))
            .ok_or_else(|| f.err("`timestamp` overflows".into()))?;
        match index {
            0 => {
                let mut frame = SensorFrame {
                    t_ns: f.u64("t_ns")?,
                    gyro_count: usize::try_from(f.u64("gyro_count")?)
                        .map_err(|e| f.err(format!("`gyro_count`: {e}")))?,
                    accel_m_s2: f.vec3(["accel_x", "accel_y", "accel_z"])?,
                    wheel_angle_rad: f.vec3(["wheel_angle_1", "wheel_angle_2", "wheel_angle_3"])?,
                    encoder_counts: [
                        f.i64("encoder_1")?,
                        f.i64("encoder_2")?,
                        f.i64("encoder_3")?,
                    ],
                    ..SensorFrame::default()
                };
                let gyro = f
                    .get("gyro")?
                    .as_array()
                    .ok_or_else(|| f.err("`gyro` is not an array".into()))?;
                let want = frame.gyro_count.clamp(1, MAX_GYRO_SAMPLES);
                if gyro.len() != want {
                    return Err(f.err(format!(
                        "`gyro` has {} samples, gyro_count {} needs {want}",
                        gyro.len(),
                        frame.gyro_count
                    )));
                }
                for (slot, g) in frame.gyro_rad_s.iter_mut().zip(gyro) {
                    let s = Fields {
                        topic: f.topic,
                        tick: f.tick,
                        obj: g
                            .as_object()
                            .ok_or_else(|| f.err("a `gyro` sample is not an object".into()))?,
                    };
                    *slot = s.vec3(["x", "y", "z"])?;
                }
                self.frame = Some(frame);
            }
            1 => {
                self.truth = Some(SimTruth {
                    state: f.state()?,
                    applied_torque_nm: f.vec3(["applied_1", "applied_2", "applied_3"])?,
                    // Logs from before the slip model have none.
                    wheel_slipping: [
                        f.bool_or_false("slipping_1")?,
                        f.bool_or_false("slipping_2")?,
                        f.bool_or_false("slipping_3")?,
                    ],
                })
            }
            2 => {
                self.reference = Some(Reference {
                    state: f.state()?,
                    accel_m_s2: [f.f64("ddx_s")?, f.f64("ddy_s")?],
                });
                if f.obj.contains_key("measurement_offset") {
                    let v = f
                        .get("measurement_offset")?
                        .as_array()
                        .filter(|a| a.len() == 10)
                        .ok_or_else(|| f.err("`measurement_offset` is not 10 numbers".into()))?;
                    for (i, x) in v.iter().enumerate() {
                        self.measurement_offset[i] = f.f64_of("measurement_offset", x)?;
                    }
                }
            }
            3 => self.estimate = Some(f.state()?),
            4 => {
                self.torques = Some(Torques {
                    tau_virtual_nm: f.vec3(["tau_virtual_x", "tau_virtual_y", "tau_virtual_z"])?,
                    // Logs from before the excitation have no such fields.
                    excitation_nm: if f.has("excitation_x") {
                        f.vec3(["excitation_x", "excitation_y", "excitation_z"])?
                    } else {
                        Vector3::zeros()
                    },
                    wheel_nm: f.vec3(["wheel_1", "wheel_2", "wheel_3"])?,
                    command_nm: f.vec3(["command_1", "command_2", "command_3"])?,
                    ramp: f.f64("ramp")?,
                    saturated: f.bool("saturated")?,
                    non_finite: f.bool("non_finite")?,
                })
            }
            5 => {
                let mode = f.str("mode")?;
                let mode = mode_of(mode).ok_or_else(|| f.err(format!("unknown mode {mode:?}")))?;
                let c = f.str("controller")?;
                let c = ControllerKind::from_name(c)
                    .ok_or_else(|| f.err(format!("unknown controller {c:?}")))?;
                let fault = match f.get("fault")? {
                    Value::Null => None,
                    v => Some(fault_of(f, v)?),
                };
                // A log from before the field has none.
                self.command = match f.obj.get("command") {
                    None | Some(Value::Null) => None,
                    Some(Value::String(name)) => Some(CommandNote {
                        kind: CommandKind::from_name(name)
                            .ok_or_else(|| f.err(format!("unknown command {name:?}")))?,
                        accepted: f.bool("command_accepted")?,
                    }),
                    Some(v) => return Err(f.err(format!("`command` is {v}, not a name"))),
                };
                // A log from before the slip detector has none.
                self.slip = match f.obj.get("slip") {
                    None | Some(Value::Null) => None,
                    Some(v) => Some(slip_of(f, v)?),
                };
                self.mode = Some((mode, c, fault));
            }
            6 => {
                self.timing = Some((
                    TickTiming {
                        deadline_ns: f.u64("deadline_ns")?,
                        wake_latency_ns: f.u64("wake_latency_ns")?,
                        compute_ns: f.u64("compute_ns")?,
                        overran: f.bool("overran")?,
                        missed_ticks: f.u64("missed_ticks")?,
                        overruns: f.u64("overruns")?,
                    },
                    f.u64("log_dropped")?,
                ))
            }
            7 => {
                let sensor = |key: &str, v: &Value| match v {
                    Value::Null => Ok(None),
                    Value::String(s) => sensor_name(s)
                        .map(Some)
                        .ok_or_else(|| f.err(format!("`{key}`: unknown sensor {s:?}"))),
                    _ => Err(f.err(format!("`{key}` is not a string or null"))),
                };
                let silent_sensor = sensor("silent_sensor", f.get("silent_sensor")?)?;
                // Logs written before the freshness check have no such field.
                let stale_sensor = match f.obj.get("stale_sensor") {
                    Some(v) => sensor("stale_sensor", v)?,
                    None => None,
                };
                let c = f.three_or_null("currents_commanded_a")?;
                let m = f.three_or_null("currents_measured_a")?;
                self.link = Some(LinkStatus {
                    silent_sensor,
                    stale_sensor,
                    motor_fault_bits: u32::try_from(f.u64("motor_fault_bits")?)
                        .map_err(|e| f.err(format!("`motor_fault_bits`: {e}")))?,
                    currents_a: c.zip(m),
                });
            }
            _ => {}
        }
        Ok(())
    }

    /// The record, or the first topic missing.
    pub(crate) fn finish(self, tick: u64) -> Result<LoopRecord, &'static str> {
        let mut frame = self.frame.ok_or(TOPIC_SENSORS)?;
        frame.truth = self.truth;
        let Torques {
            tau_virtual_nm,
            excitation_nm,
            wheel_nm,
            command_nm,
            ramp,
            saturated,
            non_finite,
        } = self.torques.ok_or(TOPIC_TORQUES)?;
        let (mode, controller, fault) = self.mode.ok_or(TOPIC_MODE)?;
        let (timing, log_dropped) = self.timing.ok_or(TOPIC_LOOP_TIMING)?;
        Ok(LoopRecord {
            tick,
            t_ns: self.t_ns,
            frame,
            reference: self.reference.ok_or(TOPIC_REFERENCE)?,
            measurement_offset: self.measurement_offset,
            controller,
            output: TickOutput {
                estimate: self.estimate.ok_or(TOPIC_ESTIMATE)?,
                tau_virtual_nm,
                excitation_nm,
                wheel_nm,
                saturated,
                non_finite,
            },
            command_nm,
            ramp,
            mode,
            fault,
            slip: self.slip,
            link: self.link.ok_or(TOPIC_LINK)?,
            timing,
            log_dropped,
            command: self.command,
        })
    }
}

/// A fault reason from its JSON (`kind` and the variant's fields).
fn fault_of(f: &Fields<'_>, v: &Value) -> Result<FaultReason, DecodeError> {
    let obj = v
        .as_object()
        .ok_or_else(|| f.err("`fault` is not an object or null".into()))?;
    let g = Fields {
        topic: f.topic,
        tick: f.tick,
        obj,
    };
    let kind = g.str("kind")?;
    Ok(match kind {
        "tilt_limit" => FaultReason::TiltLimit {
            tilt_rad: g.f64("tilt_rad")?,
            limit_rad: g.f64("limit_rad")?,
        },
        "sensor_silent" => {
            let s = g.str("sensor")?;
            FaultReason::SensorSilent {
                sensor: sensor_name(s).ok_or_else(|| g.err(format!("unknown sensor {s:?}")))?,
            }
        }
        "stale_data" => {
            let s = g.str("sensor")?;
            FaultReason::StaleData {
                sensor: sensor_name(s).ok_or_else(|| g.err(format!("unknown sensor {s:?}")))?,
            }
        }
        "motor_fault" => FaultReason::MotorFault {
            bits: u32::try_from(g.u64("bits")?).map_err(|e| g.err(format!("`bits`: {e}")))?,
        },
        "current_mismatch" => FaultReason::CurrentMismatch {
            wheel: usize::try_from(g.u64("wheel")?).map_err(|e| g.err(format!("`wheel`: {e}")))?,
            commanded_a: g.f64("commanded_a")?,
            measured_a: g.f64("measured_a")?,
        },
        "non_finite" => FaultReason::NonFinite,
        "non_finite_current" => FaultReason::NonFiniteCurrent {
            wheel: usize::try_from(g.u64("wheel")?).map_err(|e| g.err(format!("`wheel`: {e}")))?,
        },
        "overrun_streak" => FaultReason::OverrunStreak {
            ticks: u32::try_from(g.u64("ticks")?).map_err(|e| g.err(format!("`ticks`: {e}")))?,
        },
        "wheel_slip" => {
            let slip = slip_fields(&g, "wheel")?;
            FaultReason::WheelSlip {
                wheel: slip.wheel,
                cause: slip.cause.name(),
                accel_rad_s2: slip.accel_rad_s2,
                spin_rad_s: slip.spin_rad_s,
            }
        }
        other => return Err(g.err(format!("unknown fault kind {other:?}"))),
    })
}

/// `/mode`'s `slip` from its JSON.
fn slip_of(f: &Fields<'_>, v: &Value) -> Result<WheelSlip, DecodeError> {
    let obj = v
        .as_object()
        .ok_or_else(|| f.err("`slip` is not an object or null".into()))?;
    let g = Fields {
        topic: f.topic,
        tick: f.tick,
        obj,
    };
    let mut slip = slip_fields(&g, "wheel")?;
    // The log counts wheels from 1.
    slip.wheel = match slip.wheel {
        None => None,
        Some(w @ 1..=3) => Some(w - 1),
        Some(w) => return Err(g.err(format!("`slip.wheel` {w} is not 1-3"))),
    };
    Ok(slip)
}

/// A slip's fields (`wheel` as written, `cause`, `accel_rad_s2`,
/// `spin_rad_s`).
fn slip_fields(g: &Fields<'_>, wheel: &str) -> Result<WheelSlip, DecodeError> {
    let wheel = match g.get(wheel)? {
        Value::Null => None,
        _ => Some(usize::try_from(g.u64(wheel)?).map_err(|e| g.err(format!("`{wheel}`: {e}")))?),
    };
    let cause = match g.str("cause")? {
        "spin_up" => SlipCause::SpinUp,
        "slide" => SlipCause::Slide,
        other => return Err(g.err(format!("unknown slip cause {other:?}"))),
    };
    Ok(WheelSlip {
        wheel,
        cause,
        accel_rad_s2: g.f64("accel_rad_s2")?,
        spin_rad_s: g.f64("spin_rad_s")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// serde_json with `float_roundtrip`: every f64 comes back bit for bit
    /// through the text, as the log writes and reads it.
    #[test]
    fn floats_round_trip_exactly_through_json() {
        let mut values = vec![
            0.1 + 0.2,
            1e-310,
            5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            -0.0,
            0.0,
            1.0 / 3.0,
            2.0f64.powi(60) + 2.0f64.powi(8),
            9_007_199_254_740_993.0,
        ];
        // And 200 000 pseudo-random bit patterns (xorshift), finite ones.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        while values.len() < 200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if v.is_finite() {
                values.push(v);
            }
        }
        let text = serde_json::to_string(&values).unwrap();
        let back: Value = serde_json::from_str(&text).unwrap();
        let back = back.as_array().unwrap();
        for (v, b) in values.iter().zip(back) {
            let f = Fields {
                topic: "/test",
                tick: 0,
                obj: &Map::new(),
            };
            let b = f.f64_of("v", b).unwrap();
            assert_eq!(v.to_bits(), b.to_bits(), "{v:e}");
        }
    }

    #[test]
    fn non_finite_is_null_and_null_is_nan() {
        let text = serde_json::to_string(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]).unwrap();
        assert_eq!(text, "[null,null,null]");
        let f = Fields {
            topic: "/test",
            tick: 0,
            obj: &Map::new(),
        };
        assert!(f.f64_of("v", &Value::Null).unwrap().is_nan());
        assert!(f.f64_of("v", &Value::Bool(true)).is_err());
    }

    #[test]
    fn the_writer_can_move_to_another_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<crate::LogWriter>();
    }
}
