//! The errors of the shared-memory ports, one type per operation, each
//! naming its service. The service name is an `Arc<str>` made at creation,
//! so that building an error on the loop's path does not allocate.
//!
//! Following the usual convention, an error's message does not repeat its
//! source's: print the chain (`{:#}` of an `anyhow::Error`) to see both.
//! The innermost messages are iceoryx2's (e.g.
//! `RequestResponseOpenError::DoesNotExist`).

use std::sync::Arc;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, ReceiveError as IoxReceiveError, SendError};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;

use crate::command::InvalidCommand;

/// An instance name that cannot be part of a service name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid instance name {name:?}: use 1 to 64 characters among letters, digits, '-', '_' and '.'"
)]
pub struct InvalidInstance {
    /// The name given.
    pub name: String,
}

/// Why a node, a service or a port could not be created.
#[derive(Debug, thiserror::Error)]
pub enum CreateFailure {
    /// The instance name is not valid.
    #[error("{0}")]
    Instance(InvalidInstance),
    /// iceoryx2 refused the service name.
    #[error("invalid service name: {0}")]
    ServiceName(ServiceNameError),
    /// The root directory of the shared-memory files is not this user's
    /// alone (see `bbr_telemetry::access`).
    #[error("{0}")]
    Access(crate::access::AccessError),
    /// The node could not be created.
    #[error("node: {0}")]
    Node(NodeCreationFailure),
    /// The publish-subscribe service could not be opened or created.
    #[error("publish-subscribe service: {0}")]
    PublishSubscribe(PublishSubscribeOpenOrCreateError),
    /// The publisher could not be created (a second daemon on the same
    /// instance, or the stale publisher of a crashed one).
    #[error("publisher: {0}")]
    Publisher(PublisherCreateError),
    /// The subscriber could not be created.
    #[error("subscriber: {0}")]
    Subscriber(SubscriberCreateError),
    /// The request-response service could not be opened or created.
    #[error("request-response service: {0}")]
    RequestResponse(RequestResponseOpenOrCreateError),
    /// The request-response service does not exist (no daemon) or could not be opened.
    #[error("request-response service: {0}")]
    RequestResponseOpen(RequestResponseOpenError),
    /// The server could not be created (a second daemon on the same
    /// instance, or the stale server of a crashed one).
    #[error("server: {0}")]
    Server(ServerCreateError),
    /// The client could not be created.
    #[error("client: {0}")]
    Client(ClientCreateError),
}

/// A port of a service could not be created.
#[derive(Debug, thiserror::Error)]
#[error("cannot set up {role} on service {service}")]
pub struct CreateError {
    /// The service.
    pub service: Arc<str>,
    /// Which end (`telemetry publisher`, `command client`, …).
    pub role: &'static str,
    /// Why.
    #[source]
    pub source: CreateFailure,
}

impl CreateError {
    /// Whether the service does not exist (for a client: no daemon has
    /// created it, so none is running on that instance).
    pub fn is_missing_service(&self) -> bool {
        matches!(
            self.source,
            CreateFailure::RequestResponseOpen(RequestResponseOpenError::DoesNotExist)
        )
    }

    /// Whether the service's one publisher or one server is already there:
    /// another daemon runs on this instance.
    pub fn is_taken(&self) -> bool {
        matches!(
            self.source,
            CreateFailure::Publisher(PublisherCreateError::ExceedsMaxSupportedPublishers)
                | CreateFailure::Server(ServerCreateError::ExceedsMaxSupportedServers)
        )
    }
}

/// Why a sample could not be published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PublishFailure {
    /// No shared-memory chunk to write into.
    #[error("loan: {0}")]
    Loan(LoanError),
    /// The chunk could not be delivered.
    #[error("send: {0}")]
    Send(SendError),
}

/// A telemetry sample could not be published.
#[derive(Debug, Clone, thiserror::Error)]
#[error("cannot publish on service {service}")]
pub struct PublishError {
    /// The service.
    pub service: Arc<str>,
    /// Why.
    #[source]
    pub source: PublishFailure,
}

/// A sample or a request could not be received.
#[derive(Debug, Clone, thiserror::Error)]
#[error("cannot receive on service {service}")]
pub struct ReceiveError {
    /// The service.
    pub service: Arc<str>,
    /// Why.
    #[source]
    pub source: IoxReceiveError,
}

/// A response could not be sent.
#[derive(Debug, Clone, thiserror::Error)]
#[error("cannot answer on service {service}")]
pub struct RespondError {
    /// The service.
    pub service: Arc<str>,
    /// Why.
    #[source]
    pub source: PublishFailure,
}

/// A command could not be sent or got no answer.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// The command is not valid.
    #[error(transparent)]
    Invalid(#[from] InvalidCommand),
    /// The request could not be sent.
    #[error("cannot send the command on service {service}")]
    Send {
        /// The service.
        service: Arc<str>,
        /// Why.
        #[source]
        source: RequestSendError,
    },
    /// No daemon serves the service.
    #[error("no daemon answers on service {service} (is `bbr run` running with this instance?)")]
    NoServer {
        /// The service.
        service: Arc<str>,
    },
    /// The answer could not be received.
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// The daemon went away before answering.
    #[error("the daemon on service {service} went away before answering")]
    Disconnected {
        /// The service.
        service: Arc<str>,
    },
    /// No answer within the timeout.
    #[error("no answer on service {service} within {timeout_ms} ms")]
    Timeout {
        /// The service.
        service: Arc<str>,
        /// The timeout \[ms\].
        timeout_ms: u128,
    },
}

/// The iceoryx2 nodes could not be listed to look for stale resources.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cannot list the iceoryx2 nodes: {0}")]
pub struct CleanupError(pub NodeListFailure);

impl From<NodeListFailure> for CleanupError {
    fn from(e: NodeListFailure) -> Self {
        CleanupError(e)
    }
}

/// `From` for the variants of a leaf error enum (whose messages include the
/// wrapped error, so it is not their `source`).
macro_rules! leaf_from {
    ($enum:ident { $($variant:ident($t:ty)),+ $(,)? }) => {$(
        impl From<$t> for $enum {
            fn from(e: $t) -> Self {
                $enum::$variant(e)
            }
        }
    )+};
}

leaf_from!(CreateFailure {
    Instance(InvalidInstance),
    ServiceName(ServiceNameError),
    Node(NodeCreationFailure),
    PublishSubscribe(PublishSubscribeOpenOrCreateError),
    Publisher(PublisherCreateError),
    Subscriber(SubscriberCreateError),
    RequestResponse(RequestResponseOpenOrCreateError),
    RequestResponseOpen(RequestResponseOpenError),
    Server(ServerCreateError),
    Client(ClientCreateError),
});

leaf_from!(PublishFailure {
    Loan(LoanError),
    Send(SendError),
});
