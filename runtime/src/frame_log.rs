//! One frame's records, assembled in canonical order.
//!
//! The logger process receives a frame's samples in whatever order the scheduler's wake-ups deliver
//! them; the in-process runner makes them in data-flow order. Both hand them to a [`FrameLog`],
//! which writes them sorted — by topic, then source, then sequence number — so that the two modes,
//! and any two lockstep runs, write the same bytes.
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{
    ActuatorCommand, ControllerTelemetry, Estimate, Event, Heartbeat, Sample, Sensors,
    SurfacePositions, Tick,
};

/// Samples of one topic collected for a frame, with their receive wall times.
type Slot<T> = Vec<(T, u64)>;

/// The samples of one frame, waiting to be written.
#[derive(Debug, Default)]
pub struct FrameLog {
    tick: Slot<Tick>,
    sensors: Slot<Sensors>,
    estimate: Slot<Estimate>,
    command: Slot<ActuatorCommand>,
    surfaces: Slot<SurfacePositions>,
    telemetry: Slot<ControllerTelemetry>,
    heartbeats: Slot<Heartbeat>,
    events: Slot<Event>,
}

/// A sample type the log collects.
pub trait Logged: Sample {
    /// This type's slot.
    fn slot(log: &mut FrameLog) -> &mut Slot<Self>;
}

macro_rules! logged {
    ($ty:ty, $field:ident) => {
        impl Logged for $ty {
            fn slot(log: &mut FrameLog) -> &mut Slot<Self> {
                &mut log.$field
            }
        }
    };
}
logged!(Tick, tick);
logged!(Sensors, sensors);
logged!(Estimate, estimate);
logged!(ActuatorCommand, command);
logged!(SurfacePositions, surfaces);
logged!(ControllerTelemetry, telemetry);
logged!(Heartbeat, heartbeats);
logged!(Event, events);

fn drain_sorted<T: Sample>(slot: &mut Slot<T>, enc: &mut RecordEncoder) {
    slot.sort_by_key(|(s, _)| (s.header().source, s.header().seq));
    for (s, recv) in slot.iter() {
        enc.push_sample(s, *recv);
    }
    slot.clear();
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

    /// Adds a sample received (or made) at wall time `receive_wall_ns`.
    pub fn push<T: Logged>(&mut self, sample: T, receive_wall_ns: u64) {
        T::slot(self).push((sample, receive_wall_ns));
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

    /// Encodes every collected sample in canonical order and empties the log.
    pub fn encode(&mut self, enc: &mut RecordEncoder) {
        drain_sorted(&mut self.tick, enc);
        drain_sorted(&mut self.sensors, enc);
        drain_sorted(&mut self.estimate, enc);
        drain_sorted(&mut self.command, enc);
        drain_sorted(&mut self.surfaces, enc);
        drain_sorted(&mut self.telemetry, enc);
        drain_sorted(&mut self.heartbeats, enc);
        drain_sorted(&mut self.events, enc);
    }
}

/// Wall clock now, ns since the Unix epoch (the shells' one clock read per cycle).
#[must_use]
pub fn wall_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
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
        a.push(hb(NodeRole::Plant, 0), 1);
        a.push(hb(NodeRole::Actuator, 0), 2);
        a.push(Tick::blank(NodeRole::Scheduler), 3);
        b.push(Tick::blank(NodeRole::Scheduler), 9);
        b.push(hb(NodeRole::Actuator, 0), 8);
        b.push(hb(NodeRole::Plant, 0), 7);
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
