//! The daemon's shared-memory interface over iceoryx2: the telemetry sample
//! the loop publishes every tick and the commands it takes, defined once
//! here for the daemon and the tools.
//!
//! # Services
//!
//! For an instance name (default [`DEFAULT_INSTANCE`], `bbr`):
//!
//! - `bbr/<instance>/telemetry`, publish-subscribe of [`TelemetrySample`]:
//!   one publisher (the daemon's loop), up to [`TELEMETRY_MAX_SUBSCRIBERS`]
//!   subscribers, each with a queue of [`TELEMETRY_BUFFER_SAMPLES`] that
//!   overwrites its oldest sample when full (the publisher never waits), and
//!   [`TELEMETRY_HISTORY_SAMPLES`] (the newest sample) of history for late
//!   subscribers.
//! - `bbr/<instance>/command`, request-response of [`CommandRequest`] →
//!   [`CommandResponse`]: one server (the daemon), up to
//!   [`COMMAND_MAX_CLIENTS`] clients.
//!
//! # Where iceoryx2 keeps things
//!
//! With the global configuration ([`global_config`]): node and service
//! files under `/tmp/bbr-iceoryx2-<uid>/` (private to the user: see
//! [`access`]), shared memory under `/dev/shm/`, all named with the prefix
//! `bbr<uid>_`. A process killed without cleaning up leaves them
//! (and its ports stay registered in the services);
//! [`remove_stale_resources`] removes those of every dead node, and
//! creating a node does too (iceoryx2's default configuration).
//!
//! Unless `IOX2_LOG_LEVEL` is set, the first port created sets iceoryx2's
//! log level to errors only (its warnings would go to stderr, from the
//! loop's thread too).
//!
//! # Real-time use
//!
//! Ports are not `Send`: create each on the thread that uses it. None of
//! the calls waits (except [`PendingReply::wait_response`]) or takes a lock
//! (iceoryx2's single-threaded `ipc::Service`), but they are not all
//! allocation-free (measured in `tests/publish_no_alloc.rs`):
//!
//! - [`TelemetryPublisher::publish`] allocates and frees one small `Rc` per
//!   sample (iceoryx2 0.10's loan), and the publish after a subscriber
//!   joins makes some twenty allocator calls and maps its connection (system
//!   calls). The daemon's loop therefore does not publish itself: it hands
//!   samples to a publishing thread through a lock-free queue.
//! - [`CommandServer::receive`] allocates nothing when no request is
//!   pending; receiving a request and answering it allocate (once each).
//! - Samples and answers are copied out, so holding one holds no
//!   shared-memory chunk.

pub mod access;
pub mod codes;
pub mod command;
pub mod error;
pub mod ports;
pub mod sample;
pub mod stale;
pub mod text;

pub use codes::{ControllerCode, FaultCode, Mode, SlipCode, UnknownCode, UnknownName};
pub use command::{
    Command, CommandKind, CommandRequest, CommandResponse, InvalidCommand, MAX_TRAJECTORY_POINTS,
    REASON_LEN, Trajectory,
};
pub use error::{
    CleanupError, CommandError, CreateError, CreateFailure, InvalidInstance, PublishError,
    PublishFailure, ReceiveError, RespondError,
};
pub use ports::{
    COMMAND_MAX_ACTIVE_PER_CLIENT, COMMAND_MAX_CLIENTS, CommandClient, CommandServer,
    DEFAULT_INSTANCE, IncomingCommand, MAX_NODES, PendingReply, TELEMETRY_BUFFER_SAMPLES,
    TELEMETRY_HISTORY_SAMPLES, TELEMETRY_MAX_SUBSCRIBERS, TelemetryPublisher, TelemetrySubscriber,
    check_instance, command_service, global_config, telemetry_service,
};
#[cfg(feature = "serde")]
pub use sample::{CodeName, NamedState, TelemetryJson};
pub use sample::{FAULT_DETAIL_LEN, STATE_LEN, STATE_NAMES, TelemetrySample};
pub use stale::{
    NodeCensus, StaleCleanup, node_census, remove_stale_resources,
    remove_stale_resources_with_config,
};

/// The iceoryx2 configuration type, for the `*_with_config` constructors
/// (tests use one with their own prefix, isolated from other processes).
pub use iceoryx2::config::Config as IpcConfig;
