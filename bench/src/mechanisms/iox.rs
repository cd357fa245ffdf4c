//! Raw iceoryx2: publish-subscribe of a `[u8]` slice, loaned and written in place, generic over
//! the service variant (`ipc::Service` or aeroloop's `FastIpc`) and over the wait: block on an
//! event listener the producer notifies after `send`, or busy-poll `receive`.
//!
//! Each hop `h` (participant `h` → `h + 1`) is its own publish-subscribe service, and each
//! participant owns one event service its predecessor notifies. Services live under the run's own
//! iceoryx2 prefix and root (`aeroloop_runtime::transport::run_config`), so concurrent benches
//! share nothing and `cleanup_run` removes what a measurement leaves.
//!
//! The event's id space is as small as a node's doorbell (ids 0 and 1): a listener's wait scans
//! a bitset of the whole id space, and iceoryx2's default of 256 ids cost about 1.5 µs more per
//! round trip on one core here (measured interleaved: 9.0 against 7.4 µs p50, 176-byte payload).
use super::{read_seq, Link, LinkError, Pending, RingSpec};
use aeroloop_runtime::transport::{run_config, RunId};
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{NodeName, ServiceName};
use iceoryx2::service::Service;
use iceoryx2::signal_handling_mode::SignalHandlingMode;

/// One participant's ports.
struct IoxLink<S: Service> {
    publisher: Publisher<S, [u8], ()>,
    subscriber: Subscriber<S, [u8], ()>,
    /// The wake-up: (notifier of the next participant, own listener); `None` spins.
    wake: Option<(Notifier<S>, Listener<S>)>,
    len: usize,
    // Declared last: ports drop before their node.
    _node: Node<S>,
}

fn name(s: &str) -> Result<ServiceName, LinkError> {
    ServiceName::new(s).map_err(LinkError::iox2(format!("service name {s}")))
}

/// Makes participant `spec.index`'s ports; `event` chooses the listener wait over spinning.
pub(super) fn prepare<S: Service + 'static>(
    spec: &RingSpec,
    event: bool,
) -> Result<Box<dyn Pending>, LinkError> {
    let run = RunId::new(&spec.run).map_err(|e| LinkError::Transport {
        what: "run id".into(),
        source: Box::new(e),
    })?;
    let cfg = run_config(&run).map_err(|e| LinkError::Transport {
        what: "run config".into(),
        source: Box::new(e),
    })?;
    let k = spec.participants;
    let me = spec.index;
    let len = spec.payload.size();
    let node_name = format!("p{me}");
    let node = NodeBuilder::new()
        .name(&NodeName::new(&node_name).map_err(LinkError::iox2("node name"))?)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(LinkError::iox2("node"))?;

    let hop = |h: usize| -> Result<_, LinkError> {
        let service = format!("bench/hop{h}");
        node.service_builder(&name(&service)?)
            .publish_subscribe::<[u8]>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(1)
            .history_size(0)
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(2)
            .open_or_create()
            .map_err(LinkError::iox2(service))
    };
    let inbound = hop((me + k - 1) % k)?;
    let subscriber = inbound
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(LinkError::iox2("subscriber"))?;
    let outbound = hop(me)?;
    let publisher = outbound
        .publisher_builder()
        .initial_max_slice_len(len)
        .create()
        .map_err(LinkError::iox2("publisher"))?;

    let wake = if event {
        let bell = |p: usize| -> Result<_, LinkError> {
            let service = format!("bench/wake{p}");
            node.service_builder(&name(&service)?)
                .event()
                .event_id_max_value(1)
                .max_notifiers(12)
                .max_listeners(2)
                .max_nodes(16)
                .open_or_create()
                .map_err(LinkError::iox2(service))
        };
        let listener = bell(me)?
            .listener_builder()
            .create()
            .map_err(LinkError::iox2("listener"))?;
        let notifier = bell((me + 1) % k)?
            .notifier_builder()
            .create()
            .map_err(LinkError::iox2("notifier"))?;
        Some((notifier, listener))
    } else {
        None
    };
    Ok(Box::new(IoxLink {
        publisher,
        subscriber,
        wake,
        len,
        _node: node,
    }))
}

impl<S: Service + 'static> Pending for IoxLink<S> {
    fn address(&self) -> String {
        "-".into()
    }

    fn connect(self: Box<Self>, _next: &str) -> Result<Box<dyn Link>, LinkError> {
        // Connections are made lazily; every port exists by now (all participants are ready).
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(LinkError::iox2("connect"))?;
        Ok(self)
    }
}

impl<S: Service> Link for IoxLink<S> {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        let sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(LinkError::iox2("loan"))?;
        // Written in place, in the shared memory the consumer reads: zero-copy.
        let fill = seq as u8;
        let mut sample = sample.write_from_fn(|_| fill);
        sample.payload_mut()[..8].copy_from_slice(&seq.to_le_bytes());
        sample.send().map_err(LinkError::iox2("send"))?;
        if let Some((notifier, _)) = &self.wake {
            notifier.notify().map_err(LinkError::iox2("notify"))?;
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        loop {
            if let Some((_, listener)) = &self.wake {
                // One notify per sample: wait first, then take it (a wake without a sample, a
                // signal or a stale count, waits again).
                match listener.blocking_wait(|_| {}) {
                    Ok(_) => {}
                    Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                    Err(e) => return Err(LinkError::iox2("wait")(e)),
                }
            }
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let got = sample.payload().len();
                    if got != self.len {
                        return Err(LinkError::Size {
                            expected: self.len,
                            got,
                        });
                    }
                    return read_seq(sample.payload());
                }
                Ok(None) if self.wake.is_none() => std::hint::spin_loop(),
                Ok(None) => {}
                Err(e) => return Err(LinkError::iox2("receive")(e)),
            }
        }
    }
}
