//! The typed ports of a run: [`Publisher`] and [`Subscriber`] of one topic, and the two ends of a
//! node's doorbell, [`Doorbell`] (the node's listener) and [`Ringer`] (a producer's notifier).
//!
//! Every port is made by [`super::Transport`]; these types only send, receive, ring and wait, and
//! name the service or node in their errors.
use super::error::IoError;
use super::service::Svc;
use aeroloop_schemas::{NodeRole, Sample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::EventId;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// A typed publisher of one topic (one per topic and source node).
pub struct Publisher<T: Sample + ZeroCopySend + 'static> {
    pub(super) port: IoxPublisher<Svc, T, ()>,
    pub(super) service: String,
}

impl<T: Sample + ZeroCopySend + 'static> Publisher<T> {
    /// Sends a copy of `sample`; returns the number of subscribers reached.
    pub fn send(&self, sample: &T) -> Result<usize, IoError> {
        self.port
            .send_copy(*sample)
            .map_err(|source| IoError::Send {
                service: self.service.clone(),
                source,
            })
    }

    /// Connects to subscribers created since the last call (connections are made lazily).
    pub fn update_connections(&self) -> Result<(), IoError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.port
            .update_connections()
            .map_err(|source| IoError::Connect {
                service: self.service.clone(),
                source,
            })
    }
}

/// A typed subscriber of one topic.
pub struct Subscriber<T: Sample + ZeroCopySend + 'static> {
    pub(super) port: IoxSubscriber<Svc, T, ()>,
    pub(super) service: String,
}

impl<T: Sample + ZeroCopySend + 'static> Subscriber<T> {
    /// Whether a sample is pending, without taking it (a connection failure counts as one: the
    /// next [`Subscriber::receive`] reports it).
    #[must_use]
    pub fn has_pending(&self) -> bool {
        self.port.has_samples().unwrap_or(true)
    }

    /// Takes the oldest pending sample, if any.
    pub fn receive(&self) -> Result<Option<T>, IoError> {
        match self.port.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(source) => Err(IoError::Receive {
                service: self.service.clone(),
                source,
            }),
        }
    }
}

/// The listening end of a node's doorbell.
pub struct Doorbell {
    pub(super) port: Listener<Svc>,
    pub(super) node: NodeRole,
}

impl Doorbell {
    /// Takes every pending ring without blocking (for a node that spins on its doorbell).
    pub fn try_wait(&self) -> Result<Rings, IoError> {
        let mut rings = Rings::default();
        self.port
            .try_wait(|e| rings.add(e.id, e.count))
            .map(|_| rings)
            .map_err(|source| IoError::Wait {
                node: self.node.name(),
                source,
            })
    }

    /// Blocks (in the kernel, on the semaphore's futex) until rung or interrupted by a signal;
    /// drains every pending ring. Returns the rings seen, by kind (none when a signal interrupted
    /// the wait, or when the semaphore's count outlived the ring it stood for).
    ///
    /// There is deliberately no timed wait: iceoryx2 0.10 implements the semaphore's timed wait
    /// on the monotonic clock as a yield-and-sleep poll, which is neither blocking nor fast. Bounded
    /// waiting comes from an [`Alarm`] ringing the doorbell instead.
    pub fn wait(&self) -> Result<Rings, IoError> {
        let mut rings = Rings::default();
        let seen = self.port.blocking_wait(|e| rings.add(e.id, e.count));
        match seen {
            Ok(_) => Ok(rings),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(rings),
            Err(source) => Err(IoError::Wait {
                node: self.node.name(),
                source,
            }),
        }
    }
}

/// Why a doorbell rings: the event ids of a doorbell service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ring {
    /// It is the node's turn: the node before it in the frame's chain is done, or the scheduler
    /// has work for it.
    Turn,
    /// The node's own alarm: look at signals and the watchdog; nothing is owed.
    Alarm,
    /// Real time: the node's deadline in the current frame has passed (from the scheduler).
    Deadline,
}

impl Ring {
    fn event_id(self) -> EventId {
        EventId::new(match self {
            Ring::Turn => 0,
            Ring::Alarm => 1,
            Ring::Deadline => 2,
        })
    }
}

/// What woke a doorbell wait, counted by kind (both 0 after a signal or a spurious wake).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rings {
    /// Turns given since the last wait.
    pub turns: u64,
    /// Alarm rings since the last wait.
    pub alarms: u64,
    /// Deadline rings since the last wait.
    pub deadlines: u64,
    /// Nodes that rang this doorbell and died, since the last wait: iceoryx2 says so when their
    /// ports are removed ([`PEER_GONE`], the service's notifier-dead event) — a survivor learns
    /// of a death at once, without waiting for a heartbeat that will not come.
    pub peers_gone: u64,
}

/// The event id iceoryx2 sends a doorbell's listener when one of its ringers' nodes died and was
/// cleaned up (the doorbell service's `notifier_dead_event`).
pub(super) const PEER_GONE: usize = 3;

impl Rings {
    fn add(&mut self, id: EventId, count: u64) {
        if id == Ring::Alarm.event_id() {
            self.alarms += count;
        } else if id == Ring::Deadline.event_id() {
            self.deadlines += count;
        } else if id == EventId::new(PEER_GONE) {
            self.peers_gone += count;
        } else {
            self.turns += count;
        }
    }

    /// Whether anything rang.
    #[must_use]
    pub fn any(&self) -> bool {
        self.turns + self.alarms + self.deadlines + self.peers_gone > 0
    }
}

/// The ringing end of another node's doorbell.
pub struct Ringer {
    pub(super) port: Notifier<Svc>,
    pub(super) node: NodeRole,
}

impl Ringer {
    /// Rings the doorbell: it is the target's turn (the previous node of the frame's chain is
    /// done, or the scheduler has work for it).
    pub fn ring(&self) -> Result<(), IoError> {
        self.ring_as(Ring::Turn)
    }

    /// Rings the doorbell as `kind`.
    pub fn ring_as(&self, kind: Ring) -> Result<(), IoError> {
        self.port
            .notify_with_custom_event_id(kind.event_id())
            .map(|_| ())
            .map_err(|source| IoError::Ring {
                node: self.node.name(),
                source,
            })
    }

    /// The node whose doorbell this rings.
    #[must_use]
    pub fn target(&self) -> NodeRole {
        self.node
    }
}
