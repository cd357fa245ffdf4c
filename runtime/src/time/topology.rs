//! Topology: rate groups and links, and the tick they produce — pure, shared by the scheduler
//! process and the in-process runner so both give a node the same inputs in the same frame.
//!
//! A **link** is a publisher topic as seen by one consumer. Each tick tells every consumer, per
//! link, which upstream frame it sees this tick. A link without a network model releases the
//! newest sample the producer has made by then ([`Topology::release`]; `lag` 0: made this tick;
//! `lag` 1: made by the previous tick, the plant's view of the actuator). A link with one
//! (`[[link]]`, attached by [`Topology::with_network`]) releases what its seeded
//! [`LinkModel`](super::network::LinkModel) says; those models have state, so they are stepped
//! by [`Releases`](super::Releases), the stateful companion whoever issues ticks owns. The
//! topology itself stays a value every process holds alike: it keeps the plans, the seed and what
//! they imply for each consumer's history.
//!
//! A node's **rate group may change** at scheduled frames ([`Topology::with_rate_schedule`]): its
//! divider is then piecewise in frame, and each new divider is phase-aligned from its change
//! frame (divider `d` from frame `c` runs at `c, c + d, …`), so a change is itself a step and the
//! first frame of the new period is exactly the scheduled one. Every frame function (`runs`,
//! `release`, `chain`, `scheduled_between`, `frame_time`) and every size drawn from the dividers
//! (queues and histories: the largest divider a consumer ever has, the smallest its producer
//! has) reads the schedule, so all processes still agree from the topology alone; without a
//! schedule each result is what the single divider gives.
//!
//! A node may also be **moved to a slower rate group at run time** (`on_late = "slower_rate"`:
//! degrade before isolating): the topology knows the slower divider from the start
//! ([`Topology::with_slower_rate`], so every size drawn from the dividers has room for it), and
//! the frame it takes effect from is set while the run goes ([`Topology::slow_down`]) — by the
//! scheduler, which decides, and by every node from the ticks, which carry it
//! ([`Tick::slowed_from`]) — so all processes agree again from the frame on. That one value is
//! held in an atomic: every process holds its topology behind a shared reference, and taking up
//! the change must neither allocate nor need exclusive access.
use super::network::{LinkBuildError, LinkModel, LinkPlan};
use aeroloop_schemas::{
    link_status, FrameTime, Header, LinkRelease, NodeRole, Sample, Tick, Topic, MAX_LINKS,
    NODE_ROLES, NO_RELEASE, TICK_END,
};
use std::sync::atomic::{AtomicU64, Ordering};

/// The roles that host a step core, in data-flow order.
pub const STEP_ROLES: [NodeRole; 4] = [
    NodeRole::Plant,
    NodeRole::Estimator,
    NodeRole::Controller,
    NodeRole::Actuator,
];

/// The most frames a run may have.
pub const MAX_FRAMES: f64 = 1e12;

/// A publisher topic as seen by one consumer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Link {
    /// The upstream topic.
    pub topic: Topic,
    /// The consuming node.
    pub consumer: NodeRole,
    /// 0: the consumer sees the sample its producer made this tick (data flows within the tick);
    /// 1: the one made by the previous tick (closes a loop without a cycle in the tick).
    pub lag: u32,
}

/// The most frames of one topic a consumer keeps for a modelled link: the longest delay the
/// network may give a frame, over the producer's period, is bounded by it (4 s of frames at 1 kHz).
pub const MAX_HISTORY: usize = 4096;

/// A scheduled change of a node's rate group: from `frame` on, the node runs every `divider`-th
/// frame counted from `frame`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateChange {
    /// The first frame of the new rate group (a frame the node runs in).
    pub frame: u64,
    /// The new rate divider, ≥ 1.
    pub divider: u32,
}

/// Why a topology cannot be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopologyError {
    /// The base rate is not a positive finite number, or its period is not a whole number of ns.
    #[error("base rate {0} Hz gives no usable tick period")]
    BaseRate(f64),
    /// A rate divider is zero.
    #[error("rate divider of {0} must be at least 1")]
    Divider(NodeRole),
    /// The run would have no tick, or more than [`MAX_FRAMES`].
    #[error("duration {0} s gives no tick or more than 1e12")]
    Duration(f64),
    /// More links than a tick can carry.
    #[error("{0} links exceed the tick's capacity of {MAX_LINKS}")]
    TooManyLinks(usize),
    /// A link's topic has no single producer.
    #[error("topic {0} has no single producer and cannot be a link")]
    NoProducer(Topic),
    /// A same-tick link (lag 0) runs against the data-flow order, so no order of the tick could
    /// serve its consumer after its producer.
    #[error("link {topic} → {consumer} has lag 0 but {consumer} steps before the producer of {topic}: give it lag 1")]
    AgainstDataFlow {
        /// The link's topic.
        topic: Topic,
        /// The link's consumer.
        consumer: NodeRole,
    },
    /// The raw measurements cannot stand in for the estimate of a node that does not consume
    /// both, or has no input timeout.
    #[error("the raw measurements can stand in for {0}'s estimate only if it takes the sensors and the estimate and has an input timeout")]
    RawStandIn(NodeRole),
    /// A network plan names a link the topology does not have.
    #[error("link {topic} → {consumer} has a network model but is not a link of the run")]
    UnknownLink {
        /// The plan's topic.
        topic: Topic,
        /// The plan's consumer.
        consumer: NodeRole,
    },
    /// A slower rate group for a node that must run every tick, has a rate schedule, or is not
    /// slower than its rate group.
    #[error("slower rate group of {role}: {reason}")]
    SlowerRate {
        /// The node.
        role: NodeRole,
        /// Why.
        reason: &'static str,
    },
    /// A rate schedule is not strictly increasing inside the run, has a zero divider, or is for a
    /// node that must run every tick.
    #[error("rate schedule of {role}, change {index}: {reason}")]
    RateSchedule {
        /// The node.
        role: NodeRole,
        /// The change's index in the schedule.
        index: usize,
        /// Why.
        reason: &'static str,
    },
    /// A link's model cannot be built for this run.
    #[error("link {topic} → {consumer}: {source}")]
    LinkModel {
        /// The link's topic.
        topic: Topic,
        /// The link's consumer.
        consumer: NodeRole,
        /// Why.
        #[source]
        source: LinkBuildError,
    },
    /// A link's longest delay would make its consumer keep more frames than it may.
    #[error("link {topic} → {consumer}: its longest delay ({delay_ticks} ticks) needs a history of {frames} frames of {topic}, more than {MAX_HISTORY}: shorten max_delay_s or the delays, or slow the producer's rate")]
    HistoryTooLong {
        /// The link's topic.
        topic: Topic,
        /// The link's consumer.
        consumer: NodeRole,
        /// The longest delay, ticks.
        delay_ticks: u64,
        /// The frames the consumer would have to keep.
        frames: usize,
    },
}

/// A link's network model as the topology keeps it: the plan and what it implies for the
/// consumer.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Network {
    pub(super) plan: LinkPlan,
    /// Frames the consumer must keep ([`LinkModel::history_needed`]).
    pub(super) history: usize,
    /// The longest delay a delivered frame can have, ticks.
    pub(super) max_delay_ticks: u64,
}

/// Rate groups, links and run length: everything the scheduler needs to issue ticks.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    base_dt_ns: u64,
    dividers: [u32; NODE_ROLES.len()],
    /// Per role, its scheduled rate changes in increasing frame order (empty: one rate group).
    changes: [Vec<RateChange>; NODE_ROLES.len()],
    links: Vec<Link>,
    last_frame: u64,
    /// Per link (same index as `links`), its network model, if it has one.
    network: Vec<Option<Network>>,
    /// `[run] seed`: with a link's index it keys the link's random numbers.
    seed: u64,
    /// Per role, `input_timeout_s` in ns: an input older than this is stale (evented).
    input_timeout_ns: [Option<u64>; NODE_ROLES.len()],
    /// Per role: once its estimate is stale, the raw measurements stand in for it.
    raw_stand_in: [bool; NODE_ROLES.len()],
    /// Per role, the divider of the slower rate group it may be moved to at run time (0: none).
    slower: [u32; NODE_ROLES.len()],
    /// Per role, the frame it runs in its slower group from (0: not moved).
    slowed_from: SlowedFrom,
}

/// Per role, the frame from which it runs in its slower rate group, 0 while it has not been
/// moved: set once at run time through a shared reference (see the module doc).
#[derive(Debug, Default)]
struct SlowedFrom([AtomicU64; NODE_ROLES.len()]);

impl SlowedFrom {
    fn get(&self, role: NodeRole) -> u64 {
        self.0[role as usize].load(Ordering::Acquire)
    }
}

impl Clone for SlowedFrom {
    fn clone(&self) -> Self {
        SlowedFrom(core::array::from_fn(|i| {
            AtomicU64::new(self.0[i].load(Ordering::Acquire))
        }))
    }
}

impl PartialEq for SlowedFrom {
    fn eq(&self, other: &Self) -> bool {
        NODE_ROLES.iter().all(|r| self.get(*r) == other.get(*r))
    }
}

/// The links of the loop plant → estimator → controller → actuator → plant, plus the estimator's
/// view of the command and the surfaces of the previous tick (what an actuator identifier needs).
#[must_use]
pub fn standard_links() -> Vec<Link> {
    vec![
        Link {
            topic: Topic::Sensors,
            consumer: NodeRole::Estimator,
            lag: 0,
        },
        Link {
            topic: Topic::ActuatorCommand,
            consumer: NodeRole::Estimator,
            lag: 1,
        },
        Link {
            topic: Topic::SurfacePositions,
            consumer: NodeRole::Estimator,
            lag: 1,
        },
        Link {
            topic: Topic::Estimate,
            consumer: NodeRole::Controller,
            lag: 0,
        },
        Link {
            topic: Topic::ActuatorCommand,
            consumer: NodeRole::Actuator,
            lag: 0,
        },
        Link {
            topic: Topic::SurfacePositions,
            consumer: NodeRole::Plant,
            lag: 1,
        },
    ]
}

impl Topology {
    /// A topology with base rate `base_rate_hz`, rate dividers per role (indexed by role id),
    /// `links`, running for `duration_s` (frames `0..=duration·rate`).
    pub fn new(
        base_rate_hz: f64,
        dividers: [u32; NODE_ROLES.len()],
        links: Vec<Link>,
        duration_s: f64,
    ) -> Result<Self, TopologyError> {
        if !(base_rate_hz.is_finite() && base_rate_hz > 0.0) {
            return Err(TopologyError::BaseRate(base_rate_hz));
        }
        let dt_ns = (1e9 / base_rate_hz).round();
        if dt_ns < 1.0 {
            return Err(TopologyError::BaseRate(base_rate_hz));
        }
        for role in NODE_ROLES {
            if dividers[role as usize] == 0 {
                return Err(TopologyError::Divider(role));
            }
        }
        if links.len() > MAX_LINKS {
            return Err(TopologyError::TooManyLinks(links.len()));
        }
        if let Some(l) = links.iter().find(|l| l.topic.producer().is_none()) {
            return Err(TopologyError::NoProducer(l.topic));
        }
        // Within a tick the nodes step in data-flow order (the order of NODE_ROLES), each rung by
        // the one before: a same-tick input must come from a node earlier in that order.
        if let Some(l) = links
            .iter()
            .find(|l| l.lag == 0 && l.topic.producer().is_some_and(|p| p >= l.consumer))
        {
            return Err(TopologyError::AgainstDataFlow {
                topic: l.topic,
                consumer: l.consumer,
            });
        }
        let frames = (duration_s * base_rate_hz).round();
        // 1e12 frames (over 30 years at 1 kHz) keeps every frame and time computation far from
        // integer overflow.
        if !(frames.is_finite() && (1.0..=MAX_FRAMES).contains(&frames)) {
            return Err(TopologyError::Duration(duration_s));
        }
        let n = links.len();
        Ok(Topology {
            base_dt_ns: dt_ns as u64,
            dividers,
            changes: Default::default(),
            links,
            last_frame: frames as u64,
            network: vec![None; n],
            seed: 0,
            input_timeout_ns: [None; NODE_ROLES.len()],
            raw_stand_in: [false; NODE_ROLES.len()],
            slower: [0; NODE_ROLES.len()],
            slowed_from: SlowedFrom::default(),
        })
    }

    /// The same topology with `role`'s rate group changing as `changes` says (replacing any
    /// schedule it had). Refused: a change at frame 0 or at/after the end frame, frames not
    /// strictly increasing, a zero divider, a schedule for the scheduler or the logger (they run
    /// every tick). Call before [`Topology::with_network`], which sizes histories from the
    /// dividers.
    pub fn with_rate_schedule(
        mut self,
        role: NodeRole,
        changes: Vec<RateChange>,
    ) -> Result<Self, TopologyError> {
        let bad = |index, reason| TopologyError::RateSchedule {
            role,
            index,
            reason,
        };
        if matches!(role, NodeRole::Scheduler | NodeRole::Logger) && !changes.is_empty() {
            return Err(bad(0, "the scheduler and the logger run on every tick"));
        }
        let mut after = 0;
        for (i, c) in changes.iter().enumerate() {
            if c.divider == 0 {
                return Err(bad(i, "rate divider must be at least 1"));
            }
            if c.frame <= after {
                return Err(bad(i, "change frames must be after frame 0 and increasing"));
            }
            if c.frame >= self.last_frame {
                return Err(bad(i, "change must come before the end frame"));
            }
            after = c.frame;
        }
        self.changes[role as usize] = changes;
        Ok(self)
    }

    /// `self` with a slower rate group `role` may be moved to at run time: every `divider`-th
    /// frame ([`Topology::slow_down`]). Call before [`Topology::with_network`], which sizes
    /// histories from the dividers.
    ///
    /// # Errors
    /// [`TopologyError::SlowerRate`]: the scheduler or the logger (they run every tick), a node
    /// with a rate schedule, a divider not larger than the node's.
    pub fn with_slower_rate(mut self, role: NodeRole, divider: u32) -> Result<Self, TopologyError> {
        let bad = |reason| TopologyError::SlowerRate { role, reason };
        if matches!(role, NodeRole::Scheduler | NodeRole::Logger) {
            return Err(bad("the scheduler and the logger run on every tick"));
        }
        if !self.changes[role as usize].is_empty() {
            return Err(bad(
                "a node with a rate schedule cannot also be moved at run time",
            ));
        }
        if divider <= self.dividers[role as usize] {
            return Err(bad("its divider must be larger than the node's"));
        }
        self.slower[role as usize] = divider;
        Ok(self)
    }

    /// The divider of `role`'s slower rate group, when it has one
    /// ([`Topology::with_slower_rate`]).
    #[must_use]
    pub fn slower_divider(&self, role: NodeRole) -> Option<u32> {
        Some(self.slower[role as usize]).filter(|d| *d > 0)
    }

    /// Moves `role` to its slower rate group from frame `from` on (it runs at `from`,
    /// `from + divider`, …); the same call in every process gives the same frames from then on.
    /// Returns whether `role` runs in its slower group from `from`: false when it has none,
    /// `from` is not inside the run (after frame 0, before the end frame), or it was moved
    /// from another frame already (the move happens once). No allocation.
    pub fn slow_down(&self, role: NodeRole, from: u64) -> bool {
        if self.slower[role as usize] == 0 || from == 0 || from >= self.last_frame {
            return false;
        }
        match self.slowed_from.0[role as usize].compare_exchange(
            0,
            from,
            Ordering::AcqRel,
            Ordering::Acquire,
        ) {
            Ok(_) => true,
            Err(already) => already == from,
        }
    }

    /// The frame `role` runs in its slower rate group from, once moved ([`Topology::slow_down`]).
    #[must_use]
    pub fn slowed_from(&self, role: NodeRole) -> Option<u64> {
        Some(self.slowed_from.get(role)).filter(|f| *f > 0)
    }

    /// Takes up the moves to slower rate groups `tick` carries ([`Tick::slowed_from`]), before
    /// anything of its frame is computed; whether any was new to this topology.
    pub fn take_up(&self, tick: &Tick) -> bool {
        let mut new = false;
        for role in NODE_ROLES {
            let from = tick.slowed_from[role as usize];
            if from > 0 && self.slowed_from(role).is_none() {
                new |= self.slow_down(role, from);
            }
        }
        new
    }

    /// `role`'s scheduled rate changes (empty without a schedule).
    #[must_use]
    pub fn rate_changes(&self, role: NodeRole) -> &[RateChange] {
        &self.changes[role as usize]
    }

    /// The rate group `role` is in at frame `k`: its first frame and its divider.
    fn segment(&self, role: NodeRole, k: u64) -> (u64, u64) {
        // Schedules are short (a few changes): a scan is cheaper than a search and never allocates.
        match self.changes_in_force(role).filter(|c| c.frame <= k).last() {
            Some(c) => (c.frame, u64::from(c.divider)),
            None => (0, u64::from(self.dividers[role as usize])),
        }
    }

    /// `role`'s rate changes as they stand, in frame order: its schedule, then the move to its
    /// slower rate group once it was made ([`Topology::slow_down`]; a node with a slower group
    /// has no schedule, so the order holds). No allocation.
    fn changes_in_force(&self, role: NodeRole) -> impl Iterator<Item = RateChange> + '_ {
        let moved = self.slowed_from(role).map(|frame| RateChange {
            frame,
            divider: self.slower[role as usize],
        });
        self.changes[role as usize].iter().copied().chain(moved)
    }

    /// The rate divider of `role` at frame `k`.
    #[must_use]
    pub fn divider_at(&self, role: NodeRole, k: u64) -> u32 {
        self.segment(role, k).1 as u32
    }

    /// The largest rate divider `role` ever has.
    #[must_use]
    pub fn max_divider(&self, role: NodeRole) -> u32 {
        self.changes[role as usize]
            .iter()
            .map(|c| c.divider)
            .fold(self.dividers[role as usize], u32::max)
            .max(self.slower[role as usize])
    }

    /// The smallest rate divider `role` ever has.
    #[must_use]
    pub fn min_divider(&self, role: NodeRole) -> u32 {
        self.changes[role as usize]
            .iter()
            .map(|c| c.divider)
            .fold(self.dividers[role as usize], u32::min)
    }

    /// `self` with `role`'s input timeout ([`Topology::input_timeout_ns`]).
    #[must_use]
    pub fn with_input_timeout(mut self, role: NodeRole, timeout_ns: Option<u64>) -> Self {
        self.input_timeout_ns[role as usize] = timeout_ns;
        self
    }

    /// `self` with the raw measurements standing in for `role`'s estimate once that is stale
    /// (`[nodes.controller] on_estimate_lost = "raw_measurements"`): `role` must consume both
    /// the sensors and the estimate, and have an input timeout (what stale means).
    pub fn with_raw_stand_in(mut self, role: NodeRole) -> Result<Self, TopologyError> {
        let consumes = |topic| {
            self.links
                .iter()
                .any(|l| l.topic == topic && l.consumer == role)
        };
        if !consumes(Topic::Sensors)
            || !consumes(Topic::Estimate)
            || self.input_timeout_ns[role as usize].is_none()
        {
            return Err(TopologyError::RawStandIn(role));
        }
        self.raw_stand_in[role as usize] = true;
        Ok(self)
    }

    /// Whether the raw measurements stand in for `role`'s estimate once it is stale
    /// ([`Topology::with_raw_stand_in`]).
    #[must_use]
    pub fn raw_stand_in(&self, role: NodeRole) -> bool {
        self.raw_stand_in[role as usize]
    }

    /// How old an input of `role`'s may be (its sample time to the frame's) before the node
    /// says it is stale (`[nodes.<role>] input_timeout_s`); `None`: never.
    #[must_use]
    pub fn input_timeout_ns(&self, role: NodeRole) -> Option<u64> {
        self.input_timeout_ns[role as usize]
    }

    /// The most frames from one issued tick to the next: some step-core node runs at least
    /// every this many frames (the smallest of the nodes' largest dividers), so no more ticks in
    /// a row are idle ([`Releases::issue`](super::Releases::issue)).
    #[must_use]
    pub fn longest_tick_gap(&self) -> u64 {
        STEP_ROLES
            .into_iter()
            .map(|r| u64::from(self.max_divider(r)))
            .min()
            .unwrap_or(1)
            .max(1)
    }

    /// Whether `k` is a frame of `role`'s rate group (not counting the end tick).
    fn in_rate_group(&self, role: NodeRole, k: u64) -> bool {
        let (start, d) = self.segment(role, k);
        (k - start).is_multiple_of(d)
    }

    /// How many frames of `role`'s rate group lie in `0..=x` (not counting the end tick).
    fn group_frames_up_to(&self, role: NodeRole, x: u64) -> u64 {
        let mut count = 0;
        let mut start = 0;
        let mut d = u64::from(self.dividers[role as usize]);
        for c in self.changes_in_force(role) {
            if c.frame > x {
                break;
            }
            // The frames start, start + d, … before the change.
            count += (c.frame - 1 - start) / d + 1;
            start = c.frame;
            d = u64::from(c.divider);
        }
        count + (x - start) / d + 1
    }

    /// The same topology with a network model on the link of each plan (checked against the run
    /// by [`LinkSpec::plan`](super::network::LinkSpec::plan)), seeded from the run's `seed`. Every
    /// model is built once here, so what cannot be built, or would need a consumer to keep more
    /// than [`MAX_HISTORY`] frames, is refused before anything starts, naming the link.
    pub fn with_network(mut self, plans: Vec<LinkPlan>, seed: u64) -> Result<Self, TopologyError> {
        self.seed = seed;
        for plan in plans {
            let (topic, consumer) = (plan.topic(), plan.consumer());
            let Some(i) = self
                .links
                .iter()
                .position(|l| l.topic == topic && l.consumer == consumer)
            else {
                return Err(TopologyError::UnknownLink { topic, consumer });
            };
            let link = self.links[i];
            let model = self
                .model_of(i, &plan)
                .map_err(|source| TopologyError::LinkModel {
                    topic,
                    consumer,
                    source,
                })?;
            let history = model.history_needed(link.lag, self.max_divider(consumer));
            if history > MAX_HISTORY {
                return Err(TopologyError::HistoryTooLong {
                    topic,
                    consumer,
                    delay_ticks: model.max_delay_ticks(),
                    frames: history,
                });
            }
            self.network[i] = Some(Network {
                max_delay_ticks: model.max_delay_ticks(),
                plan,
                history,
            });
        }
        Ok(self)
    }

    /// The model of link `i` under `plan`, fresh (no tick stepped).
    pub(super) fn model_of(&self, i: usize, plan: &LinkPlan) -> Result<LinkModel, LinkBuildError> {
        let producer = self.links[i]
            .topic
            .producer()
            .unwrap_or(NodeRole::Scheduler);
        LinkModel::builder(plan)
            .seed(self.seed)
            .link_index(i as u64)
            .producer_divider(self.min_divider(producer))
            .create()
    }

    /// Per link (the index of [`Topology::links`]), its network model's plan, if it has one.
    pub(super) fn network(&self) -> &[Option<Network>] {
        &self.network
    }

    /// Whether link `i` (an index into [`Topology::links`]) has a network model.
    #[must_use]
    pub fn modelled(&self, i: usize) -> bool {
        self.network.get(i).is_some_and(Option::is_some)
    }

    /// The channels link `i`'s network model applies to, bit i for channel i; 0 when it applies
    /// to the whole sample (or the link has no model).
    #[must_use]
    pub fn channels(&self, i: usize) -> u64 {
        self.network
            .get(i)
            .and_then(Option::as_ref)
            .map_or(0, |n| n.plan.channels())
    }

    /// The run's seed, as the link models use it.
    #[must_use]
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// How many frames of `topic` `consumer` must keep so that every frame a link releases to it
    /// is still there when it steps: what its modelled link needs
    /// ([`LinkModel::history_needed`]), `None` when the link has no model (the newest frame by
    /// `k − lag` is always among the last few).
    #[must_use]
    pub fn history_needed(&self, topic: Topic, consumer: NodeRole) -> Option<usize> {
        self.links
            .iter()
            .zip(&self.network)
            .filter(|(l, _)| l.topic == topic && l.consumer == consumer)
            .filter_map(|(_, n)| n.as_ref().map(|n| n.history))
            .max()
    }

    /// The longest network delay of any link, ticks (0 without models).
    #[must_use]
    pub fn max_delay_ticks(&self) -> u64 {
        self.network
            .iter()
            .flatten()
            .map(|n| n.max_delay_ticks)
            .max()
            .unwrap_or(0)
    }

    /// The most samples of one topic a consumer can be sent between two of its steps: its
    /// producer's frames within the consumer's period, plus the end frame. A subscriber's queue
    /// needs that room, whatever the delays (the inbox keeps delayed frames, see
    /// [`Topology::history_needed`]). With rate schedules: the consumer's longest period over
    /// the producer's shortest, and one more per producer change (a change frame may follow the
    /// producer's previous step sooner than its period).
    #[must_use]
    pub fn samples_between_steps(&self) -> usize {
        self.links
            .iter()
            .filter_map(|l| {
                let producer = l.topic.producer()?;
                let p = self.min_divider(producer);
                let c = self.max_divider(l.consumer);
                let changes = self.changes[producer as usize].len()
                    + usize::from(self.slower[producer as usize] > 0);
                Some(c.div_ceil(p) as usize + 1 + changes)
            })
            .max()
            .unwrap_or(1)
    }

    /// The rate divider of `role` at the start of the run ([`Topology::divider_at`] for later).
    #[must_use]
    pub fn divider(&self, role: NodeRole) -> u32 {
        self.dividers[role as usize]
    }

    /// The base tick period, ns.
    #[must_use]
    pub fn base_dt_ns(&self) -> u64 {
        self.base_dt_ns
    }

    /// The last frame of the run (the end tick).
    #[must_use]
    pub fn last_frame(&self) -> u64 {
        self.last_frame
    }

    /// The links.
    #[must_use]
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The links `role` consumes.
    pub fn inputs_of(&self, role: NodeRole) -> impl Iterator<Item = &Link> {
        self.links.iter().filter(move |l| l.consumer == role)
    }

    /// The nodes that consume `topic` through a link.
    pub fn consumers_of(&self, topic: Topic) -> impl Iterator<Item = NodeRole> + '_ {
        self.links
            .iter()
            .filter(move |l| l.topic == topic)
            .map(|l| l.consumer)
    }

    /// Whether `role` runs in frame `k`: its rate group's frames, and every node on the end tick.
    #[must_use]
    pub fn runs(&self, role: NodeRole, k: u64) -> bool {
        k == self.last_frame || self.in_rate_group(role, k)
    }

    /// The step-core nodes that run in frame `k`, in the order they step: data-flow order, each
    /// rung by the one before it (the first by the scheduler, the last rings the scheduler).
    pub fn chain(&self, k: u64) -> impl Iterator<Item = NodeRole> + '_ {
        STEP_ROLES.into_iter().filter(move |r| self.runs(*r, k))
    }

    /// Who `role` rings once it has stepped frame `k`: the next node of the frame's
    /// [`chain`](Self::chain), or the scheduler after the last.
    #[must_use]
    pub fn next_in_chain(&self, role: NodeRole, k: u64) -> NodeRole {
        self.chain(k)
            .find(|r| *r > role)
            .unwrap_or(NodeRole::Scheduler)
    }

    /// How many frames strictly between `a` and `b` `role` is scheduled in.
    #[must_use]
    pub fn scheduled_between(&self, role: NodeRole, a: u64, b: u64) -> u64 {
        if b <= a + 1 {
            return 0;
        }
        // Rate-group frames in (a, b), and the end frame if it lies there and is not one of them.
        let group = self.group_frames_up_to(role, b - 1) - self.group_frames_up_to(role, a);
        let end = self.last_frame;
        group + u64::from(end > a && end < b && !self.in_rate_group(role, end))
    }

    /// Whether `role`, scheduled in frame `k`, has a same-tick input from a producer that runs in
    /// `k` (real time: it is woken by that producer's data, not by the scheduler).
    #[must_use]
    pub fn fed_in_frame(&self, role: NodeRole, k: u64) -> bool {
        self.inputs_of(role)
            .any(|l| l.lag == 0 && l.topic.producer().is_some_and(|p| self.runs(p, k)))
    }

    /// The newest frame ≤ `k` in which `role` ran, if any.
    #[must_use]
    pub fn last_run(&self, role: NodeRole, k: u64) -> u64 {
        if k == self.last_frame {
            k
        } else {
            // The rate group's first frame is one the node runs in, so the newest run is on
            // that group's grid.
            let (start, d) = self.segment(role, k);
            start + (k - start) / d * d
        }
    }

    /// The upstream frame released to the link's consumer in frame `k`, or [`NO_RELEASE`].
    #[must_use]
    pub fn release(&self, link: &Link, k: u64) -> u64 {
        let Some(producer) = link.topic.producer() else {
            return NO_RELEASE;
        };
        match k.checked_sub(u64::from(link.lag)) {
            Some(at) => self.last_run(producer, at),
            None => NO_RELEASE,
        }
    }

    /// Simulated time of frame `k`, ns.
    #[must_use]
    pub fn time_ns(&self, k: u64) -> i64 {
        (k.saturating_mul(self.base_dt_ns)).min(i64::MAX as u64) as i64
    }

    /// The frame time a core of `role` is given in frame `k`, `previous` being its last stepped frame.
    #[must_use]
    pub fn frame_time(&self, role: NodeRole, k: u64, previous: Option<u64>) -> FrameTime {
        let dt_frames = match previous {
            Some(p) => k.saturating_sub(p),
            None => u64::from(self.divider_at(role, k)),
        };
        FrameTime {
            frame: k,
            t: self.time_ns(k) as f64 * 1e-9,
            dt: (dt_frames * self.base_dt_ns) as f64 * 1e-9,
        }
    }

    /// The tick of frame `k`, stamped (publish wall time left 0), every link released as if it
    /// had no network model: [`Releases::tick`](super::Releases::tick) fills in the modelled ones.
    #[must_use]
    pub fn tick(&self, k: u64) -> Tick {
        let mut t = Tick::blank(NodeRole::Scheduler);
        let h: &mut Header = t.header_mut();
        h.frame = k;
        h.seq = k;
        h.sample_time_ns = self.time_ns(k);
        h.flags = aeroloop_schemas::flags::VALID;
        t.dt_ns = self.base_dt_ns;
        t.run_mask = NODE_ROLES
            .iter()
            .filter(|r| self.runs(**r, k))
            .fold(0, |m, r| m | r.bit());
        t.tick_flags = if k == self.last_frame { TICK_END } else { 0 };
        for (slot, link) in t.links.iter_mut().zip(&self.links) {
            // Without a model: new when the newest frame moved on since the tick before, held
            // otherwise, never delayed (the link models' own codes, for the same reading).
            let frame = self.release(link, k);
            let before = k
                .checked_sub(1)
                .map_or(NO_RELEASE, |p| self.release(link, p));
            *slot = LinkRelease {
                topic: link.topic as u16,
                consumer: link.consumer as u16,
                status: if frame != NO_RELEASE && frame != before {
                    link_status::NEW
                } else {
                    link_status::HELD
                },
                link_flags: 0,
                frame,
                delay_ticks: 0,
            };
        }
        t.link_count = self.links.len() as u32;
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::Validate;

    fn scalar(dividers: [u32; 6]) -> Topology {
        Topology::new(1000.0, dividers, standard_links(), 1.0).unwrap()
    }

    #[test]
    fn a_node_moved_to_its_slower_group_runs_there_from_that_frame_in_every_copy_alike() {
        let t = scalar([1, 1, 10, 10, 1, 1])
            .with_slower_rate(NodeRole::Controller, 20)
            .unwrap();
        // Sized for the slower group from the start, moved by nobody yet.
        assert_eq!(t.max_divider(NodeRole::Controller), 20);
        assert_eq!(t.slower_divider(NodeRole::Controller), Some(20));
        assert_eq!(t.slowed_from(NodeRole::Controller), None);
        let copy = t.clone();
        assert!(t.runs(NodeRole::Controller, 40));
        // Moved from frame 30 (a frame of its 10-frame group): 30, 50, 70, …
        assert!(t.slow_down(NodeRole::Controller, 30));
        let ran: Vec<u64> = (0..=90)
            .filter(|k| t.runs(NodeRole::Controller, *k))
            .collect();
        assert_eq!(ran, [0, 10, 20, 30, 50, 70, 90]);
        assert_eq!(t.divider_at(NodeRole::Controller, 29), 10);
        assert_eq!(t.divider_at(NodeRole::Controller, 30), 20);
        // Its consumer is released its newest command: that of frame 30 until 50.
        let to_actuator = *t
            .links()
            .iter()
            .find(|l| l.topic == Topic::ActuatorCommand && l.consumer == NodeRole::Actuator)
            .expect("the command link");
        assert_eq!(t.release(&to_actuator, 45), 30);
        assert_eq!(t.release(&to_actuator, 50), 50);
        // Frames of its group in (20, 71): 30, 50, 70; in (0, 25): 10, 20.
        assert_eq!(t.scheduled_between(NodeRole::Controller, 20, 71), 3);
        assert_eq!(t.scheduled_between(NodeRole::Controller, 0, 25), 2);
        assert_eq!(t.frame_time(NodeRole::Controller, 50, Some(30)).dt, 0.02);
        // Once: the same frame again is no change, another is refused.
        assert!(t.slow_down(NodeRole::Controller, 30));
        assert!(!t.slow_down(NodeRole::Controller, 60));
        assert_eq!(t.slowed_from(NodeRole::Controller), Some(30));
        // A copy that takes up the tick carrying it agrees frame for frame; one moved by no
        // tick does not.
        assert_ne!(copy, t);
        let mut tick = t.tick(31);
        tick.slowed_from[NodeRole::Controller as usize] = 30;
        assert!(copy.take_up(&tick));
        assert!(!copy.take_up(&tick), "taken up once");
        assert_eq!(copy, t);
        // Not inside the run, or a node without a slower group: nothing moves.
        let other = scalar([1, 1, 10, 10, 1, 1])
            .with_slower_rate(NodeRole::Controller, 20)
            .unwrap();
        assert!(!other.slow_down(NodeRole::Controller, 0));
        assert!(!other.slow_down(NodeRole::Controller, 1000));
        assert!(!other.slow_down(NodeRole::Estimator, 30));
    }

    #[test]
    fn a_slower_group_must_be_slower_and_for_a_node_without_a_schedule() {
        let refused = |r: Result<Topology, TopologyError>| match r {
            Err(TopologyError::SlowerRate { reason, .. }) => reason,
            other => panic!("{other:?}"),
        };
        let t = || scalar([1, 1, 10, 10, 1, 1]);
        assert!(refused(t().with_slower_rate(NodeRole::Scheduler, 2)).contains("every tick"));
        assert!(refused(t().with_slower_rate(NodeRole::Controller, 10)).contains("larger"));
        let scheduled = t()
            .with_rate_schedule(
                NodeRole::Controller,
                vec![RateChange {
                    frame: 100,
                    divider: 20,
                }],
            )
            .unwrap();
        assert!(refused(scheduled.with_slower_rate(NodeRole::Controller, 40)).contains("schedule"));
    }

    #[test]
    fn rate_groups_and_newest_sample_release() {
        // Controller and estimator at 100 Hz, the rest at 1 kHz.
        let t = scalar([1, 1, 10, 10, 1, 1]);
        assert_eq!(t.last_frame(), 1000);
        assert!(t.runs(NodeRole::Controller, 20) && !t.runs(NodeRole::Controller, 21));
        assert!(
            t.runs(NodeRole::Controller, 1000),
            "everyone runs on the end tick"
        );
        let cmd = Link {
            topic: Topic::ActuatorCommand,
            consumer: NodeRole::Actuator,
            lag: 0,
        };
        assert_eq!(t.release(&cmd, 27), 20);
        assert_eq!(t.release(&cmd, 30), 30);
        let surf = Link {
            topic: Topic::SurfacePositions,
            consumer: NodeRole::Plant,
            lag: 1,
        };
        assert_eq!(t.release(&surf, 0), NO_RELEASE);
        assert_eq!(t.release(&surf, 5), 4);
        let tick = t.tick(27);
        assert!(tick.validate().is_ok());
        assert_eq!(
            tick.release(Topic::ActuatorCommand, NodeRole::Actuator),
            Some(20)
        );
        assert_eq!(
            tick.release(Topic::SurfacePositions, NodeRole::Plant),
            Some(26)
        );
        assert!(tick.runs(NodeRole::Plant) && !tick.runs(NodeRole::Estimator));
        assert!(!tick.is_end() && t.tick(1000).is_end());
        assert_eq!(tick.header.sample_time_ns, 27_000_000);
    }

    #[test]
    fn frame_time_counts_from_the_previous_step() {
        let t = scalar([1, 1, 10, 10, 1, 1]);
        let ft = t.frame_time(NodeRole::Controller, 30, Some(20));
        assert_eq!(ft.frame, 30);
        assert!((ft.t - 0.03).abs() < 1e-15 && (ft.dt - 0.01).abs() < 1e-15);
        assert!((t.frame_time(NodeRole::Controller, 0, None).dt - 0.01).abs() < 1e-15);
    }

    #[test]
    fn the_chain_steps_the_scheduled_nodes_in_data_flow_order() {
        let t = scalar([1, 1, 10, 10, 1, 1]);
        let chain = |k| t.chain(k).collect::<Vec<_>>();
        assert_eq!(
            chain(10),
            vec![
                NodeRole::Plant,
                NodeRole::Estimator,
                NodeRole::Controller,
                NodeRole::Actuator
            ]
        );
        assert_eq!(chain(11), vec![NodeRole::Plant, NodeRole::Actuator]);
        assert_eq!(t.next_in_chain(NodeRole::Plant, 11), NodeRole::Actuator);
        assert_eq!(t.next_in_chain(NodeRole::Plant, 10), NodeRole::Estimator);
        assert_eq!(t.next_in_chain(NodeRole::Actuator, 11), NodeRole::Scheduler);
        // Real time: the estimator, controller and actuator of frame 10 are fed by their
        // producers; in frame 11 the actuator's command is older, so nothing feeds it.
        assert!(!t.fed_in_frame(NodeRole::Plant, 10));
        assert!(t.fed_in_frame(NodeRole::Actuator, 10));
        assert!(!t.fed_in_frame(NodeRole::Actuator, 11));
        // Frames of the controller's rate group (every 10th) strictly between 10 and 45.
        assert_eq!(t.scheduled_between(NodeRole::Controller, 10, 45), 3);
        assert_eq!(t.scheduled_between(NodeRole::Plant, 10, 11), 0);
        assert_eq!(t.scheduled_between(NodeRole::Plant, 10, 14), 3);
        // The end frame counts for everyone.
        assert_eq!(t.scheduled_between(NodeRole::Controller, 990, 1001), 1);
        // A frame where no step core runs has an empty chain.
        let sparse = scalar([1, 2, 2, 2, 2, 1]);
        assert_eq!(sparse.chain(3).count(), 0);
    }

    /// The controller at 1 kHz, then every 10th frame from frame 503 (phase-aligned there), then
    /// every 4th from frame 600, in a run of 1000 frames.
    fn scheduled() -> Topology {
        scalar([1; 6])
            .with_rate_schedule(
                NodeRole::Controller,
                vec![
                    RateChange {
                        frame: 503,
                        divider: 10,
                    },
                    RateChange {
                        frame: 600,
                        divider: 4,
                    },
                ],
            )
            .unwrap()
    }

    #[test]
    fn a_rate_schedule_is_piecewise_and_phase_aligned_at_each_change() {
        let t = scheduled();
        let c = NodeRole::Controller;
        let runs: Vec<u64> = (495..=620).filter(|k| t.runs(c, *k)).collect();
        assert_eq!(
            runs,
            [
                495, 496, 497, 498, 499, 500, 501, 502, 503, 513, 523, 533, 543, 553, 563, 573,
                583, 593, 600, 604, 608, 612, 616, 620
            ]
        );
        assert!(t.runs(c, 1000) && !t.runs(c, 999) && t.runs(c, 996));
        assert_eq!(
            (
                t.divider_at(c, 502),
                t.divider_at(c, 503),
                t.divider_at(c, 700)
            ),
            (1, 10, 4)
        );
        assert_eq!((t.max_divider(c), t.min_divider(c)), (10, 1));
        // Releases to the actuator follow the newest controller frame of each group.
        let cmd = Link {
            topic: Topic::ActuatorCommand,
            consumer: NodeRole::Actuator,
            lag: 0,
        };
        assert_eq!(t.release(&cmd, 502), 502);
        assert_eq!(t.release(&cmd, 512), 503);
        assert_eq!(t.release(&cmd, 599), 593);
        assert_eq!(t.release(&cmd, 603), 600);
        assert_eq!(t.release(&cmd, 1000), 1000);
        // Scheduled frames strictly between two frames, across the changes: 498..=502 (5),
        // 503, 513, …, 593 (10), 600, 604 (2).
        assert_eq!(t.scheduled_between(c, 497, 606), 5 + 10 + 2);
        assert_eq!(t.scheduled_between(c, 503, 513), 0);
        assert_eq!(t.scheduled_between(c, 502, 504), 1);
        // 992, 996 and the end frame 1000 (also on the group's grid, counted once).
        assert_eq!(t.scheduled_between(c, 990, 1001), 3);
        // Every count agrees with counting `runs`.
        for (a, b) in [(0, 1000), (400, 650), (503, 600), (599, 601), (10, 1001)] {
            let counted = (a + 1..b).filter(|k| t.runs(c, *k)).count() as u64;
            assert_eq!(t.scheduled_between(c, a, b), counted, "({a}, {b})");
        }
        // The chain and the tick's run mask follow.
        assert_eq!(
            t.chain(513).collect::<Vec<_>>(),
            vec![
                NodeRole::Plant,
                NodeRole::Estimator,
                NodeRole::Controller,
                NodeRole::Actuator
            ]
        );
        assert!(!t.chain(514).any(|r| r == c) && !t.tick(514).runs(c));
        // A first step after the change is given the new period; later ones count frames.
        assert!((t.frame_time(c, 503, None).dt - 0.01).abs() < 1e-15);
        assert!((t.frame_time(c, 503, Some(502)).dt - 0.001).abs() < 1e-15);
        assert!((t.frame_time(c, 513, Some(503)).dt - 0.01).abs() < 1e-15);
        // Queues: the actuator may see up to 1 command per its step (+1 for the end, +2 for the
        // controller's changes); the controller, once every 10th frame, up to 10 + 1 estimates.
        assert_eq!(t.samples_between_steps(), 11);
    }

    #[test]
    fn without_a_schedule_the_rate_group_is_the_divider() {
        let plain = scalar([1, 1, 10, 10, 1, 1]);
        let empty = plain
            .clone()
            .with_rate_schedule(NodeRole::Controller, Vec::new())
            .unwrap();
        assert_eq!(plain, empty);
        assert_eq!(plain.samples_between_steps(), 11);
        assert_eq!(plain.max_divider(NodeRole::Estimator), 10);
        assert_eq!(plain.divider_at(NodeRole::Estimator, 999), 10);
    }

    #[test]
    fn bad_rate_schedules_are_refused() {
        let change = |frame, divider| RateChange { frame, divider };
        let refused = |role, changes| {
            matches!(
                scalar([1; 6]).with_rate_schedule(role, changes),
                Err(TopologyError::RateSchedule { .. })
            )
        };
        assert!(refused(NodeRole::Controller, vec![change(10, 0)]));
        assert!(refused(NodeRole::Controller, vec![change(0, 2)]));
        assert!(refused(
            NodeRole::Controller,
            vec![change(20, 2), change(20, 3)]
        ));
        assert!(refused(
            NodeRole::Controller,
            vec![change(30, 2), change(20, 3)]
        ));
        assert!(refused(NodeRole::Controller, vec![change(1000, 2)]));
        assert!(refused(NodeRole::Logger, vec![change(10, 1)]));
        assert!(refused(NodeRole::Scheduler, vec![change(10, 1)]));
        assert!(!refused(NodeRole::Plant, vec![change(999, 3)]));
    }

    #[test]
    fn bad_topologies_are_refused() {
        let backward = vec![Link {
            topic: Topic::SurfacePositions,
            consumer: NodeRole::Plant,
            lag: 0,
        }];
        assert_eq!(
            Topology::new(1e3, [1; 6], backward, 1.0),
            Err(TopologyError::AgainstDataFlow {
                topic: Topic::SurfacePositions,
                consumer: NodeRole::Plant
            })
        );
        assert_eq!(
            Topology::new(0.0, [1; 6], vec![], 1.0),
            Err(TopologyError::BaseRate(0.0))
        );
        assert_eq!(
            Topology::new(1e3, [1, 0, 1, 1, 1, 1], vec![], 1.0),
            Err(TopologyError::Divider(NodeRole::Plant))
        );
        assert_eq!(
            Topology::new(1e3, [1; 6], vec![], 0.0),
            Err(TopologyError::Duration(0.0))
        );
        let hb = vec![Link {
            topic: Topic::Heartbeat,
            consumer: NodeRole::Plant,
            lag: 0,
        }];
        assert_eq!(
            Topology::new(1e3, [1; 6], hb, 1.0),
            Err(TopologyError::NoProducer(Topic::Heartbeat))
        );
    }
}
