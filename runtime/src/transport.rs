//! Transport: typed iceoryx2 publishers, subscribers and doorbells for one run.
//!
//! Every port of a run is built here, through [`Transport`], so that every service gets the same
//! quality of service and every service name carries the run id (`aeroloop/<run id>/<topic>`).
//! Each run also gets its own iceoryx2 file prefix and root directory, so two runs (two tests) on one
//! machine share nothing and a run's leftovers can be found and removed ([`cleanup_run`]).
//!
//! Wake-ups go through one **doorbell** per node: an event service the node listens on, rung by every
//! producer whose output it consumes. The node blocks on its doorbell, then drains all its
//! subscribers. We use iceoryx2's semaphore-based counting event ([`FastIpc`]): it has no file
//! descriptor, so it cannot join a WaitSet, but a single doorbell needs none, and it halves the
//! default event's wake cost on one core (see `IOX2_NOTES.md`).
use aeroloop_schemas::{NodeRole, Sample, Topic};
use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::{
    CallbackProgression, FileName, NodeName, Path, SemanticString, ServiceName,
};
use iceoryx2::signal_handling_mode::SignalHandlingMode;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::path::PathBuf;
use std::time::Duration;

/// iceoryx2's inter-process service with the semaphore-based counting event as its event
/// mechanism (everything else as `iceoryx2::service::ipc::Service`).
#[derive(Debug, Clone)]
pub struct FastIpc {}

mod fast_ipc {
    use super::FastIpc;
    use core::fmt::Debug;
    use iceoryx2::service::internal::ServiceInternal;
    use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
    use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
    use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
    use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
    use iceoryx2_cal::*;

    impl iceoryx2::service::Service for FastIpc {
        type StaticStorage = static_storage::recommended::Ipc;
        type ConfigSerializer = serialize::recommended::Recommended;
        type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::PersistentIpc<T>;
        type Bag = bag::recommended::Recommended;
        type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<T>;
        type ServiceNameHasher = hash::recommended::Recommended;
        type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
        type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
        type Connection = zero_copy_connection::recommended::Ipc;
        type Event = event::SemaphoreShmCountingBitSet;
        type Monitoring = monitoring::recommended::Ipc;
        type Reactor = reactor::recommended::Ipc;
        type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
            arc_sync_policy::single_threaded::SingleThreaded<T>;
        type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<KeyType>;
        type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
        type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    }

    impl ServiceInternal<FastIpc> for FastIpc {}
}

/// The service variant every aeroloop port uses.
pub type Svc = FastIpc;

/// Samples a subscriber buffers. In lockstep a producer publishes at most one sample per topic per
/// tick and the barrier keeps consumers within one tick, so nothing is ever overwritten; the slack
/// is for rate groups and future link delays.
pub const SUBSCRIBER_BUFFER: usize = 16;

/// A run id: names the run's services and files. Lowercase letters, digits and '-', 1..=24 bytes.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

/// A run id that breaks the rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("run id {0:?} is invalid: use 1 to 24 of a-z, 0-9 and '-'")]
pub struct RunIdError(pub String);

impl RunId {
    /// Checks and wraps a run id.
    pub fn new(id: &str) -> Result<Self, RunIdError> {
        let ok = !id.is_empty()
            && id.len() <= 24
            && id
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
        if ok {
            Ok(RunId(id.to_string()))
        } else {
            Err(RunIdError(id.to_string()))
        }
    }

    /// A fresh run id from the process id and the wall clock.
    #[must_use]
    pub fn generate() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let mixed = (nanos as u64) ^ (u64::from(std::process::id()) << 40);
        RunId(format!("r{:x}", mixed & 0xffff_ffff_ffff))
    }

    /// The id as text.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run (every shared-memory file of the run starts with it).
    #[must_use]
    pub fn file_prefix(&self) -> String {
        format!("al_{}_", self.0)
    }

    /// The iceoryx2 root directory of this run (node and service descriptions, sockets).
    #[must_use]
    pub fn root_dir(&self) -> PathBuf {
        PathBuf::from(format!("/tmp/iceoryx2/aeroloop/{}/", self.0))
    }
}

impl core::fmt::Display for RunId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Why a transport or one of its ports could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The iceoryx2 configuration for the run could not be formed.
    #[error("iceoryx2 configuration for run {run}: {reason}")]
    Config {
        /// Run id.
        run: String,
        /// What was wrong.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("creating iceoryx2 node {node}: {reason}")]
    Node {
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A service could not be opened or created.
    #[error("opening service {service}: {reason}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A port (publisher, subscriber, notifier, listener) could not be created.
    #[error("creating {port} on {service}: {reason}")]
    Port {
        /// Kind of port.
        port: &'static str,
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// Why a sample could not be sent or received, or a doorbell not rung or waited on.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Sending failed.
    #[error("sending on {service}: {reason}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Receiving failed.
    #[error("receiving on {service}: {reason}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Ringing or waiting on a doorbell failed.
    #[error("doorbell of {node}: {reason}")]
    Doorbell {
        /// Node whose doorbell it is.
        node: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// Maps an iceoryx2 port-creation error of `port` on `service` to a [`TransportError::Port`].
fn port_error<'s, E: core::fmt::Debug>(
    port: &'static str,
    service: &'s str,
) -> impl FnOnce(E) -> TransportError + 's {
    move |e| TransportError::Port {
        port,
        service: service.to_string(),
        reason: format!("{e:?}"),
    }
}

/// The iceoryx2 configuration of one run: its own prefix and root directory.
pub fn run_config(run: &RunId) -> Result<Config, TransportError> {
    let err = |reason: String| TransportError::Config {
        run: run.to_string(),
        reason,
    };
    let mut cfg = Config::default();
    cfg.global.prefix =
        FileName::new(run.file_prefix().as_bytes()).map_err(|e| err(format!("prefix: {e:?}")))?;
    let root = run.root_dir();
    let root = Path::new(root.to_string_lossy().as_bytes())
        .map_err(|e| err(format!("root path: {e:?}")))?;
    cfg.global.set_root_path(&root);
    Ok(cfg)
}

/// Quiets iceoryx2's own logging to errors (once per process, before the first node).
pub fn quiet_iceoryx2() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}

/// One process's attachment to a run: an iceoryx2 node and the builder of every port.
pub struct Transport {
    node: Node<Svc>,
    run: RunId,
    name: String,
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
}

impl TransportBuilder {
    /// A transport for `run`, with node name `name` (e.g. the role).
    #[must_use]
    pub fn new(run: RunId, name: &str) -> Self {
        TransportBuilder {
            run,
            name: name.to_string(),
        }
    }

    /// Creates the iceoryx2 node. iceoryx2's own signal handling is off: the shells handle
    /// SIGTERM/SIGINT themselves ([`crate::signals`]).
    pub fn create(self) -> Result<Transport, TransportError> {
        let cfg = run_config(&self.run)?;
        let err = |reason: String| TransportError::Node {
            node: self.name.clone(),
            reason,
        };
        let name = NodeName::new(&self.name).map_err(|e| err(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok(Transport {
            node,
            run: self.run,
            name: self.name,
        })
    }
}

/// A typed publisher of one topic (one per topic and source node).
pub struct Publisher<T: Sample + ZeroCopySend + 'static> {
    port: IoxPublisher<Svc, T, ()>,
    service: String,
}

impl<T: Sample + ZeroCopySend + 'static> Publisher<T> {
    /// Sends a copy of `sample`; returns the number of subscribers reached.
    pub fn send(&self, sample: &T) -> Result<usize, IoError> {
        self.port.send_copy(*sample).map_err(|e| IoError::Send {
            service: self.service.clone(),
            reason: format!("{e:?}"),
        })
    }

    /// Connects to subscribers created since the last call (connections are made lazily).
    pub fn update_connections(&self) -> Result<(), IoError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.port.update_connections().map_err(|e| IoError::Send {
            service: self.service.clone(),
            reason: format!("{e:?}"),
        })
    }
}

/// A typed subscriber of one topic.
pub struct Subscriber<T: Sample + ZeroCopySend + 'static> {
    port: IoxSubscriber<Svc, T, ()>,
    service: String,
}

impl<T: Sample + ZeroCopySend + 'static> Subscriber<T> {
    /// Takes the oldest pending sample, if any.
    pub fn receive(&self) -> Result<Option<T>, IoError> {
        match self.port.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IoError::Receive {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            }),
        }
    }
}

/// The listening end of a node's doorbell.
pub struct Doorbell {
    port: Listener<Svc>,
    node: NodeRole,
}

impl Doorbell {
    /// Blocks (in the kernel, on the semaphore's futex) until rung or interrupted by a signal;
    /// drains every pending ring. Returns the rings seen (0 when a signal interrupted the wait).
    ///
    /// There is deliberately no timed wait: iceoryx2 0.10 implements the semaphore's timed wait
    /// on the monotonic clock as a yield-and-sleep poll, which is neither blocking nor fast. Bounded
    /// waiting comes from an [`Alarm`] ringing the doorbell instead.
    pub fn wait(&self) -> Result<u64, IoError> {
        match self.port.blocking_wait(|_| {}) {
            Ok(n) => Ok(n),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(0),
            Err(e) => Err(IoError::Doorbell {
                node: self.node.name(),
                reason: format!("{e:?}"),
            }),
        }
    }
}

/// Rings a node's doorbell every `period` from a thread of its own, so that a node blocked on its
/// doorbell looks at signals and its watchdog at least that often even when no producer rings.
/// Stops (and joins its thread) when dropped.
pub struct Alarm {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Alarm {
    /// Starts ringing `node`'s doorbell of `run` every `period`.
    pub fn start(run: &RunId, node: NodeRole, period: Duration) -> Result<Alarm, TransportError> {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (run, stop_flag) = (run.clone(), std::sync::Arc::clone(&stop));
        let thread_err = |reason: String| TransportError::Port {
            port: "alarm thread",
            service: node.name().to_string(),
            reason,
        };
        let thread = std::thread::Builder::new()
            .name(format!("{}-alarm", node.name()))
            .spawn(move || {
                // iceoryx2 ports are not Send: the thread makes its own node and notifier.
                let made = TransportBuilder::new(run, &format!("{}-alarm", node.name()))
                    .create()
                    .and_then(|t| t.ringer(node).map(|r| (t, r)));
                let (_transport, ringer) = match made {
                    Ok(x) => {
                        let _ = ready_tx.send(Ok(()));
                        x
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                while !stop_flag.load(Ordering::Relaxed) {
                    std::thread::sleep(period);
                    let _ = ringer.ring();
                }
            })
            .map_err(|e| thread_err(e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Alarm {
                stop,
                thread: Some(thread),
            }),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(thread_err("exited before it was ready".into())),
        }
    }
}

impl Drop for Alarm {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The ringing end of another node's doorbell.
pub struct Ringer {
    port: Notifier<Svc>,
    node: NodeRole,
}

impl Ringer {
    /// Rings the doorbell.
    pub fn ring(&self) -> Result<(), IoError> {
        self.port
            .notify()
            .map(|_| ())
            .map_err(|e| IoError::Doorbell {
                node: self.node.name(),
                reason: format!("{e:?}"),
            })
    }

    /// The node whose doorbell this rings.
    #[must_use]
    pub fn target(&self) -> NodeRole {
        self.node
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
        let err = |reason: String| TransportError::Service {
            service: service.clone(),
            reason,
        };
        let name = ServiceName::new(&service).map_err(|e| err(format!("{e:?}")))?;
        let factory = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .history_size(1)
            .max_publishers(1)
            .max_subscribers(8)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| err(format!("{e:?}")))?;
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
            .map_err(port_error("publisher", &service))?;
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
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(port_error("subscriber", &service))?;
        Ok(Subscriber { port, service })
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
        let err = |reason: String| TransportError::Service {
            service: service.clone(),
            reason,
        };
        let name = ServiceName::new(&service).map_err(|e| err(format!("{e:?}")))?;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .event_id_max_value(1)
            .max_notifiers(12)
            .max_listeners(2)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok((factory, service))
    }

    /// The listening end of `node`'s doorbell (owned by that node).
    pub fn doorbell(&self, node: NodeRole) -> Result<Doorbell, TransportError> {
        let (f, service) = self.doorbell_service(node)?;
        let port = f
            .listener_builder()
            .create()
            .map_err(port_error("listener", &service))?;
        Ok(Doorbell { port, node })
    }

    /// A ringer of `node`'s doorbell.
    pub fn ringer(&self, node: NodeRole) -> Result<Ringer, TransportError> {
        let (f, service) = self.doorbell_service(node)?;
        let port = f
            .notifier_builder()
            .create()
            .map_err(port_error("notifier", &service))?;
        Ok(Ringer { port, node })
    }
}

/// What [`cleanup_run`] removed.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead iceoryx2 nodes whose resources were removed.
    pub dead_nodes: usize,
    /// Files removed from `/dev/shm`.
    pub shm_files: usize,
    /// Whether the run's root directory was removed.
    pub root_dir_removed: bool,
}

/// Removes every iceoryx2 resource of `run`: dead nodes' stale resources first (the iceoryx2 way),
/// then whatever is left under the run's prefix in `/dev/shm` and the run's root directory. Call it
/// only when no process of the run is alive.
pub fn cleanup_run(run: &RunId) -> CleanupReport {
    let mut report = CleanupReport::default();
    if let Ok(cfg) = run_config(run) {
        let _ = Node::<Svc>::list(&cfg, |state| {
            if let NodeState::Dead(dead) = state {
                if dead.try_remove_stale_resources().is_ok() {
                    report.dead_nodes += 1;
                }
            }
            CallbackProgression::Continue
        });
    }
    let prefix = run.file_prefix();
    report.shm_files = remove_prefixed("/dev/shm", &prefix);
    report.root_dir_removed = std::fs::remove_dir_all(run.root_dir()).is_ok();
    report
}

fn remove_prefixed(dir: &str, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// Resources of `run` still present: `/dev/shm` files with its prefix and its root directory.
#[must_use]
pub fn leftovers(run: &RunId) -> Vec<PathBuf> {
    let prefix = run.file_prefix();
    let mut found: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect();
    if run.root_dir().exists() {
        found.push(run.root_dir());
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked() {
        assert!(RunId::new("t-42").is_ok());
        assert!(RunId::new("").is_err());
        assert!(RunId::new("Has Space").is_err());
        assert!(RunId::new(&"x".repeat(25)).is_err());
        assert!(RunId::new(RunId::generate().as_str()).is_ok());
    }
}
