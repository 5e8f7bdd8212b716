//! The iceoryx2 ends of the two services: the telemetry publisher and
//! subscriber, the command server and client.
//!
//! Each end owns its own iceoryx2 node. The ends are not `Send` (iceoryx2's
//! `ipc::Service` ports are single-threaded): create each on the thread that
//! uses it. Every call here is non-blocking except
//! [`PendingReply::wait_response`].

use std::os::unix::ffi::OsStrExt;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{
    BackpressureStrategy, FileName, LogLevel, NodeBuilder, NodeName, SemanticString, ServiceName,
    SignalHandlingMode, ipc,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as ReqRespFactory;

use crate::command::{Command, CommandRequest, CommandResponse, InvalidCommand};
use crate::error::{
    CommandError, CreateError, CreateFailure, InvalidInstance, PublishError, PublishFailure,
    ReceiveError, RespondError,
};
use crate::sample::TelemetrySample;

/// The instance name of the daemon when none is given: services
/// `bbr/bbr/telemetry` and `bbr/bbr/command`.
pub const DEFAULT_INSTANCE: &str = "bbr";

/// Samples a subscriber's queue holds (20 s at 200 Hz): a subscriber that
/// polls every few milliseconds, or stalls for seconds, misses none. When it
/// is full the oldest sample is overwritten (safe overflow): the publisher
/// never waits for a subscriber.
pub const TELEMETRY_BUFFER_SAMPLES: usize = 4096;

/// Samples the publisher keeps for a subscriber that joins late: the newest
/// one, delivered when it connects, so that a viewer that joins a running
/// daemon starts at most one tick behind it (not with seconds of the past).
pub const TELEMETRY_HISTORY_SAMPLES: usize = 1;

/// Subscribers the telemetry service takes at once.
pub const TELEMETRY_MAX_SUBSCRIBERS: usize = 8;

/// Clients the command service takes at once.
pub const COMMAND_MAX_CLIENTS: usize = 8;

/// Requests a client may have awaiting an answer at once.
pub const COMMAND_MAX_ACTIVE_PER_CLIENT: usize = 4;

/// Nodes (processes, or ends in one process) a service takes at once.
pub const MAX_NODES: usize = 16;

/// Checks that an instance name can be part of a service name: 1 to 64 of
/// ASCII letters, digits, `-`, `_`, `.`.
///
/// # Errors
/// It cannot.
pub fn check_instance(instance: &str) -> Result<(), InvalidInstance> {
    let ok = (1..=64).contains(&instance.len())
        && instance
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.".contains(&b));
    if ok {
        Ok(())
    } else {
        Err(InvalidInstance {
            name: instance.to_owned(),
        })
    }
}

/// The telemetry service of an instance: `bbr/<instance>/telemetry`.
pub fn telemetry_service(instance: &str) -> String {
    format!("bbr/{instance}/telemetry")
}

/// The command service of an instance: `bbr/<instance>/command`.
pub fn command_service(instance: &str) -> String {
    format!("bbr/{instance}/command")
}

/// The iceoryx2 configuration used when none is given: iceoryx2's defaults
/// with a root and a prefix of this user's ([`crate::access`]): files under
/// `/tmp/bbr-iceoryx2-<uid>/` (0700, checked before a node is created),
/// shared memory under `/dev/shm/` named `bbr<uid>_…`. Built here, never
/// read from an `iceoryx2.toml` that iceoryx2 would find in the working
/// directory.
pub fn global_config() -> &'static Config {
    static CONFIG: std::sync::OnceLock<Config> = std::sync::OnceLock::new();
    init_logging();
    CONFIG.get_or_init(|| {
        let mut c = Config::default();
        let root = crate::access::private_root();
        // Both are short ASCII: a refusal would leave iceoryx2's defaults,
        // which the access check before each node still guards.
        if let Ok(p) = iceoryx2::prelude::Path::new(root.as_os_str().as_bytes()) {
            c.global.set_root_path(&p);
        }
        if let Ok(prefix) = FileName::new(crate::access::private_prefix().as_bytes()) {
            c.global.prefix = prefix;
        }
        c
    })
}

/// The root directory of `config`'s files, as a path.
fn root_dir(config: &Config) -> std::path::PathBuf {
    std::path::PathBuf::from(std::ffi::OsStr::from_bytes(
        config.global.root_path().as_bytes(),
    ))
}

fn service_name(name: &str) -> Result<ServiceName, CreateFailure> {
    Ok(ServiceName::new(name)?)
}

/// Sets iceoryx2's log level, once per process: from `IOX2_LOG_LEVEL`
/// (`trace` … `fatal`) if set, else errors only. Its warnings (such as "no
/// config file was loaded") would otherwise go to stderr, from whichever
/// thread meets them, the loop's included.
fn init_logging() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error));
}

fn create_node(config: &Config, name: &str) -> Result<Node<ipc::Service>, CreateFailure> {
    init_logging();
    crate::access::ensure_private(&root_dir(config)).map_err(CreateFailure::Access)?;
    // Node names are short ASCII words: cannot fail.
    let node_name = NodeName::new(name).map_err(|_| {
        CreateFailure::Instance(InvalidInstance {
            name: name.to_owned(),
        })
    })?;
    Ok(NodeBuilder::new()
        .name(&node_name)
        .config(config)
        // The daemon handles SIGINT/SIGTERM itself (signal-hook).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?)
}

fn telemetry_factory(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<PubSubFactory<ipc::Service, TelemetrySample, ()>, CreateFailure> {
    // The publisher and the subscribers ask for the same settings, so that
    // whichever starts first creates the service as the other expects it.
    Ok(node
        .service_builder(&service_name(service)?)
        .publish_subscribe::<TelemetrySample>()
        .max_publishers(1)
        .max_subscribers(TELEMETRY_MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(TELEMETRY_BUFFER_SAMPLES)
        .history_size(TELEMETRY_HISTORY_SAMPLES)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .open_or_create()?)
}

type CommandFactory = ReqRespFactory<ipc::Service, CommandRequest, (), CommandResponse, ()>;

fn command_factory_builder(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<
    iceoryx2::service::builder::request_response::Builder<
        CommandRequest,
        (),
        CommandResponse,
        (),
        ipc::Service,
    >,
    CreateFailure,
> {
    Ok(node
        .service_builder(&service_name(service)?)
        .request_response::<CommandRequest, CommandResponse>()
        .max_servers(1)
        .max_clients(COMMAND_MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_active_requests_per_client(COMMAND_MAX_ACTIVE_PER_CLIENT)
        .max_response_buffer_size(2)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true))
}

fn create_error(
    service: &Arc<str>,
    role: &'static str,
) -> impl FnOnce(CreateFailure) -> CreateError {
    let service = service.clone();
    move |source| CreateError {
        service,
        role,
        source,
    }
}

fn checked_service(
    instance: &str,
    name: fn(&str) -> String,
    role: &'static str,
) -> Result<Arc<str>, CreateError> {
    let service: Arc<str> = name(instance).into();
    check_instance(instance).map_err(|e| CreateError {
        service: service.clone(),
        role,
        source: e.into(),
    })?;
    Ok(service)
}

/// The daemon's end of the telemetry service: publishes one sample a tick.
///
/// [`TelemetryPublisher::publish`] takes no lock and never waits for a
/// subscriber, but allocates (see the crate docs): a real-time loop should
/// publish through a thread of its own.
#[derive(Debug)]
pub struct TelemetryPublisher {
    // Declared first so that it is dropped before its service and node.
    publisher: Publisher<ipc::Service, TelemetrySample, ()>,
    _factory: PubSubFactory<ipc::Service, TelemetrySample, ()>,
    _node: Node<ipc::Service>,
    service: Arc<str>,
}

impl TelemetryPublisher {
    /// Opens or creates `bbr/<instance>/telemetry` in the global iceoryx2
    /// configuration and becomes its publisher.
    ///
    /// # Errors
    /// An invalid instance name, iceoryx2 failures, or a publisher already
    /// there (another daemon on this instance, alive or not yet cleaned up).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        Self::create_with_config(instance, global_config())
    }

    /// As [`TelemetryPublisher::create`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`TelemetryPublisher::create`].
    pub fn create_with_config(instance: &str, config: &Config) -> Result<Self, CreateError> {
        const ROLE: &str = "the telemetry publisher";
        let service = checked_service(instance, telemetry_service, ROLE)?;
        let err = || create_error(&service, ROLE);
        let node = create_node(config, "bbr-telemetry-publisher").map_err(err())?;
        let factory = telemetry_factory(&node, &service).map_err(err())?;
        let publisher = factory
            .publisher_builder()
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err()(e.into()))?;
        Ok(Self {
            publisher,
            _factory: factory,
            _node: node,
            service,
        })
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Publishes a copy of `sample` to every subscriber (loan a chunk of
    /// shared memory, write, send). Non-blocking; one small allocation and
    /// free per call (iceoryx2's), more when a subscriber has just joined.
    ///
    /// # Errors
    /// No chunk to loan, or delivery failed.
    pub fn publish(&mut self, sample: &TelemetrySample) -> Result<(), PublishError> {
        let fail = |source: PublishFailure| PublishError {
            service: self.service.clone(),
            source,
        };
        let chunk = self.publisher.loan_uninit().map_err(|e| fail(e.into()))?;
        chunk
            .write_payload(*sample)
            .send()
            .map_err(|e| fail(e.into()))?;
        Ok(())
    }
}

/// A tool's end of the telemetry service.
#[derive(Debug)]
pub struct TelemetrySubscriber {
    subscriber: Subscriber<ipc::Service, TelemetrySample, ()>,
    _factory: PubSubFactory<ipc::Service, TelemetrySample, ()>,
    _node: Node<ipc::Service>,
    service: Arc<str>,
}

impl TelemetrySubscriber {
    /// Opens or creates `bbr/<instance>/telemetry` (so that it can start
    /// before the daemon) and subscribes with a queue of
    /// [`TELEMETRY_BUFFER_SAMPLES`].
    ///
    /// # Errors
    /// An invalid instance name, iceoryx2 failures, or
    /// [`TELEMETRY_MAX_SUBSCRIBERS`] already subscribed.
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        Self::create_with_config(instance, global_config())
    }

    /// As [`TelemetrySubscriber::create`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`TelemetrySubscriber::create`].
    pub fn create_with_config(instance: &str, config: &Config) -> Result<Self, CreateError> {
        const ROLE: &str = "a telemetry subscriber";
        let service = checked_service(instance, telemetry_service, ROLE)?;
        let err = || create_error(&service, ROLE);
        let node = create_node(config, "bbr-telemetry-subscriber").map_err(err())?;
        let factory = telemetry_factory(&node, &service).map_err(err())?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(TELEMETRY_BUFFER_SAMPLES)
            .create()
            .map_err(|e| err()(e.into()))?;
        Ok(Self {
            subscriber,
            _factory: factory,
            _node: node,
            service,
        })
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// The oldest sample not yet received, if any. Non-blocking.
    ///
    /// # Errors
    /// iceoryx2 could not connect to the publisher.
    pub fn receive(&self) -> Result<Option<TelemetrySample>, ReceiveError> {
        match self.subscriber.receive() {
            Ok(sample) => Ok(sample.map(|s| *s.payload())),
            Err(source) => Err(ReceiveError {
                service: self.service.clone(),
                source,
            }),
        }
    }
}

/// The daemon's end of the command service.
#[derive(Debug)]
pub struct CommandServer {
    server: Server<ipc::Service, CommandRequest, (), CommandResponse, ()>,
    _factory: CommandFactory,
    _node: Node<ipc::Service>,
    service: Arc<str>,
}

impl CommandServer {
    /// Opens or creates `bbr/<instance>/command` and becomes its server.
    ///
    /// # Errors
    /// An invalid instance name, iceoryx2 failures, or a server already
    /// there (another daemon on this instance).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        Self::create_with_config(instance, global_config())
    }

    /// As [`CommandServer::create`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`CommandServer::create`].
    pub fn create_with_config(instance: &str, config: &Config) -> Result<Self, CreateError> {
        const ROLE: &str = "the command server";
        let service = checked_service(instance, command_service, ROLE)?;
        let err = || create_error(&service, ROLE);
        let node = create_node(config, "bbr-command-server").map_err(err())?;
        let factory = command_factory_builder(&node, &service)
            .map_err(err())?
            .open_or_create()
            .map_err(|e| err()(e.into()))?;
        let server = factory
            .server_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err()(e.into()))?;
        Ok(Self {
            server,
            _factory: factory,
            _node: node,
            service,
        })
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// The next request, if any, with the handle to answer it. Non-blocking.
    /// A request whose client has gone is skipped.
    ///
    /// # Errors
    /// iceoryx2 could not connect to a client.
    pub fn receive(&self) -> Result<Option<IncomingCommand>, ReceiveError> {
        match self.server.receive() {
            Ok(request) => Ok(request.map(|request| IncomingCommand {
                request,
                service: self.service.clone(),
            })),
            Err(source) => Err(ReceiveError {
                service: self.service.clone(),
                source,
            }),
        }
    }
}

/// A received command awaiting its answer. Dropping it unanswered tells the
/// client that no answer will come.
#[derive(Debug)]
pub struct IncomingCommand {
    request: ActiveRequest<ipc::Service, CommandRequest, (), CommandResponse, ()>,
    service: Arc<str>,
}

impl IncomingCommand {
    /// The request as received.
    pub fn request(&self) -> &CommandRequest {
        self.request.payload()
    }

    /// The request, checked.
    ///
    /// # Errors
    /// It is not a valid command.
    pub fn command(&self) -> Result<Command, InvalidCommand> {
        self.request().decode()
    }

    /// Whether the client still waits for the answer.
    pub fn is_connected(&self) -> bool {
        self.request.is_connected()
    }

    /// Answers.
    ///
    /// # Errors
    /// No chunk to loan, or delivery failed.
    pub fn respond(self, response: &CommandResponse) -> Result<(), RespondError> {
        let fail = |source: PublishFailure| RespondError {
            service: self.service.clone(),
            source,
        };
        let chunk = self.request.loan_uninit().map_err(|e| fail(e.into()))?;
        chunk
            .write_payload(*response)
            .send()
            .map_err(|e| fail(e.into()))?;
        Ok(())
    }
}

/// A tool's end of the command service (`bbr cmd`).
#[derive(Debug)]
pub struct CommandClient {
    client: Client<ipc::Service, CommandRequest, (), CommandResponse, ()>,
    _factory: CommandFactory,
    _node: Node<ipc::Service>,
    service: Arc<str>,
}

impl CommandClient {
    /// Opens `bbr/<instance>/command` (it must exist: a daemon created it)
    /// and becomes a client.
    ///
    /// # Errors
    /// An invalid instance name, no such service (no daemon), or iceoryx2
    /// failures.
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        Self::create_with_config(instance, global_config())
    }

    /// As [`CommandClient::create`], in the given iceoryx2 configuration.
    ///
    /// # Errors
    /// As [`CommandClient::create`].
    pub fn create_with_config(instance: &str, config: &Config) -> Result<Self, CreateError> {
        const ROLE: &str = "a command client";
        let service = checked_service(instance, command_service, ROLE)?;
        let err = || create_error(&service, ROLE);
        let node = create_node(config, "bbr-command-client").map_err(err())?;
        let factory = command_factory_builder(&node, &service)
            .map_err(err())?
            .open()
            .map_err(|e| err()(e.into()))?;
        let client = factory
            .client_builder()
            .create()
            .map_err(|e| err()(e.into()))?;
        Ok(Self {
            client,
            _factory: factory,
            _node: node,
            service,
        })
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Sends a command; the answer is awaited with
    /// [`PendingReply::wait_response`].
    ///
    /// # Errors
    /// The command is not valid, it could not be sent, or no server
    /// received it.
    pub fn send(&self, command: &Command) -> Result<PendingReply, CommandError> {
        self.send_request(&CommandRequest::encode(command)?)
    }

    /// Sends a request as it is, unchecked (for tests of the server side,
    /// and tools that build requests themselves).
    ///
    /// # Errors
    /// It could not be sent, or no server received it.
    pub fn send_request(&self, request: &CommandRequest) -> Result<PendingReply, CommandError> {
        let request = *request;
        let send_error = |source| CommandError::Send {
            service: self.service.clone(),
            source,
        };
        let chunk = self
            .client
            .loan_uninit()
            .map_err(|e| send_error(e.into()))?;
        let pending = chunk.write_payload(request).send().map_err(send_error)?;
        if pending.number_of_server_connections() == 0 {
            return Err(CommandError::NoServer {
                service: self.service.clone(),
            });
        }
        Ok(PendingReply {
            pending,
            service: self.service.clone(),
        })
    }

    /// Sends a command and waits up to `timeout` for its answer.
    ///
    /// # Errors
    /// As [`CommandClient::send`] and [`PendingReply::wait_response`].
    pub fn request(
        &self,
        command: &Command,
        timeout: Duration,
    ) -> Result<CommandResponse, CommandError> {
        self.send(command)?.wait_response(timeout)
    }
}

/// A sent command awaiting its answer.
#[derive(Debug)]
pub struct PendingReply {
    pending: PendingResponse<ipc::Service, CommandRequest, (), CommandResponse, ()>,
    service: Arc<str>,
}

impl PendingReply {
    /// Waits up to `timeout` for the answer, polling every millisecond.
    ///
    /// # Errors
    /// No answer in time, the server went away without answering, or
    /// receiving failed.
    pub fn wait_response(&self, timeout: Duration) -> Result<CommandResponse, CommandError> {
        let start = Instant::now();
        loop {
            match self.pending.receive() {
                Ok(Some(response)) => return Ok(*response.payload()),
                Ok(None) => {}
                Err(source) => {
                    return Err(CommandError::Receive(ReceiveError {
                        service: self.service.clone(),
                        source,
                    }));
                }
            }
            if !self.pending.is_connected() {
                // An answer may have arrived between the two calls.
                if let Ok(Some(response)) = self.pending.receive() {
                    return Ok(*response.payload());
                }
                return Err(CommandError::Disconnected {
                    service: self.service.clone(),
                });
            }
            if start.elapsed() >= timeout {
                return Err(CommandError::Timeout {
                    service: self.service.clone(),
                    timeout_ms: timeout.as_millis(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
