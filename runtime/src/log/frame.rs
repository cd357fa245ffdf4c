//! One frame's records, assembled in canonical order.
//!
//! The logger process receives a frame's samples in whatever order the scheduler's wake-ups deliver
//! them; the in-process runner makes them in data-flow order. Both hand them to a [`FrameLog`],
//! which writes them sorted — by topic, then source, then sequence number — so that the two modes,
//! and any two lockstep runs, write the same bytes. Pure: receive times are handed in, never read.
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{
    DataSample, Event, Heartbeat, PerTopic, Sample, SampleSink, Slot, Tick, Topic, VisitMut,
};
use core::convert::Infallible;

/// Samples of one topic collected for a frame, with their receive wall times.
pub type Collected<T> = Vec<(T, u64)>;

/// Slots collecting a frame's samples of each data topic.
#[derive(Debug, Clone, Copy, Default)]
pub struct Collecting;

impl Slot for Collecting {
    type Of<T: DataSample> = Collected<T>;
}

/// The samples of one frame, waiting to be written.
#[derive(Debug, Default)]
pub struct FrameLog {
    tick: Collected<Tick>,
    data: PerTopic<Collecting>,
    heartbeats: Collected<Heartbeat>,
    events: Collected<Event>,
}

/// The runtime's own sample types the log collects beside the data topics.
pub trait Logged: Sample {
    /// This type's collection in `log`.
    fn collected(log: &mut FrameLog) -> &mut Collected<Self>;
}

impl Logged for Tick {
    fn collected(log: &mut FrameLog) -> &mut Collected<Self> {
        &mut log.tick
    }
}

impl Logged for Heartbeat {
    fn collected(log: &mut FrameLog) -> &mut Collected<Self> {
        &mut log.heartbeats
    }
}

impl Logged for Event {
    fn collected(log: &mut FrameLog) -> &mut Collected<Self> {
        &mut log.events
    }
}

fn drain_sorted<T: Sample>(slot: &mut Collected<T>, enc: &mut RecordEncoder) {
    slot.sort_by_key(|(s, _)| (s.header().source, s.header().seq));
    for (s, recv) in slot.iter() {
        enc.push_sample(s, *recv);
    }
    slot.clear();
}

/// Encodes each data topic's collection, in table order.
struct Encode<'a>(&'a mut RecordEncoder);

impl VisitMut<Collecting> for Encode<'_> {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Collected<T>) -> Result<(), Infallible> {
        drain_sorted(slot, self.0);
        Ok(())
    }
}

impl FrameLog {
    /// A frame log with room for a typical frame, so the steady state does not allocate.
    #[must_use]
    pub fn new() -> Self {
        let mut log = FrameLog::default();
        log.heartbeats.reserve(16);
        log.events.reserve(16);
        log
    }

    /// Adds a sample of a data topic received (or made) at wall time `receive_ns`.
    pub fn push<T: DataSample>(&mut self, sample: T, receive_ns: u64) {
        self.data.get_mut::<T>().push((sample, receive_ns));
    }

    /// Adds a tick, heartbeat or event received (or made) at wall time `receive_ns`.
    pub fn push_own<T: Logged>(&mut self, sample: T, receive_ns: u64) {
        T::collected(self).push((sample, receive_ns));
    }

    /// A sink that adds samples to this log as received at wall time `receive_ns`.
    pub fn received_at(&mut self, receive_ns: u64) -> ReceivedAt<'_> {
        ReceivedAt {
            log: self,
            receive_ns,
        }
    }

    /// The heartbeats collected so far.
    #[must_use]
    pub fn heartbeats(&self) -> &[(Heartbeat, u64)] {
        &self.heartbeats
    }

    /// The tick collected so far, if any.
    #[must_use]
    pub fn tick(&self) -> Option<&Tick> {
        self.tick.last().map(|(t, _)| t)
    }

    /// Empties the log without writing it; returns how many samples of each topic it dropped.
    pub fn discard(&mut self) -> Vec<(Topic, u64)> {
        struct Count<'a>(&'a mut Vec<(Topic, u64)>);
        impl VisitMut<Collecting> for Count<'_> {
            type Error = Infallible;
            fn visit<T: DataSample>(&mut self, slot: &mut Collected<T>) -> Result<(), Infallible> {
                if !slot.is_empty() {
                    self.0.push((T::TOPIC, slot.len() as u64));
                    slot.clear();
                }
                Ok(())
            }
        }
        let mut out = Vec::new();
        for (topic, n) in [
            (Topic::Tick, self.tick.len()),
            (Topic::Heartbeat, self.heartbeats.len()),
            (Topic::Event, self.events.len()),
        ] {
            if n > 0 {
                out.push((topic, n as u64));
            }
        }
        self.tick.clear();
        self.heartbeats.clear();
        self.events.clear();
        let Ok(()) = self.data.visit_mut(&mut Count(&mut out));
        out
    }

    /// Encodes every collected sample in canonical order (tick, the data topics in table order,
    /// heartbeats, events) and empties the log.
    pub fn encode(&mut self, enc: &mut RecordEncoder) {
        drain_sorted(&mut self.tick, enc);
        let Ok(()) = self.data.visit_mut(&mut Encode(enc));
        drain_sorted(&mut self.heartbeats, enc);
        drain_sorted(&mut self.events, enc);
    }
}

/// Adds data samples to a [`FrameLog`] with one receive time ([`FrameLog::received_at`]).
#[derive(Debug)]
pub struct ReceivedAt<'a> {
    log: &'a mut FrameLog,
    receive_ns: u64,
}

impl SampleSink for ReceivedAt<'_> {
    fn put<T: DataSample>(&mut self, sample: T) {
        self.log.push(sample, self.receive_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::record::{decode_record, split_record, Record};
    use aeroloop_schemas::NodeRole;

    #[test]
    fn arrival_order_does_not_change_the_bytes() {
        let hb = |role: NodeRole, seq: u64| {
            let mut h = Heartbeat::blank(role);
            h.header.seq = seq;
            h
        };
        let mut a = FrameLog::new();
        let mut b = FrameLog::new();
        a.push_own(hb(NodeRole::Plant, 0), 1);
        a.push_own(hb(NodeRole::Actuator, 0), 2);
        a.push_own(Tick::blank(NodeRole::Scheduler), 3);
        b.push_own(Tick::blank(NodeRole::Scheduler), 9);
        b.push_own(hb(NodeRole::Actuator, 0), 8);
        b.push_own(hb(NodeRole::Plant, 0), 7);
        let (mut ea, mut eb) = (RecordEncoder::default(), RecordEncoder::default());
        a.encode(&mut ea);
        b.encode(&mut eb);
        let content = |bytes: &[u8]| {
            let mut rest = bytes;
            let mut out = Vec::new();
            while !rest.is_empty() {
                let r = split_record(rest).unwrap();
                if !r.is_wall_clock() {
                    out.push(decode_record(&r).unwrap());
                }
                rest = &rest[r.framed_len..];
            }
            out
        };
        let (ca, cb) = (content(ea.bytes()), content(eb.bytes()));
        assert_eq!(ca, cb);
        assert!(matches!(ca[0], Record::Tick(_)));
        assert!(matches!(ca[1], Record::Heartbeat(h) if h.header.source == NodeRole::Plant as u16));
    }
}
