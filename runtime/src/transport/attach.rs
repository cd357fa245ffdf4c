//! One process's attachment to a run ([`Transport`], made by [`TransportBuilder`]): an iceoryx2
//! node, and the one place every port of the run is built, so that every service gets the same
//! quality of service and a name that carries the run id (`aeroloop/<run id>/<topic>`).
use super::command::{CommandClient, CommandServer};
use super::error::TransportError;
use super::ports::{Doorbell, Publisher, Ringer, Subscriber, PEER_GONE};
use super::run::{run_config, RunId};
use super::service::{QueueDepth, Svc};
use aeroloop_schemas::{Event, NodeRole, Sample, Topic};
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::prelude::{EventId, NodeName, ServiceName};
use iceoryx2::signal_handling_mode::SignalHandlingMode;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Subscriber slots of a service an observer leaves free: the one a restarted node's successor
/// takes while the process it replaces is not yet cleaned up.
pub const OBSERVER_RESERVE: usize = 1;

/// Quiets iceoryx2's own logging to errors (once per process, before the first node).
pub fn quiet_iceoryx2() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}

/// The run's command channel's service: an [`Event`] each way.
type CommandFactory =
    iceoryx2::service::port_factory::request_response::PortFactory<Svc, Event, (), Event, ()>;

/// One process's attachment to a run: an iceoryx2 node and the builder of every port.
pub struct Transport {
    node: Node<Svc>,
    run: RunId,
    name: String,
    depth: QueueDepth,
}

impl core::fmt::Debug for Transport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Transport")
            .field("run", &self.run)
            .field("name", &self.name)
            .finish()
    }
}

/// Builds a [`Transport`].
#[derive(Debug, Clone)]
pub struct TransportBuilder {
    run: RunId,
    name: String,
    depth: QueueDepth,
}

impl TransportBuilder {
    /// A transport for `run`, with node name `name` (e.g. the role), and the default queue depths.
    #[must_use]
    pub fn new(run: RunId, name: &str) -> Self {
        TransportBuilder {
            run,
            name: name.to_string(),
            depth: QueueDepth::default(),
        }
    }

    /// The subscribers' queue depths; every process of a run must use the same.
    #[must_use]
    pub fn queue_depth(mut self, depth: QueueDepth) -> Self {
        self.depth = depth;
        self
    }

    /// Creates the iceoryx2 node. iceoryx2's own signal handling is off: the shells handle
    /// SIGTERM/SIGINT themselves ([`crate::process::signals`]).
    pub fn create(self) -> Result<Transport, TransportError> {
        let cfg = run_config(&self.run)?;
        let name = NodeName::new(&self.name).map_err(|source| TransportError::NodeName {
            node: self.name.clone(),
            source,
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|source| TransportError::Node {
                node: self.name.clone(),
                source,
            })?;
        Ok(Transport {
            node,
            run: self.run,
            name: self.name,
            depth: self.depth,
        })
    }
}

impl Transport {
    /// The run this transport belongs to.
    #[must_use]
    pub fn run(&self) -> &RunId {
        &self.run
    }

    /// The service name of `topic` (per-source topics carry the source's name).
    #[must_use]
    pub fn service_name(&self, topic: Topic, source: NodeRole) -> String {
        match topic.producer() {
            Some(_) => format!("aeroloop/{}/{}", self.run, topic.name()),
            None => format!("aeroloop/{}/{}/{}", self.run, topic.name(), source.name()),
        }
    }

    /// The one place every publish-subscribe service of a run is opened, with one set of QoS.
    fn pubsub<T: Sample + ZeroCopySend + 'static>(
        &self,
        source: NodeRole,
    ) -> Result<
        (
            iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>,
            String,
        ),
        TransportError,
    > {
        let service = self.service_name(T::TOPIC, source);
        let name = service_name(&service)?;
        let factory = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(self.depth.of(T::TOPIC))
            .history_size(1)
            .max_publishers(1)
            .max_subscribers(8)
            .max_nodes(16)
            .open_or_create()
            .map_err(|source| TransportError::PubSub {
                service: service.clone(),
                source,
            })?;
        Ok((factory, service))
    }

    /// A publisher of `T`'s topic, published by `source`.
    pub fn publisher<T: Sample + ZeroCopySend + 'static>(
        &self,
        source: NodeRole,
    ) -> Result<Publisher<T>, TransportError> {
        let (f, service) = self.pubsub::<T>(source)?;
        let port = f
            .publisher_builder()
            .create()
            .map_err(|source| TransportError::Publisher {
                service: service.clone(),
                source,
            })?;
        Ok(Publisher { port, service })
    }

    /// A subscriber of `T`'s topic as published by `source`.
    pub fn subscriber<T: Sample + ZeroCopySend + 'static>(
        &self,
        source: NodeRole,
    ) -> Result<Subscriber<T>, TransportError> {
        let (f, service) = self.pubsub::<T>(source)?;
        let port = f
            .subscriber_builder()
            .buffer_size(self.depth.of(T::TOPIC))
            .create()
            .map_err(|source| TransportError::Subscriber {
                service: service.clone(),
                source,
            })?;
        Ok(Subscriber { port, service })
    }

    /// A read-only subscriber of `T`'s topic as published by `source`, for a tool watching a
    /// running group (`aeroloop topic`, the live view): it opens the service the run made —
    /// never creates one, so a topic the run does not have is an error — with the deepest
    /// queue the service allows. The run's publishers overwrite its oldest samples when it falls
    /// behind (the services' safe overflow): it can never slow or block the loop, and what it
    /// missed shows as gaps in the samples' sequence numbers.
    pub fn observer<T: Sample + ZeroCopySend + 'static>(
        &self,
        source: NodeRole,
    ) -> Result<Subscriber<T>, TransportError> {
        let service = self.service_name(T::TOPIC, source);
        let name = service_name(&service)?;
        let factory = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .open()
            .map_err(|source| TransportError::Observe {
                service: service.clone(),
                source,
            })?;
        use iceoryx2::service::port_factory::PortFactory as _;
        // Never the slot a restarted node's successor needs: one stays free for it.
        let (taken, max) = (
            factory.dynamic_config().number_of_subscribers(),
            factory.static_config().max_subscribers(),
        );
        if taken + OBSERVER_RESERVE >= max {
            return Err(TransportError::ObserverRefused {
                service,
                taken,
                max,
            });
        }
        let depth = factory.static_config().subscriber_max_buffer_size().max(1);
        let port = factory
            .subscriber_builder()
            .buffer_size(depth)
            .create()
            .map_err(|source| TransportError::Subscriber {
                service: service.clone(),
                source,
            })?;
        Ok(Subscriber { port, service })
    }

    fn command_service(&self) -> Result<(CommandFactory, String), TransportError> {
        let service = format!("aeroloop/{}/command", self.run);
        let name = service_name(&service)?;
        let factory = self
            .node
            .service_builder(&name)
            .request_response::<Event, Event>()
            .max_servers(1)
            .max_clients(4)
            .max_nodes(16)
            .open_or_create()
            .map_err(|source| TransportError::RequestResponse {
                service: service.clone(),
                source,
            })?;
        Ok((factory, service))
    }

    /// The scheduler's end of the run's command channel ([`CommandServer`]).
    pub fn command_server(&self) -> Result<CommandServer, TransportError> {
        let (f, service) = self.command_service()?;
        let port = f
            .server_builder()
            .create()
            .map_err(|source| TransportError::Server {
                service: service.clone(),
                source,
            })?;
        Ok(CommandServer { port, service })
    }

    /// An operator's end of the run's command channel ([`CommandClient`]).
    pub fn command_client(&self) -> Result<CommandClient, TransportError> {
        let (f, service) = self.command_service()?;
        let port = f
            .client_builder()
            .create()
            .map_err(|source| TransportError::Client {
                service: service.clone(),
                source,
            })?;
        Ok(CommandClient { port, service })
    }

    fn doorbell_service(
        &self,
        node: NodeRole,
    ) -> Result<
        (
            iceoryx2::service::port_factory::event::PortFactory<Svc>,
            String,
        ),
        TransportError,
    > {
        let service = format!("aeroloop/{}/doorbell/{}", self.run, node.name());
        let name = service_name(&service)?;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .event_id_max_value(PEER_GONE)
            .notifier_dead_event(EventId::new(PEER_GONE))
            .max_notifiers(12)
            .max_listeners(2)
            .max_nodes(16)
            .open_or_create()
            .map_err(|source| TransportError::Event {
                service: service.clone(),
                source,
            })?;
        Ok((factory, service))
    }

    /// The listening end of `node`'s doorbell (owned by that node).
    pub fn doorbell(&self, node: NodeRole) -> Result<Doorbell, TransportError> {
        let (f, service) = self.doorbell_service(node)?;
        let port = f
            .listener_builder()
            .create()
            .map_err(|source| TransportError::Listener {
                service: service.clone(),
                source,
            })?;
        Ok(Doorbell { port, node })
    }

    /// A ringer of `node`'s doorbell.
    pub fn ringer(&self, node: NodeRole) -> Result<Ringer, TransportError> {
        let (f, service) = self.doorbell_service(node)?;
        let port = f
            .notifier_builder()
            .create()
            .map_err(|source| TransportError::Notifier {
                service: service.clone(),
                source,
            })?;
        Ok(Ringer { port, node })
    }
}

/// An iceoryx2 service name for `service`.
fn service_name(service: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(service).map_err(|source| TransportError::ServiceName {
        service: service.to_string(),
        source,
    })
}
