//! A consumer's inbox: per data topic, a history of the samples that arrived, by the frame
//! they were made in. A link may release an older frame than the newest (a slower producer's, a
//! frame the network delayed or reordered), so a consumer looks its inputs up by released frame,
//! never by arrival order — which is why a multi-process run and an in-process run give a node the
//! same inputs.
//!
//! How long a history is follows from the topology, the same in every process
//! ([`Inbox::for_node`]): [`HISTORY`] frames, or what a modelled link's longest delay needs
//! ([`Topology::history_needed`]) if that is more, so a released frame is never evicted before its
//! consumer steps. Each ring is allocated once, when the inbox is made; filing and looking up
//! never allocate.
use crate::time::Topology;
use aeroloop_schemas::{
    flags, DataSample, Fill, Inputs, Latest, NodeRole, PerTopic, Sample, SampleSink, Slot, Topic,
    Visit, VisitMut,
};
use core::convert::Infallible;

/// The fewest samples of one input topic a consumer remembers (a link may release an older
/// frame): what links without a network model need, with room to spare.
pub const HISTORY: usize = 16;

/// A ring slot that holds no sample.
const EMPTY: u64 = u64::MAX;

/// What arrived for one upstream frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arrival {
    /// A sample that passed validation.
    Valid,
    /// A sample that failed validation (counted and evented when a link releases it).
    Rejected,
    /// The producer stepped but had no output for the topic (e.g. a withheld non-finite command):
    /// the consumer holds its last valid input, without counting a rejection.
    NoOutput,
}

/// One remembered upstream sample and what became of it.
#[derive(Debug, Clone, Copy)]
struct Entry<T> {
    arrival: Arrival,
    sample: T,
    /// The consumer's CLOCK_MONOTONIC when it took the sample from its subscriber (0: not stamped).
    received_ns: u64,
}

/// A ring of the last samples of one topic, by frame, its length fixed when it is made.
#[derive(Debug, Clone)]
pub struct History<T: Sample> {
    ring: Box<[Option<Entry<T>>]>,
    /// The frame of each ring slot ([`EMPTY`]: none), kept apart so that a lookup walks a few
    /// cache lines of frame numbers rather than the samples themselves (a whole sample per
    /// slot): a delayed link looks several frames back, and a frame not yet in is looked for
    /// through the whole ring, on every wake-up, with the caches cold.
    frames: Box<[u64]>,
    next: usize,
    /// The newest frame received: a producer publishes in frame order, so a frame older than this
    /// that is not in the ring will never arrive.
    newest: Option<u64>,
}

impl<T: Sample> Default for History<T> {
    fn default() -> Self {
        History::with_depth(HISTORY)
    }
}

impl<T: Sample> History<T> {
    /// A history of the last `depth` samples (at least one).
    #[must_use]
    pub fn with_depth(depth: usize) -> Self {
        History {
            ring: vec![None; depth.max(1)].into_boxed_slice(),
            frames: vec![EMPTY; depth.max(1)].into_boxed_slice(),
            next: 0,
            newest: None,
        }
    }

    /// How many samples it remembers.
    #[must_use]
    pub fn depth(&self) -> usize {
        self.ring.len()
    }

    fn insert(&mut self, frame: u64, arrival: Arrival, sample: T, received_ns: u64) {
        self.ring[self.next] = Some(Entry {
            arrival,
            sample,
            received_ns,
        });
        self.frames[self.next] = frame;
        self.next = (self.next + 1) % self.ring.len();
        self.newest = Some(self.newest.map_or(frame, |n| n.max(frame)));
    }

    /// Whether the sample of `frame` can no longer arrive: a newer frame is in, and `frame` is not
    /// (it was evicted from the ring, or dropped by a full queue before it reached the inbox).
    fn lost(&self, frame: u64) -> bool {
        self.newest.is_some_and(|n| n > frame) && self.find(frame).is_none()
    }

    /// What arrived for `frame`, with the sample and when it was received. Searched from the
    /// newest back: a released frame is most often a recent one, and a long history is then
    /// not walked through.
    fn find(&self, frame: u64) -> Option<(Arrival, T, u64)> {
        if frame == EMPTY {
            return None;
        }
        let (older, newer) = self.frames.split_at(self.next);
        // Newest first: the slots before `next`, backwards, then the rest, backwards.
        let at = older.iter().rposition(|f| *f == frame).or_else(|| {
            newer
                .iter()
                .rposition(|f| *f == frame)
                .map(|i| i + self.next)
        })?;
        self.ring[at]
            .as_ref()
            .map(|e| (e.arrival, e.sample, e.received_ns))
    }
}

/// Slots holding a [`History`] of each topic.
#[derive(Debug, Clone, Copy, Default)]
pub struct Histories;

impl Slot for Histories {
    type Of<T: DataSample> = History<T>;
}

/// What a node has received, per data topic.
#[derive(Debug, Clone, Default)]
pub struct Inbox {
    histories: PerTopic<Histories>,
}

/// What a link gave a consumer this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Latch {
    /// A new valid sample, received `hop_ns` after it was published (0: not stamped).
    Fresh {
        /// The consumer's receive stamp minus the producer's publish stamp, ns.
        hop_ns: u64,
    },
    /// Nothing new (no release, or the producer had no output): the last valid input is held.
    Held,
    /// The released sample failed validation: the last valid input is held.
    Rejected,
    /// The released sample can no longer arrive (evicted or dropped): the last valid input is
    /// held.
    Lost,
}

impl Inbox {
    /// The inbox of `role` in a run of `topology`: per topic, [`HISTORY`] samples, or as many as
    /// its modelled link needs ([`Topology::history_needed`]), allocated now.
    #[must_use]
    pub fn for_node(topology: &Topology, role: NodeRole) -> Self {
        struct Sized<'a> {
            topology: &'a Topology,
            role: NodeRole,
        }
        impl Fill<Histories> for Sized<'_> {
            type Error = Infallible;
            fn fill<T: DataSample>(&mut self) -> Result<History<T>, Infallible> {
                let needed = self.topology.history_needed(T::TOPIC, self.role);
                Ok(History::with_depth(
                    needed.map_or(HISTORY, |n| n.max(HISTORY)),
                ))
            }
        }
        let Ok(histories) = PerTopic::try_fill(&mut Sized { topology, role });
        Inbox { histories }
    }

    /// How many samples of `topic` the inbox remembers (0 for a topic that is not a data topic).
    #[must_use]
    pub fn depth(&self, topic: Topic) -> usize {
        struct Depth(Topic, usize);
        impl Visit<Histories> for Depth {
            type Error = Infallible;
            fn visit<T: DataSample>(&mut self, h: &History<T>) -> Result<(), Infallible> {
                if T::TOPIC == self.0 {
                    self.1 = h.depth();
                }
                Ok(())
            }
        }
        let mut d = Depth(topic, 0);
        let Ok(()) = self.histories.visit(&mut d);
        d.1
    }

    /// Files a received sample under its frame, validating it first. A sample that fails validation
    /// is remembered as rejected and one the producer marked "no output" as such, so the consumer
    /// holds its last valid input instead of waiting. Rejections are counted when a link releases
    /// the frame ([`super::NodeRunner::step`]), not here: arrival order must not show in the records.
    pub fn put<T: DataSample>(&mut self, sample: T) {
        self.put_received(sample, 0);
    }

    /// [`Inbox::put`] for a sample the shell took from its subscriber at `received_ns`
    /// (CLOCK_MONOTONIC): the link's hop latency is then measured from the producer's publish
    /// stamp to the consumer's own receive stamp. In-process, nothing is published or stamped.
    pub fn put_received<T: DataSample>(&mut self, sample: T, received_ns: u64) {
        let frame = sample.header().frame;
        let arrival = if sample.header().flags & flags::NO_OUTPUT != 0 {
            Arrival::NoOutput
        } else if sample.validate().is_ok() && sample.header().is_valid() {
            Arrival::Valid
        } else {
            Arrival::Rejected
        };
        self.histories
            .get_mut::<T>()
            .insert(frame, arrival, sample, received_ns);
    }

    /// Whether the sample of `topic` made in `frame` has arrived (valid, rejected or a "no
    /// output" placeholder) or can no longer arrive: either way there is nothing to wait for.
    /// Topics that are not data topics carry nothing to wait for.
    #[must_use]
    pub fn arrived(&self, topic: Topic, frame: u64) -> bool {
        let mut v = Arrived {
            topic,
            frame,
            arrived: true,
        };
        let Ok(()) = self.histories.visit(&mut v);
        v.arrived
    }

    /// Latches the sample of `topic` released in frame `released` into `inputs`, and says what
    /// the link gave.
    pub fn latch(&self, topic: Topic, released: Option<u64>, inputs: &mut Inputs) -> Latch {
        let mut v = Latcher {
            inbox: self,
            topic,
            released,
            latch: Latch::Fresh { hop_ns: 0 },
        };
        let Ok(()) = inputs.visit_mut(&mut v);
        v.latch
    }
}

impl SampleSink for Inbox {
    fn put<T: DataSample>(&mut self, sample: T) {
        Inbox::put(self, sample);
    }
}

/// Finds whether `topic`'s sample of `frame` arrived.
struct Arrived {
    topic: Topic,
    frame: u64,
    arrived: bool,
}

impl Visit<Histories> for Arrived {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, h: &History<T>) -> Result<(), Infallible> {
        if T::TOPIC == self.topic {
            self.arrived = h.find(self.frame).is_some() || h.lost(self.frame);
        }
        Ok(())
    }
}

/// Latches `topic`'s released sample into its input slot.
struct Latcher<'a> {
    inbox: &'a Inbox,
    topic: Topic,
    released: Option<u64>,
    latch: Latch,
}

impl VisitMut<Latest> for Latcher<'_> {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Option<T>) -> Result<(), Infallible> {
        if T::TOPIC != self.topic {
            return Ok(());
        }
        let history = self.inbox.histories.get::<T>();
        self.latch = match self.released.and_then(|f| history.find(f)) {
            Some((Arrival::Valid, sample, received_ns)) => {
                let published = sample.header().publish_ns;
                *slot = Some(sample);
                Latch::Fresh {
                    hop_ns: if received_ns != 0 && published != 0 {
                        received_ns.saturating_sub(published)
                    } else {
                        0
                    },
                }
            }
            Some((Arrival::Rejected, ..)) => Latch::Rejected,
            None if self.released.is_some_and(|f| history.lost(f)) => Latch::Lost,
            Some((Arrival::NoOutput, ..)) | None => Latch::Held,
        };
        Ok(())
    }
}
