//! The errors of the transport, one enum per kind of operation: making ports
//! ([`TransportError`]) and using them ([`IoError`]). Each variant keeps iceoryx2's own error as its
//! `#[source]`, so a caller (or `anyhow`'s `{:#}`) sees the cause as iceoryx2 reported it, and the
//! message says which service or node it concerns.
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::RequestResponseOpenOrCreateError;
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;

/// Why a transport or one of its ports could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run's iceoryx2 file prefix or root directory is not a valid iceoryx2 name.
    #[error("iceoryx2 configuration for run {run}: invalid {what}")]
    Config {
        /// Run id.
        run: String,
        /// Which setting: "prefix" or "root path".
        what: &'static str,
        /// iceoryx2's reason.
        #[source]
        source: SemanticStringError,
    },
    /// The iceoryx2 node name is not valid.
    #[error("creating iceoryx2 node {node}: invalid name")]
    NodeName {
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        #[source]
        source: SemanticStringError,
    },
    /// The iceoryx2 node could not be created.
    #[error("creating iceoryx2 node {node}")]
    Node {
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        #[source]
        source: NodeCreationFailure,
    },
    /// A service name is not valid.
    #[error("opening service {service}: invalid name")]
    ServiceName {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ServiceNameError,
    },
    /// A publish-subscribe service could not be opened or created.
    #[error("opening service {service}")]
    PubSub {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An event (doorbell) service could not be opened or created.
    #[error("opening service {service}")]
    Event {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// A request-response service (the run's command channel) could not be opened or created.
    #[error("opening service {service}")]
    RequestResponse {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: RequestResponseOpenOrCreateError,
    },
    /// The command channel's server (the scheduler's end) could not be created.
    #[error("creating server on {service}")]
    Server {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ServerCreateError,
    },
    /// The command channel's client (an operator's end) could not be created.
    #[error("creating client on {service}")]
    Client {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ClientCreateError,
    },
    /// A publisher could not be created.
    #[error("creating publisher on {service}")]
    Publisher {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublisherCreateError,
    },
    /// An observer found no such service of the run (it never creates one).
    #[error("opening {service} to observe it")]
    Observe {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublishSubscribeOpenError,
    },
    /// An observer would take a subscriber slot the group may need.
    #[error("{service} has {taken} of its {max} subscriber slots taken: the last is kept for a restarted node, so no more observers of it")]
    ObserverRefused {
        /// Service name.
        service: String,
        /// Subscribers connected.
        taken: usize,
        /// The service's maximum.
        max: usize,
    },
    /// The run's services could not be listed.
    #[error("listing the services of run {run}: {reason}")]
    List {
        /// Run id.
        run: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A subscriber could not be created.
    #[error("creating subscriber on {service}")]
    Subscriber {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: SubscriberCreateError,
    },
    /// A doorbell's listener could not be created.
    #[error("creating listener on {service}")]
    Listener {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ListenerCreateError,
    },
    /// A doorbell's notifier could not be created.
    #[error("creating notifier on {service}")]
    Notifier {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: NotifierCreateError,
    },
    /// The alarm thread of a node could not be spawned.
    #[error("starting the alarm thread of {node}")]
    AlarmThread {
        /// Node whose doorbell the alarm rings.
        node: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The alarm thread ended before it was ready (it could not make its ports).
    #[error("the alarm thread of {node} exited before it was ready")]
    AlarmGone {
        /// Node whose doorbell the alarm rings.
        node: &'static str,
    },
}

/// Why a sample could not be sent or received, or a doorbell not rung or waited on.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Sending failed.
    #[error("sending on {service}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: SendError,
    },
    /// Connecting a publisher to new subscribers failed.
    #[error("updating the connections of {service}")]
    Connect {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ConnectionFailure,
    },
    /// Receiving failed.
    #[error("receiving on {service}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ReceiveError,
    },
    /// Ringing a doorbell failed.
    #[error("ringing the doorbell of {node}")]
    Ring {
        /// Node whose doorbell it is.
        node: &'static str,
        /// iceoryx2's reason.
        #[source]
        source: NotifierNotifyError,
    },
    /// Waiting on a doorbell failed.
    #[error("waiting on the doorbell of {node}")]
    Wait {
        /// Node whose doorbell it is.
        node: &'static str,
        /// iceoryx2's reason.
        #[source]
        source: ListenerWaitError,
    },
}
