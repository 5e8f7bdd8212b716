//! `bbr foxglove`: a running daemon, live in the Foxglove app (issue 17).
//! A process of its own subscribes to the daemon's shared-memory telemetry
//! (`bbr/<instance>/telemetry`, as `bbr telemetry` does) and serves it over
//! the Foxglove WebSocket protocol (the `foxglove` crate's server,
//! subprotocol `foxglove.sdk.v1`) with the log's topics: `/tf`, `/scene`
//! and `/log` from [`bbr_foxglove`] (the robot in 3D, its log entries),
//! `/estimate`, `/reference` in the log's `bbr.State` JSON, and `/torques`
//! and `/loop_timing` with the fields of the log's that the telemetry
//! carries (schemas `bbr.TorquesLive`, `bbr.LoopTimingLive`), so that the
//! layout in `config/foxglove/bbr.json` shows a log and a running daemon
//! alike. The telemetry has no true state: the live scene is the
//! estimate's.
//!
//! The daemon does not know the viewer is there: it publishes its
//! telemetry from its own thread whether anybody listens or not, and a
//! viewer that comes, goes or stalls changes nothing in its loop. Samples
//! are forwarded at `--rate-hz` at most (the newest of each period).
//!
//! Commands from the app only with `--allow-commands`: the server then
//! offers the protocol's client publishing, and a JSON message on a client
//! channel `/cmd` — `{"command": "arm"}`, `"disarm"`, `"reset"`, or
//! `{"command": "goto", "x_m": X, "y_m": Y}` — goes to the daemon through
//! the same command path and checks as `bbr cmd` (its own thread, its own
//! command client), its answer a `/log` entry. Without the flag the server
//! does not offer publishing, and a client's advertisement is refused.

use anyhow::{Context, Result};
use bbr_foxglove::{Geometry, Level, TickView, View};
use bbr_telemetry::{DEFAULT_INSTANCE, TelemetrySample, TelemetrySubscriber};
use clap::Args;
use foxglove::{ChannelBuilder, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often the telemetry queue is looked at.
const POLL_PERIOD: Duration = Duration::from_millis(2);
/// The most samples a second `--rate-hz` may ask for: the loop's rate.
const MAX_RATE_HZ: f64 = 200.0;

/// `bbr foxglove` arguments.
#[derive(Debug, Args)]
pub struct FoxgloveArgs {
    /// The daemon's instance name (its `--ipc-instance`).
    #[arg(long, default_value = DEFAULT_INSTANCE)]
    instance: String,
    /// Where the WebSocket server listens, HOST:PORT (port 0: any free
    /// port; the one taken is printed).
    #[arg(long, default_value = "127.0.0.1:8765")]
    bind: String,
    /// The most samples a second sent to the app (at most 200, the loop's
    /// rate).
    #[arg(long, default_value_t = 50.0, value_parser = super::number::view_rate_hz)]
    rate_hz: f64,
    /// The robot's config, for its dimensions in the scene (default: the
    /// embedded one).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Stop after this long [s] (default: until interrupted).
    #[arg(long, value_parser = super::number::duration_s)]
    duration: Option<f64>,
    /// Take arm, disarm, reset and goto from the app (a JSON message on a
    /// client channel `/cmd`), through `bbr cmd`'s path and checks.
    #[arg(long)]
    allow_commands: bool,
}

/// The client channel the app sends commands on.
pub const COMMAND_TOPIC: &str = "/cmd";

/// A command from the app, as JSON.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct AppCommand {
    command: String,
    x_m: Option<f64>,
    y_m: Option<f64>,
}

impl AppCommand {
    fn to_command(&self) -> std::result::Result<bbr_telemetry::Command, String> {
        use bbr_telemetry::Command;
        Ok(match (self.command.as_str(), self.x_m, self.y_m) {
            ("arm", None, None) => Command::Arm,
            ("disarm", None, None) => Command::Disarm,
            ("reset", None, None) => Command::Reset,
            ("goto", Some(x_m), Some(y_m)) => Command::Goto { x_m, y_m },
            ("goto", _, _) => return Err("goto needs x_m and y_m [m]".into()),
            (c @ ("arm" | "disarm" | "reset"), _, _) => {
                return Err(format!("{c} takes no x_m or y_m"));
            }
            (other, _, _) => {
                return Err(format!(
                    "unknown command {other:?}: arm, disarm, reset or goto"
                ));
            }
        })
    }
}

/// The listener of the app's messages: each `/cmd` message, as it came,
/// to the command thread (the listener must not block).
struct Listener {
    to_commands: std::sync::mpsc::Sender<Vec<u8>>,
}

impl foxglove::websocket::ServerListener for Listener {
    fn on_message_data(
        &self,
        _client: foxglove::websocket::Client,
        channel: &foxglove::websocket::ClientChannel,
        payload: &[u8],
    ) {
        if channel.topic == COMMAND_TOPIC {
            let _ = self.to_commands.send(payload.to_vec());
        }
    }
}

/// The command thread: each app message parsed and sent to the daemon as
/// `bbr cmd` sends it; the answers, in words, back to the main loop.
fn command_thread(
    instance: String,
    from_app: std::sync::mpsc::Receiver<Vec<u8>>,
    answers: std::sync::mpsc::Sender<(Level, String)>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("bbr-foxglove-cmd".into())
        .spawn(move || {
            let client = bbr_telemetry::CommandClient::create(&instance);
            for payload in from_app {
                let answer = match serde_json::from_slice::<AppCommand>(&payload)
                    .map_err(|e| format!("not a command: {e}"))
                    .and_then(|c| c.to_command())
                {
                    Err(why) => (Level::Warning, format!("{COMMAND_TOPIC}: refused: {why}")),
                    Ok(cmd) => match &client {
                        Err(e) => (Level::Error, format!("{COMMAND_TOPIC}: no daemon: {e}")),
                        Ok(client) => match client.request(&cmd, Duration::from_secs(1)) {
                            Ok(r) if r.is_accepted() => (
                                Level::Info,
                                format!("{COMMAND_TOPIC} {cmd:?}: accepted at tick {}", r.tick),
                            ),
                            Ok(r) => (
                                Level::Warning,
                                format!("{COMMAND_TOPIC} {cmd:?}: refused: {}", r.reason_str()),
                            ),
                            Err(e) => (Level::Error, format!("{COMMAND_TOPIC} {cmd:?}: {e}")),
                        },
                    },
                };
                eprintln!("bbr foxglove: {}", answer.1);
                if answers.send(answer).is_err() {
                    break;
                }
            }
        })
}

/// The server's channels, by topic.
struct Channels {
    by_topic: BTreeMap<&'static str, Arc<RawChannel>>,
}

impl Channels {
    fn new(ctx: &Arc<foxglove::Context>) -> Result<Self> {
        let mut by_topic = BTreeMap::new();
        for topic in bbr_foxglove::TOPICS {
            let schema =
                bbr_foxglove::schema_of(topic).with_context(|| format!("no schema for {topic}"))?;
            let ch = ChannelBuilder::new(topic)
                .context(ctx)
                .message_encoding(bbr_foxglove::MESSAGE_ENCODING)
                .schema(schema)
                .build_raw()
                .with_context(|| format!("the channel {topic}"))?;
            by_topic.insert(topic, ch);
        }
        for topic in [
            bbr_log::messages::TOPIC_ESTIMATE,
            bbr_log::messages::TOPIC_REFERENCE,
        ] {
            let (name, data) = bbr_log::messages::schema_of(topic)
                .with_context(|| format!("no schema for {topic}"))?;
            let ch = ChannelBuilder::new(topic)
                .context(ctx)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", data))
                .build_raw()
                .with_context(|| format!("the channel {topic}"))?;
            by_topic.insert(topic, ch);
        }
        for (topic, name, fields) in LIVE_SUBSETS {
            let properties: serde_json::Map<String, serde_json::Value> = fields
                .iter()
                .map(|f| ((*f).to_string(), serde_json::json!({"type": "number"})))
                .collect();
            let schema = serde_json::json!({
                "type": "object",
                "title": name,
                "description": "the fields of the log's message that the telemetry carries",
                "properties": properties,
            });
            let ch = ChannelBuilder::new(topic)
                .context(ctx)
                .message_encoding("json")
                .schema(Schema::new(
                    name,
                    "jsonschema",
                    serde_json::to_vec(&schema)?,
                ))
                .build_raw()
                .with_context(|| format!("the channel {topic}"))?;
            by_topic.insert(topic, ch);
        }
        Ok(Self { by_topic })
    }

    fn log(&self, topic: &str, data: &[u8], t_ns: u64) {
        if let Some(ch) = self.by_topic.get(topic) {
            ch.log_with_meta(data, PartialMetadata::with_log_time(t_ns));
        }
    }
}

/// The live topics that carry a subset of the log's fields: topic, schema
/// name, fields.
const LIVE_SUBSETS: [(&str, &str, &[&str]); 2] = [
    (
        bbr_log::messages::TOPIC_TORQUES,
        "bbr.TorquesLive",
        &[
            "tau_virtual_x",
            "tau_virtual_y",
            "tau_virtual_z",
            "command_1",
            "command_2",
            "command_3",
            "ramp",
        ],
    ),
    (
        bbr_log::messages::TOPIC_LOOP_TIMING,
        "bbr.LoopTimingLive",
        &["wake_latency_ns", "compute_ns", "overruns", "log_dropped"],
    ),
];

/// The UTC time of the loop's `t_ns` \[ns since 1970\]: the first sample's
/// arrival fixes the loop's zero, as the daemon's log does.
fn utc_of(zero: &mut Option<u64>, t_ns: u64) -> u64 {
    *zero.get_or_insert_with(|| {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        now.saturating_sub(t_ns)
    }) + t_ns
}

/// One telemetry sample to the app.
fn forward(view: &mut View, channels: &Channels, s: &TelemetrySample, log_time: u64) {
    let mode = s.mode().map_or("unknown", |m| m.name());
    let controller = s.controller().map_or("unknown", |c| c.name());
    let detail = s.fault_detail_str();
    let tick = TickView {
        t_ns: s.t_ns,
        estimate: &s.estimate,
        truth: None,
        reference: &s.reference,
        mode,
        fault: (!detail.is_empty()).then_some(detail),
        controller,
        // The telemetry carries no commands; the app's own are logged with
        // their answers.
        command: None,
        slip: match s.slip() {
            Ok(bbr_telemetry::SlipCode::Wheel1) => Some("wheel 1 spins up"),
            Ok(bbr_telemetry::SlipCode::Wheel2) => Some("wheel 2 spins up"),
            Ok(bbr_telemetry::SlipCode::Wheel3) => Some("wheel 3 spins up"),
            Ok(bbr_telemetry::SlipCode::Slide) => Some("a wheel slides"),
            _ => None,
        },
    };
    let _ = view.tick::<()>(&tick, |m| {
        channels.log(m.topic(), &m.encode_to_vec(), log_time);
        Ok(())
    });
    let estimate = bbr_core::control::StateVector::from(s.estimate);
    let reference = bbr_core::control::StateVector::from(s.reference);
    channels.log(
        bbr_log::messages::TOPIC_ESTIMATE,
        &bbr_log::messages::state_json(s.t_ns, s.tick, &estimate, true),
        log_time,
    );
    channels.log(
        bbr_log::messages::TOPIC_REFERENCE,
        &bbr_log::messages::state_json(s.t_ns, s.tick, &reference, false),
        log_time,
    );
    let ts = serde_json::json!({"sec": s.t_ns / 1_000_000_000, "nsec": s.t_ns % 1_000_000_000});
    let torques = serde_json::json!({
        "timestamp": ts,
        "tick": s.tick,
        "tau_virtual_x": s.tau_virtual_nm[0],
        "tau_virtual_y": s.tau_virtual_nm[1],
        "tau_virtual_z": s.tau_virtual_nm[2],
        "command_1": s.wheel_command_nm[0],
        "command_2": s.wheel_command_nm[1],
        "command_3": s.wheel_command_nm[2],
        "ramp": s.ramp,
    });
    let timing = serde_json::json!({
        "timestamp": ts,
        "tick": s.tick,
        "wake_latency_ns": s.wake_latency_ns,
        "compute_ns": s.compute_ns,
        "overruns": s.overruns,
        "log_dropped": s.log_dropped,
    });
    for (topic, v) in [
        (bbr_log::messages::TOPIC_TORQUES, torques),
        (bbr_log::messages::TOPIC_LOOP_TIMING, timing),
    ] {
        if let Ok(bytes) = serde_json::to_vec(&v) {
            channels.log(topic, &bytes, log_time);
        }
    }
}

/// Serves the daemon's telemetry until `--duration` or an interrupt.
///
/// # Errors
/// A bad `--bind` or `--rate-hz`, a port that cannot be bound, a config
/// that does not load, no telemetry service.
pub fn run(args: &FoxgloveArgs) -> Result<ExitCode> {
    // `--rate-hz` is in (0, MAX_RATE_HZ] by its parser.
    debug_assert!(args.rate_hz > 0.0 && args.rate_hz <= MAX_RATE_HZ);
    let (host, port) = args
        .bind
        .rsplit_once(':')
        .and_then(|(h, p)| Some((h.to_string(), p.parse::<u16>().ok()?)))
        .with_context(|| format!("--bind {:?} is not HOST:PORT", args.bind))?;
    let config = crate::config::Config::load_or_embedded(args.config.as_deref())?;
    let mut view = View::new(Geometry::of(&config.robot));
    let subscriber = TelemetrySubscriber::create(&args.instance)?;
    let ctx = foxglove::Context::new();
    let channels = Channels::new(&ctx)?;
    let (to_commands, from_app) = std::sync::mpsc::channel();
    let (to_main, answers) = std::sync::mpsc::channel();
    let mut server = WebSocketServer::new()
        .name("bbr")
        .context(&ctx)
        .bind(host.clone(), port);
    if args.allow_commands {
        server = server
            .capabilities([foxglove::websocket::Capability::ClientPublish])
            .supported_encodings(["json"])
            .listener(Arc::new(Listener { to_commands }));
        command_thread(args.instance.clone(), from_app, to_main)
            .context("cannot start the command thread")?;
    }
    let server = server
        .start_blocking()
        .with_context(|| format!("cannot serve on --bind {}", args.bind))?;
    println!(
        "bbr foxglove: serving {} on ws://{host}:{} (subprotocol foxglove.sdk.v1)",
        subscriber.service(),
        server.port()
    );
    let period_ns = (1e9 / args.rate_hz) as u64;
    let stop = super::run::stop_on_signals()?;
    let started = Instant::now();
    let mut zero = None;
    let mut next_ns = 0u64;
    let mut forwarded = 0u64;
    let mut newest: Option<TelemetrySample> = None;
    while !stop.load(std::sync::atomic::Ordering::Relaxed)
        && args
            .duration
            .is_none_or(|d| started.elapsed().as_secs_f64() < d)
    {
        while let Some(s) = subscriber
            .receive()
            .with_context(|| format!("receiving on {}", subscriber.service()))?
        {
            newest = Some(s);
        }
        while let Ok((level, text)) = answers.try_recv() {
            let t_ns = newest.as_ref().map_or(next_ns, |s| s.t_ns);
            let log = bbr_foxglove::log_entry(t_ns, level, text);
            channels.log(
                bbr_foxglove::TOPIC_LOG,
                &prost::Message::encode_to_vec(&log),
                utc_of(&mut zero, t_ns),
            );
        }
        if let Some(s) = newest.take()
            && s.t_ns >= next_ns
        {
            next_ns = s.t_ns.saturating_add(period_ns);
            let t = utc_of(&mut zero, s.t_ns);
            forward(&mut view, &channels, &s, t);
            forwarded += 1;
        }
        std::thread::sleep(POLL_PERIOD);
    }
    server.stop().wait_blocking();
    eprintln!("bbr foxglove: {forwarded} samples forwarded");
    Ok(ExitCode::SUCCESS)
}
