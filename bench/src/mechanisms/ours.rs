//! aeroloop's own hop: `aeroloop_runtime::transport`'s typed [`Publisher`] and [`Subscriber`] of a
//! real schema sample, and the consumer's [`Doorbell`] rung by the producer's [`Ringer`] — what a
//! node shell does per hop (publish a copy of the sample, ring; wait, drain).
//!
//! A run has one service per data topic with one publisher, so each hop is its own run (`<run>-h<h>`,
//! its own prefix and root): participant `i` publishes on hop `i`'s run and listens on hop
//! `i − 1`'s. That way both ends of the ping-pong carry the same sample, the payload of the raw
//! iceoryx2 rows it is compared with.
use super::{Link, LinkError, Payload, Pending, RingSpec, SampleKind};
use aeroloop_runtime::transport::{
    quiet_iceoryx2, Doorbell, Publisher, Ringer, RunId, Subscriber, Transport, TransportBuilder,
};
use aeroloop_schemas::{
    ActuatorCommand, Estimate, NodeRole, Sample, Sensors, SurfacePositions, Tick,
};
use iceoryx2::prelude::ZeroCopySend;

/// Every hop's doorbell belongs to this role (each hop's run has exactly one).
const CONSUMER: NodeRole = NodeRole::Estimator;
/// The source every hop's samples name.
const PRODUCER: NodeRole = NodeRole::Plant;

/// The run id of hop `h` of the measurement `run`.
pub(crate) fn hop_run(run: &str, h: usize) -> String {
    format!("{run}-h{h}")
}

struct OursLink<T: Sample + ZeroCopySend + 'static> {
    publisher: Publisher<T>,
    ringer: Ringer,
    subscriber: Subscriber<T>,
    doorbell: Doorbell,
    // Declared last: ports drop before their nodes.
    _transports: [Transport; 2],
}

fn transport_err(
    what: &str,
) -> impl FnOnce(aeroloop_runtime::transport::TransportError) -> LinkError {
    let what = what.to_string();
    move |e| LinkError::Transport {
        what,
        source: Box::new(e),
    }
}

fn io_err(what: &str) -> impl FnOnce(aeroloop_runtime::transport::IoError) -> LinkError {
    let what = what.to_string();
    move |e| LinkError::Transport {
        what,
        source: Box::new(e),
    }
}

/// Makes participant `spec.index`'s ports for the sample of `spec.payload`.
pub(super) fn prepare(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    match spec.payload {
        Payload::Sample(SampleKind::Tick) => prepare_typed::<Tick>(spec),
        Payload::Sample(SampleKind::Sensors) => prepare_typed::<Sensors>(spec),
        Payload::Sample(SampleKind::Estimate) => prepare_typed::<Estimate>(spec),
        Payload::Sample(SampleKind::ActuatorCommand) => prepare_typed::<ActuatorCommand>(spec),
        Payload::Sample(SampleKind::SurfacePositions) => prepare_typed::<SurfacePositions>(spec),
        Payload::Bytes(_) => Err(LinkError::Unsupported(
            "aeroloop's transport carries only the schemas' samples".into(),
        )),
    }
}

fn prepare_typed<T: Sample + ZeroCopySend + 'static>(
    spec: &RingSpec,
) -> Result<Box<dyn Pending>, LinkError> {
    quiet_iceoryx2();
    let k = spec.participants;
    let me = spec.index;
    let attach = |h: usize| -> Result<Transport, LinkError> {
        let id = hop_run(&spec.run, h);
        let run = RunId::new(&id).map_err(|e| LinkError::Transport {
            what: format!("run id {id}"),
            source: Box::new(e),
        })?;
        TransportBuilder::new(run, &format!("p{me}"))
            .create()
            .map_err(transport_err("attach"))
    };
    let inbound = attach((me + k - 1) % k)?;
    let subscriber = inbound
        .subscriber::<T>(PRODUCER)
        .map_err(transport_err("subscriber"))?;
    let doorbell = inbound
        .doorbell(CONSUMER)
        .map_err(transport_err("doorbell"))?;
    let outbound = attach(me)?;
    let publisher = outbound
        .publisher::<T>(PRODUCER)
        .map_err(transport_err("publisher"))?;
    let ringer = outbound.ringer(CONSUMER).map_err(transport_err("ringer"))?;
    Ok(Box::new(OursLink {
        publisher,
        ringer,
        subscriber,
        doorbell,
        _transports: [inbound, outbound],
    }))
}

impl<T: Sample + ZeroCopySend + 'static> Pending for OursLink<T> {
    fn address(&self) -> String {
        "-".into()
    }

    fn connect(self: Box<Self>, _next: &str) -> Result<Box<dyn Link>, LinkError> {
        self.publisher
            .update_connections()
            .map_err(io_err("connect"))?;
        Ok(self)
    }
}

impl<T: Sample + ZeroCopySend + 'static> Link for OursLink<T> {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        // The producer writes its sample (blank, then stamped), the transport copies it into
        // the loan, the consumer's doorbell rings.
        let mut sample = T::blank(PRODUCER);
        sample.header_mut().seq = seq;
        self.publisher.send(&sample).map_err(io_err("send"))?;
        self.ringer.ring().map_err(io_err("ring"))
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        loop {
            self.doorbell.wait().map_err(io_err("wait"))?;
            if let Some(sample) = self.subscriber.receive().map_err(io_err("receive"))? {
                return Ok(sample.header().seq);
            }
        }
    }
}
