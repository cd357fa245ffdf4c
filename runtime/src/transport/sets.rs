//! Ports by data topic: a process's subscribers and publishers of the data topics, as
//! [`PerTopic`] containers that follow the schemas' table, with the walks every process needs —
//! drain every subscriber into a sink, publish every output, update every connection.
use super::attach::Transport;
use super::error::{IoError, TransportError};
use super::ports::{Publisher, Subscriber};
use aeroloop_schemas::{
    DataSample, Fill, Latest, NodeRole, Outputs, PerTopic, SampleSink, Slot, Topic, Visit,
};

/// Slots holding a subscriber of each data topic (`None`: not consumed).
#[derive(Debug, Clone, Copy, Default)]
pub struct Subscribing;

impl Slot for Subscribing {
    type Of<T: DataSample> = Option<Subscriber<T>>;
}

/// Slots holding a publisher of each data topic (`None`: not produced).
#[derive(Debug, Clone, Copy, Default)]
pub struct Publishing;

impl Slot for Publishing {
    type Of<T: DataSample> = Option<Publisher<T>>;
}

/// A subscriber of each data topic `wanted` names (each from the topic's producer).
pub fn subscribers(
    t: &Transport,
    wanted: impl Fn(Topic) -> bool,
) -> Result<PerTopic<Subscribing>, TransportError> {
    struct Make<'a, W> {
        t: &'a Transport,
        wanted: W,
    }
    impl<W: Fn(Topic) -> bool> Fill<Subscribing> for Make<'_, W> {
        type Error = TransportError;
        fn fill<T: DataSample>(&mut self) -> Result<Option<Subscriber<T>>, TransportError> {
            match T::TOPIC.producer() {
                Some(src) if (self.wanted)(T::TOPIC) => self.t.subscriber::<T>(src).map(Some),
                _ => Ok(None),
            }
        }
    }
    PerTopic::try_fill(&mut Make { t, wanted })
}

/// A publisher of each data topic `role` produces and `wanted` names.
pub fn publishers(
    t: &Transport,
    role: NodeRole,
    wanted: impl Fn(Topic) -> bool,
) -> Result<PerTopic<Publishing>, TransportError> {
    struct Make<'a, W> {
        t: &'a Transport,
        role: NodeRole,
        wanted: W,
    }
    impl<W: Fn(Topic) -> bool> Fill<Publishing> for Make<'_, W> {
        type Error = TransportError;
        fn fill<T: DataSample>(&mut self) -> Result<Option<Publisher<T>>, TransportError> {
            if T::TOPIC.producer() == Some(self.role) && (self.wanted)(T::TOPIC) {
                self.t.publisher::<T>(self.role).map(Some)
            } else {
                Ok(None)
            }
        }
    }
    PerTopic::try_fill(&mut Make { t, role, wanted })
}

/// Hands every pending sample of every subscriber to `sink`, topic by topic in table order.
pub fn drain<K: SampleSink>(subs: &PerTopic<Subscribing>, sink: &mut K) -> Result<(), IoError> {
    struct Drain<'a, K>(&'a mut K);
    impl<K: SampleSink> Visit<Subscribing> for Drain<'_, K> {
        type Error = IoError;
        fn visit<T: DataSample>(&mut self, sub: &Option<Subscriber<T>>) -> Result<(), IoError> {
            if let Some(sub) = sub {
                while let Some(s) = sub.receive()? {
                    self.0.put(s);
                }
            }
            Ok(())
        }
    }
    subs.visit(&mut Drain(sink))
}

/// Publishes every output of `outputs` that has a publisher, stamped with `publish_ns`.
pub fn publish(
    pubs: &PerTopic<Publishing>,
    outputs: &Outputs,
    publish_ns: u64,
) -> Result<(), IoError> {
    struct Send<'a> {
        pubs: &'a PerTopic<Publishing>,
        now: u64,
    }
    impl Visit<Latest> for Send<'_> {
        type Error = IoError;
        fn visit<T: DataSample>(&mut self, slot: &Option<T>) -> Result<(), IoError> {
            if let (Some(p), Some(s)) = (self.pubs.get::<T>(), slot) {
                let mut s = *s;
                s.header_mut().publish_ns = self.now;
                p.send(&s)?;
            }
            Ok(())
        }
    }
    outputs.visit(&mut Send {
        pubs,
        now: publish_ns,
    })
}

/// Connects every publisher to the subscribers created since the last call.
pub fn update_connections(pubs: &PerTopic<Publishing>) -> Result<(), IoError> {
    struct Update;
    impl Visit<Publishing> for Update {
        type Error = IoError;
        fn visit<T: DataSample>(&mut self, p: &Option<Publisher<T>>) -> Result<(), IoError> {
            p.as_ref().map_or(Ok(()), Publisher::update_connections)
        }
    }
    pubs.visit(&mut Update)
}
