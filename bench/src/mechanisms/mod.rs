//! The mechanisms compared, and the one measurement they all run: a token passed around a ring.
//!
//! A **ring** of participants: participant `i` sends to `i + 1`, the last sends back to 0, the
//! origin. Two participants make the ping-pong (round trip; one-way = round trip / 2), four make
//! the four-hop pipeline (per hop = total / 4). Every mechanism implements the same two halves,
//! [`Link::send`] and [`Link::recv`], and the origin's loop and every relay's loop are written
//! once ([`run_origin`], [`run_relay`]), so a difference between rows is a difference between
//! mechanisms.
//!
//! What one hop costs, the same for every mechanism: the producer **writes the whole payload**
//! (as a node writes its output; for iceoryx2 into the loaned sample in place, for a socket into
//! its buffer, which the kernel then copies) with the sequence number in its first 8 bytes; the
//! transport carries it; the consumer wakes (or spins), takes it and checks the sequence number.
//!
//! Rooms: raw iceoryx2, generic over the service variant and the wait (`iox`); aeroloop's own
//! transport with real samples (`ours`); Unix-domain and UDP sockets (`sockets`); crossbeam
//! channels between threads (`threads`).
mod iox;
mod ours;
mod sockets;
mod threads;

use aeroloop_schemas::{ActuatorCommand, Estimate, Sensors, SurfacePositions, Tick};
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub(crate) use ours::hop_run;
pub(crate) use sockets::probe_datagram_limit;

/// A way of moving a token from one participant to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mechanism {
    /// iceoryx2's default `ipc::Service`: publish-subscribe of a `[u8]` slice plus an event
    /// (counting bitset + Unix datagram wake-up); the consumer blocks on its listener.
    Iox2Event,
    /// The same over aeroloop's `FastIpc` variant: the semaphore-based event.
    Iox2Semaphore,
    /// aeroloop's own transport: a typed publisher and subscriber of a schema sample, the
    /// consumer's doorbell rung by the producer (what a node shell does per hop).
    Aeroloop,
    /// iceoryx2's default service without an event: the consumer busy-polls `receive`.
    Iox2Spin,
    /// A Unix-domain datagram socket per participant (abstract address).
    UnixDgram,
    /// A Unix-domain stream socket per hop (for sizes a datagram cannot carry).
    UnixStream,
    /// UDP over the loopback interface.
    Udp,
    /// crossbeam channels between threads of one process.
    Crossbeam,
}

impl Mechanism {
    /// Every mechanism, in the order of the tables (and of each round's interleaving).
    pub const ALL: [Mechanism; 8] = [
        Mechanism::Iox2Event,
        Mechanism::Iox2Semaphore,
        Mechanism::Aeroloop,
        Mechanism::Iox2Spin,
        Mechanism::UnixDgram,
        Mechanism::UnixStream,
        Mechanism::Udp,
        Mechanism::Crossbeam,
    ];

    /// The name used in tables and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Mechanism::Iox2Event => "iox2-event",
            Mechanism::Iox2Semaphore => "iox2-semaphore",
            Mechanism::Aeroloop => "aeroloop",
            Mechanism::Iox2Spin => "iox2-spin",
            Mechanism::UnixDgram => "unix-dgram",
            Mechanism::UnixStream => "unix-stream",
            Mechanism::Udp => "udp",
            Mechanism::Crossbeam => "crossbeam",
        }
    }

    /// Whether the mechanism is a socket (the "best socket" of the ratios).
    #[must_use]
    pub fn is_socket(self) -> bool {
        matches!(
            self,
            Mechanism::UnixDgram | Mechanism::UnixStream | Mechanism::Udp
        )
    }

    /// Whether every participant runs in one process (threads) rather than one process each.
    #[must_use]
    pub fn in_one_process(self) -> bool {
        self == Mechanism::Crossbeam
    }

    /// Whether the consumer busy-polls (then each participant needs a core of its own).
    #[must_use]
    pub fn spins(self) -> bool {
        self == Mechanism::Iox2Spin
    }
}

/// The two measurements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pattern {
    /// Two participants: a round trip.
    PingPong,
    /// Four participants: the token passes four hops and is back at the origin.
    #[serde(rename = "pipeline-4")]
    Pipeline,
}

impl Pattern {
    /// Both patterns.
    pub const ALL: [Pattern; 2] = [Pattern::PingPong, Pattern::Pipeline];

    /// Participants in the ring (= hops of one measurement).
    #[must_use]
    pub fn participants(self) -> usize {
        match self {
            Pattern::PingPong => 2,
            Pattern::Pipeline => 4,
        }
    }

    /// The name used in tables and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Pattern::PingPong => "ping-pong",
            Pattern::Pipeline => "pipeline-4",
        }
    }
}

/// Where the participants run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// Every participant pinned to the first core of the affinity set.
    OneCore,
    /// Participant `i` pinned to core `i mod n` of the affinity set (`n` ≥ 2): every hop
    /// crosses cores.
    Spread,
    /// No participant pinned: the kernel places each on any core of the affinity set, as it
    /// places an unpinned process group. Not a column of the latency table (it measures where the
    /// kernel happens to put things, not a hop); the throughput bench's unpinned ring uses it.
    Unpinned,
}

impl Placement {
    /// The placements of the latency table.
    pub const ALL: [Placement; 2] = [Placement::OneCore, Placement::Spread];

    /// The name used in tables and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Placement::OneCore => "one-core",
            Placement::Spread => "spread",
            Placement::Unpinned => "unpinned",
        }
    }

    /// The core of each participant, from the affinity set — empty for [`Placement::Unpinned`]
    /// (nobody is pinned); `None` when the placement needs more cores than the set has.
    #[must_use]
    pub fn cores(self, participants: usize, affinity: &[usize]) -> Option<Vec<usize>> {
        let first = *affinity.first()?;
        match self {
            Placement::Unpinned => Some(Vec::new()),
            Placement::OneCore => Some(vec![first; participants]),
            Placement::Spread if affinity.len() >= 2 => Some(
                (0..participants)
                    .map(|i| affinity[i % affinity.len()])
                    .collect(),
            ),
            Placement::Spread => None,
        }
    }
}

/// A real sample type of the schemas: the sizes a node actually sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleKind {
    /// [`Tick`].
    Tick,
    /// [`Sensors`].
    Sensors,
    /// [`Estimate`].
    Estimate,
    /// [`ActuatorCommand`].
    ActuatorCommand,
    /// [`SurfacePositions`].
    SurfacePositions,
}

impl SampleKind {
    /// The data samples of a frame's chain, in data-flow order.
    pub const ALL: [SampleKind; 5] = [
        SampleKind::Tick,
        SampleKind::Sensors,
        SampleKind::Estimate,
        SampleKind::ActuatorCommand,
        SampleKind::SurfacePositions,
    ];

    /// The sample's size in bytes.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            SampleKind::Tick => size_of::<Tick>(),
            SampleKind::Sensors => size_of::<Sensors>(),
            SampleKind::Estimate => size_of::<Estimate>(),
            SampleKind::ActuatorCommand => size_of::<ActuatorCommand>(),
            SampleKind::SurfacePositions => size_of::<SurfacePositions>(),
        }
    }

    /// The sample's topic name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SampleKind::Tick => "tick",
            SampleKind::Sensors => "sensors",
            SampleKind::Estimate => "estimate",
            SampleKind::ActuatorCommand => "actuator_command",
            SampleKind::SurfacePositions => "surface_positions",
        }
    }
}

/// What one hop carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Payload {
    /// A real sample: its size for every mechanism, the sample itself for aeroloop's transport.
    Sample(SampleKind),
    /// Raw bytes (at least 8, for the sequence number).
    Bytes(usize),
}

impl Payload {
    /// The sizes beyond the samples: 4 KiB, 16 KiB, 64 KiB and 1 MiB.
    pub const BYTES: [usize; 4] = [4 << 10, 16 << 10, 64 << 10, 1 << 20];

    /// Every payload of a full bench: the real samples, then the byte sizes.
    #[must_use]
    pub fn all() -> Vec<Payload> {
        SampleKind::ALL
            .iter()
            .map(|&k| Payload::Sample(k))
            .chain(Payload::BYTES.iter().map(|&n| Payload::Bytes(n)))
            .collect()
    }

    /// Bytes per hop.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Payload::Sample(k) => k.size(),
            Payload::Bytes(n) => n.max(8),
        }
    }

    /// A name for tables: the sample's topic and size, or the size.
    #[must_use]
    pub fn label(self) -> String {
        match self {
            Payload::Sample(k) => format!("{} ({} B)", k.name(), k.size()),
            Payload::Bytes(n) if n >= 1 << 20 && n % (1 << 20) == 0 => {
                format!("{} MiB", n >> 20)
            }
            Payload::Bytes(n) if n % 1024 == 0 => format!("{} KiB", n >> 10),
            Payload::Bytes(n) => format!("{n} B"),
        }
    }
}

/// What a participant needs to know about its measurement (sent to a peer as JSON).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RingSpec {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// What each hop carries.
    pub payload: Payload,
    /// Participants in the ring.
    pub participants: usize,
    /// This participant (0 is the origin; with [`Mechanism::in_one_process`], the process runs
    /// every participant).
    pub index: usize,
    /// The measurement's run id: names its iceoryx2 prefix, root and services, and its socket
    /// addresses.
    pub run: String,
    /// The core of every participant; empty when none is pinned ([`Placement::Unpinned`]).
    pub cores: Vec<usize>,
    /// Round trips, warm-up included.
    pub round_trips: u64,
}

/// A mechanism's problem while setting up or moving a token.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}")]
    Iox2 {
        /// What was being done.
        what: String,
        /// iceoryx2's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// aeroloop's transport failed.
    #[error("aeroloop transport: {what}")]
    Transport {
        /// What was being done.
        what: String,
        /// The transport's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A socket or channel call failed.
    #[error("{what}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The token that came back is not the one sent.
    #[error("expected token {expected}, got {got}")]
    OutOfOrder {
        /// The sequence number sent.
        expected: u64,
        /// The one received.
        got: u64,
    },
    /// A message of the wrong size arrived.
    #[error("expected {expected} bytes, got {got}")]
    Size {
        /// Bytes expected.
        expected: usize,
        /// Bytes received.
        got: usize,
    },
    /// A thread's peer hung up.
    #[error("the channel to the next thread is closed")]
    Closed,
    /// A thread could not be pinned.
    #[error("cannot pin to core {0}")]
    Pin(usize),
    /// The spec cannot be run by this mechanism (the engine plans around these).
    #[error("{0}")]
    Unsupported(String),
}

impl LinkError {
    pub(crate) fn iox2<E: std::error::Error + Send + Sync + 'static>(
        what: impl Into<String>,
    ) -> impl FnOnce(E) -> LinkError {
        let what = what.into();
        move |e| LinkError::Iox2 {
            what,
            source: Box::new(e),
        }
    }

    pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LinkError {
        let what = what.into();
        move |source| LinkError::Io { what, source }
    }
}

/// One participant's two ends: to the next participant and from the previous one.
pub(crate) trait Link {
    /// Writes the payload with `seq` in its first 8 bytes and hands it to the next participant.
    fn send(&mut self, seq: u64) -> Result<(), LinkError>;
    /// Waits for the previous participant's payload and returns its sequence number.
    fn recv(&mut self) -> Result<u64, LinkError>;
}

/// A participant whose ports are made but not yet connected to the next one.
pub(crate) trait Pending {
    /// What the next-but-one must be told to reach this participant ("-" when names suffice).
    fn address(&self) -> String;
    /// Connects to the next participant (at `next`, its [`Pending::address`]).
    fn connect(self: Box<Self>, next: &str) -> Result<Box<dyn Link>, LinkError>;
}

/// Makes participant `spec.index`'s ports.
pub(crate) fn prepare(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    match spec.mechanism {
        Mechanism::Iox2Event => iox::prepare::<iceoryx2::service::ipc::Service>(spec, true),
        Mechanism::Iox2Semaphore => {
            iox::prepare::<aeroloop_runtime::transport::FastIpc>(spec, true)
        }
        Mechanism::Iox2Spin => iox::prepare::<iceoryx2::service::ipc::Service>(spec, false),
        Mechanism::Aeroloop => ours::prepare(spec),
        Mechanism::UnixDgram => sockets::prepare_unix_dgram(spec),
        Mechanism::UnixStream => sockets::prepare_unix_stream(spec),
        Mechanism::Udp => sockets::prepare_udp(spec),
        Mechanism::Crossbeam => threads::prepare(spec),
    }
}

/// The origin's loop: `round_trips` times, stamp, send, wait for the token to come back, stamp.
/// Returns every round trip in nanoseconds (warm-up included: the recorder drops it).
pub(crate) fn run_origin(link: &mut dyn Link, round_trips: u64) -> Result<Vec<u64>, LinkError> {
    let mut rtts = Vec::with_capacity(usize::try_from(round_trips).unwrap_or(0));
    for seq in 0..round_trips {
        let start = Instant::now();
        link.send(seq)?;
        let got = link.recv()?;
        let rtt = start.elapsed();
        if got != seq {
            return Err(LinkError::OutOfOrder { expected: seq, got });
        }
        rtts.push(u64::try_from(rtt.as_nanos()).unwrap_or(u64::MAX));
    }
    Ok(rtts)
}

/// A relay's loop: `round_trips` times, wait for the token and pass it on.
pub(crate) fn run_relay(link: &mut dyn Link, round_trips: u64) -> Result<(), LinkError> {
    for _ in 0..round_trips {
        let seq = link.recv()?;
        link.send(seq)?;
    }
    Ok(())
}

/// Fills `buf` as a producer writes its output: the sequence number, then a byte pattern.
pub(crate) fn write_payload(buf: &mut [u8], seq: u64) {
    buf.fill(seq as u8);
    buf[..8].copy_from_slice(&seq.to_le_bytes());
}

/// The sequence number of a payload.
pub(crate) fn read_seq(buf: &[u8]) -> Result<u64, LinkError> {
    let head: [u8; 8] = buf
        .get(..8)
        .and_then(|h| h.try_into().ok())
        .ok_or(LinkError::Size {
            expected: 8,
            got: buf.len(),
        })?;
    Ok(u64::from_le_bytes(head))
}

/// Pins the calling thread to participant `index`'s core of `spec`, or leaves it where the
/// kernel puts it when the spec pins nobody ([`Placement::Unpinned`]). A spec that pins some
/// participants but names no core for this one is refused, not run unpinned by accident.
pub(crate) fn pin_participant(spec: &RingSpec, index: usize) -> Result<(), LinkError> {
    if spec.cores.is_empty() {
        return Ok(());
    }
    let core = *spec.cores.get(index).ok_or_else(|| {
        LinkError::Unsupported(format!(
            "the spec pins {} participants, not participant {index}",
            spec.cores.len()
        ))
    })?;
    pin(core)
}

/// Pins the calling thread to `core`.
pub(crate) fn pin(core: usize) -> Result<(), LinkError> {
    if core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        Ok(())
    } else {
        Err(LinkError::Pin(core))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placements_pick_cores_from_the_affinity_set() {
        assert_eq!(Placement::OneCore.cores(4, &[3, 5]), Some(vec![3; 4]));
        assert_eq!(Placement::Spread.cores(4, &[3, 5]), Some(vec![3, 5, 3, 5]));
        assert_eq!(Placement::Spread.cores(2, &[3]), None);
        assert_eq!(Placement::OneCore.cores(2, &[]), None);
        assert_eq!(Placement::Unpinned.cores(6, &[0, 1]), Some(vec![]));
    }

    #[test]
    fn an_unpinned_spec_pins_nobody_and_a_short_one_is_refused() {
        let mut spec = RingSpec {
            mechanism: Mechanism::Iox2Semaphore,
            payload: Payload::Sample(SampleKind::Tick),
            participants: 6,
            index: 5,
            run: "b1-1".into(),
            cores: vec![],
            round_trips: 1,
        };
        assert!(pin_participant(&spec, 5).is_ok(), "unpinned: nothing to do");
        spec.cores = vec![0, 0];
        assert!(matches!(
            pin_participant(&spec, 5),
            Err(LinkError::Unsupported(_))
        ));
    }

    #[test]
    fn payloads_are_labelled_by_sample_or_size() {
        assert_eq!(Payload::Bytes(1 << 20).label(), "1 MiB");
        assert_eq!(Payload::Bytes(16 << 10).label(), "16 KiB");
        let s = Payload::Sample(SampleKind::Sensors);
        assert_eq!(s.size(), size_of::<Sensors>());
        assert!(s.label().starts_with("sensors ("));
        assert_eq!(Payload::all().len(), 9);
    }

    #[test]
    fn a_payload_carries_its_sequence_number() {
        let mut buf = vec![0u8; 64];
        write_payload(&mut buf, 0x0102_0304_0506_0708);
        assert_eq!(read_seq(&buf).unwrap(), 0x0102_0304_0506_0708);
        assert!(read_seq(&buf[..4]).is_err());
    }

    #[test]
    fn specs_cross_as_json() {
        let spec = RingSpec {
            mechanism: Mechanism::Iox2Semaphore,
            payload: Payload::Sample(SampleKind::Tick),
            participants: 2,
            index: 1,
            run: "b1-2".into(),
            cores: vec![0, 1],
            round_trips: 10,
        };
        let text = serde_json::to_string(&spec).unwrap();
        assert_eq!(serde_json::from_str::<RingSpec>(&text).unwrap(), spec);
    }
}
