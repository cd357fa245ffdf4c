//! The per-link state machine: which upstream frame a link's consumer sees at each tick.
//!
//! Stepped once per tick, in order from tick 0, with the producer's frame made available that
//! tick (if any). A frame sent at tick `s` gets its delay — known part, unknown draw (correlated
//! with the previous), transmission time — rounded up to whole ticks, then waits for the link's
//! next bus slot: it arrives at tick `a ≥ s`. Unless it is lost (the loss model, a cut at `s` or
//! at `a`, or later than `max_delay_s`), it joins the frames in flight; a duplicate, when drawn,
//! joins them with a delay of its own. At each tick the frames due are settled by the link's
//! [`Policy`]: the consumer is given one of them ([`LinkStatus::New`], [`LinkStatus::Reordered`],
//! [`LinkStatus::Duplicate`]) or keeps the frame it had ([`LinkStatus::Held`], or
//! [`LinkStatus::Lost`] when a frame due now was lost).
//!
//! Everything the machine keeps — the frames in flight, the correlation's previous delay, the
//! Gilbert–Elliott state — is a function of the seed, the link and the ticks stepped so far, so
//! the scheduler and the in-process runner compute the same releases. The frames in flight live
//! in a buffer sized at build from the longest delay and the producer's rate divider
//! ([`LinkModel::max_in_flight`]): a step never allocates.
use super::config::{ticks, LinkPlan, Phase, Policy};
use super::delay::Correlation;
use super::generator::{Generator, Purpose};
use super::loss::LossChannel;
use aeroloop_schemas::{NodeRole, Topic, NO_RELEASE};

/// What a link gave its consumer at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum LinkStatus {
    /// A frame newer than the one delivered before arrived and is delivered.
    New = 0,
    /// Nothing arrived: the frame delivered before stays (none yet at the start).
    Held = 1,
    /// A frame due now was lost (by the loss model, a cut, `max_delay_s`, or dropped as older
    /// by the `drop_older` policy): the frame delivered before stays.
    Lost = 2,
    /// A frame older than the one delivered before arrived after it and is delivered (policy
    /// `newest`).
    Reordered = 3,
    /// A frame the consumer was already given arrived again (its duplicate) and is delivered
    /// (policy `newest`).
    Duplicate = 4,
}

impl LinkStatus {
    /// The status as a number, for the tick and the log.
    #[must_use]
    pub fn code(self) -> u16 {
        self as u16
    }

    /// The status's name, as in the log's summary.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            LinkStatus::New => "new",
            LinkStatus::Held => "held",
            LinkStatus::Lost => "lost",
            LinkStatus::Reordered => "reordered",
            LinkStatus::Duplicate => "duplicate",
        }
    }

    /// Whether a frame was delivered at this tick (new, reordered or duplicate).
    #[must_use]
    pub fn delivered(self) -> bool {
        matches!(
            self,
            LinkStatus::New | LinkStatus::Reordered | LinkStatus::Duplicate
        )
    }
}

/// What the link's consumer sees at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Release {
    /// The upstream frame the consumer sees: delivered now, or the one delivered before; `None`
    /// until a first frame arrives.
    pub frame: Option<u64>,
    /// How the consumer came to see it.
    pub status: LinkStatus,
    /// The network delay `frame` arrived with, ticks from the tick it was sent (for a link with
    /// lag 1, one tick after it was made) to the tick it was delivered; 0 while `frame` is `None`.
    pub delay_ticks: u64,
}

impl Release {
    /// The frame as a tick's link table carries it ([`NO_RELEASE`] for none).
    #[must_use]
    pub fn tick_frame(&self) -> u64 {
        self.frame.unwrap_or(NO_RELEASE)
    }
}

/// Why a link model cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LinkBuildError {
    /// The producer's rate divider is zero.
    #[error("the producer's rate divider must be at least 1")]
    Divider,
    /// The longest delay holds more frames in flight than a link keeps.
    #[error("the longest delay ({ticks} ticks) holds {entries} frames in flight, more than {MAX_IN_FLIGHT}: shorten max_delay_s or lower the base rate")]
    TooManyInFlight {
        /// The longest delay, ticks.
        ticks: u64,
        /// Frames (originals and duplicates) it may hold in flight.
        entries: u64,
    },
}

/// The most frames (originals and duplicates) one link may hold in flight.
pub const MAX_IN_FLIGHT: u64 = 1 << 16;

/// One frame (or its duplicate) in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct InFlight {
    frame: u64,
    sent: u64,
    /// The tick it arrives, or, when lost, the tick it would have (its loss shows then).
    due: u64,
    lost: bool,
    /// The consumer has been given this frame already (by the other copy).
    seen: bool,
}

/// Sets up a [`LinkModel`] from a [`LinkPlan`].
#[derive(Debug, Clone)]
pub struct LinkModelBuilder<'a> {
    plan: &'a LinkPlan,
    seed: u64,
    link_index: u64,
    producer_divider: u32,
    sample_bytes: Option<usize>,
}

impl LinkModelBuilder<'_> {
    /// The run's seed (`[run] seed`); default 0.
    #[must_use]
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The link's index in the run's link table (the topology's); default 0. With the seed it
    /// keys the link's random numbers.
    #[must_use]
    pub fn link_index(mut self, index: u64) -> Self {
        self.link_index = index;
        self
    }

    /// The producer's rate divider (the smallest, if its rate group changes); default 1. Sizes
    /// the frames in flight.
    #[must_use]
    pub fn producer_divider(mut self, divider: u32) -> Self {
        self.producer_divider = divider;
        self
    }

    /// The size of a sample on the link, bytes (its transmission time over the bandwidth);
    /// default the topic's sample size ([`super::sample_bytes`]).
    #[must_use]
    pub fn sample_bytes(mut self, bytes: usize) -> Self {
        self.sample_bytes = Some(bytes);
        self
    }

    /// The model, its buffer of frames in flight allocated.
    pub fn create(self) -> Result<LinkModel, LinkBuildError> {
        if self.producer_divider == 0 {
            return Err(LinkBuildError::Divider);
        }
        let plan = self.plan.clone();
        let sample_bytes = self.sample_bytes.unwrap_or(plan.sample_bytes);
        // The longest delay: the largest phase bound, the cap where a phase is unbounded
        // (validation requires one there) or smaller.
        let bound = plan
            .phases
            .iter()
            .map(|p| p.bound_ticks(plan.dt_ns, sample_bytes))
            .try_fold(0u64, |m, b| b.map(|b| m.max(b)));
        let max_ticks = match (bound, plan.cap_ticks) {
            (Some(b), Some(c)) => b.min(c),
            (Some(b), None) => b,
            (None, Some(c)) => c,
            (None, None) => 0, // refused by validation; nothing would be bounded
        };
        // Frames sent within the longest delay, one every divider ticks, plus the end frame
        // (every node runs on the end tick); each may have a duplicate.
        let frames = max_ticks / u64::from(self.producer_divider) + 2;
        let entries = 2 * frames;
        if entries > MAX_IN_FLIGHT {
            return Err(LinkBuildError::TooManyInFlight {
                ticks: max_ticks,
                entries,
            });
        }
        Ok(LinkModel {
            generator: Generator::new(self.seed, self.link_index),
            in_flight: Vec::with_capacity(entries as usize),
            capacity: entries as usize,
            max_ticks,
            producer_divider: self.producer_divider,
            sample_bytes,
            phase: 0,
            correlation: Correlation::new(),
            channel: LossChannel::default(),
            shown: None,
            next_tick: 0,
            overflows: 0,
            plan,
        })
    }
}

/// The network of one link, stepped once per tick. See the module doc for the model.
///
/// Call contract: [`LinkModel::builder`] from a plan checked against the run; then
/// [`LinkModel::step`] once per tick `k = 0, 1, 2, …` in order, with the producer's frame made
/// available at `k` — `Some(k − lag)` when the producer runs at `k − lag`, `None` otherwise.
/// `step` never allocates, blocks or reads a clock; the same plan, seed, index and steps give the
/// same releases.
#[derive(Debug, Clone)]
pub struct LinkModel {
    plan: LinkPlan,
    generator: Generator,
    in_flight: Vec<InFlight>,
    capacity: usize,
    max_ticks: u64,
    producer_divider: u32,
    sample_bytes: usize,
    /// The phase (initial parameters or a change) in force.
    phase: usize,
    correlation: Correlation,
    channel: LossChannel,
    /// The frame the consumer sees, and the delay it arrived with.
    shown: Option<(u64, u64)>,
    next_tick: u64,
    overflows: u64,
}

impl LinkModel {
    /// Starts building the model of `plan`.
    #[must_use]
    pub fn builder(plan: &LinkPlan) -> LinkModelBuilder<'_> {
        LinkModelBuilder {
            plan,
            seed: 0,
            link_index: 0,
            producer_divider: 1,
            sample_bytes: None,
        }
    }

    /// The link's topic.
    #[must_use]
    pub fn topic(&self) -> Topic {
        self.plan.topic
    }

    /// The link's consumer.
    #[must_use]
    pub fn consumer(&self) -> NodeRole {
        self.plan.consumer
    }

    /// The longest delay a delivered frame can have, ticks (bus wait included).
    #[must_use]
    pub fn max_delay_ticks(&self) -> u64 {
        self.max_ticks
    }

    /// The most frames (originals and duplicates) the link holds in flight: its buffer, sized
    /// `2·(max_delay_ticks / producer_divider + 2)`.
    #[must_use]
    pub fn max_in_flight(&self) -> usize {
        self.capacity
    }

    /// How many of the producer's frames the consumer must keep so that a frame the link
    /// delivers is still there when the consumer next steps: the frames the producer makes
    /// between a frame's making and the consumer's step after its delivery,
    /// `(max_delay_ticks + lag + consumer_divider − 1) / producer_divider + 2` (the end frame
    /// counted). A frame the consumer was given before its last step is latched already and
    /// needs no history.
    #[must_use]
    pub fn history_needed(&self, lag: u32, consumer_divider: u32) -> usize {
        let span = self.max_ticks + u64::from(lag) + u64::from(consumer_divider.max(1)) - 1;
        (span / u64::from(self.producer_divider) + 2) as usize
    }

    /// Frames refused because the buffer was full (the call contract broken: the producer sent
    /// more often than its divider); each counts as lost.
    #[must_use]
    pub fn overflows(&self) -> u64 {
        self.overflows
    }

    /// Steps the link through tick `k` (the next tick: 0, 1, 2, …), the producer's frame
    /// `produced` made available at `k` if any, and says what the consumer sees at `k`.
    #[must_use]
    pub fn step(&mut self, k: u64, produced: Option<u64>) -> Release {
        debug_assert_eq!(k, self.next_tick, "ticks are stepped in order from 0");
        self.next_tick = k + 1;
        while self
            .plan
            .phases
            .get(self.phase + 1)
            .is_some_and(|p| p.from <= k)
        {
            self.phase += 1;
        }
        let refused = produced.is_some_and(|f| !self.send(k, f));
        self.settle(k, refused)
    }

    fn in_cut(&self, tick: u64) -> bool {
        self.plan
            .cuts
            .iter()
            .any(|&(from, until)| from <= tick && tick < until)
    }

    /// When a frame sent at `k` with a delay of `delay_s` arrives: its tick, and whether it is
    /// within `max_delay_s` (if not, the tick at which the receiver gives up on it).
    fn arrival(&self, k: u64, delay_s: f64, phase: &Phase) -> (u64, bool) {
        let mut at = k.saturating_add(ticks(delay_s, self.plan.dt_ns));
        if let Some(bus) = &phase.bus {
            at = bus.deliver_at(at);
        }
        match self.plan.cap_ticks {
            Some(cap) if at - k > cap => (k + cap, false),
            _ => (at, true),
        }
    }

    /// Sends frame `f` at tick `k`; false if the buffer had no room.
    fn send(&mut self, k: u64, f: u64) -> bool {
        let phase = &self.plan.phases[self.phase];
        let g = &self.generator;
        // The channel moves on with every frame sent, lost or not.
        let dropped = self.channel.lost(&phase.loss, g, f);
        let fixed = phase.known_s + phase.transmission_s(self.sample_bytes);
        let unknown = match &phase.unknown {
            Some(d) => {
                let fresh = d.sample(&mut g.at(f, Purpose::Delay));
                self.correlation.next(phase.correlation, fresh)
            }
            None => 0.0,
        };
        let (due, on_time) = self.arrival(k, fixed + unknown, phase);
        let lost = dropped || !on_time || self.in_cut(k) || self.in_cut(due);
        let copy =
            (!lost && phase.duplicate > 0.0 && g.uniform(f, Purpose::Duplicate) < phase.duplicate)
                .then(|| {
                    // The copy's own draw, correlated with the original's delay.
                    let unknown = match &phase.unknown {
                        Some(d) => {
                            let fresh = d.sample(&mut g.at(f, Purpose::DuplicateDelay));
                            self.correlation.peek(phase.correlation, fresh)
                        }
                        None => 0.0,
                    };
                    self.arrival(k, fixed + unknown, phase)
                })
                // A copy that misses its time or meets a cut is simply gone: the original counts.
                .filter(|&(at, on_time)| on_time && !self.in_cut(at));
        if self.in_flight.len() >= self.capacity {
            self.overflows += 1;
            return false;
        }
        self.in_flight.push(InFlight {
            frame: f,
            sent: k,
            due,
            lost,
            seen: false,
        });
        if let Some((at, _)) = copy {
            if self.in_flight.len() < self.capacity {
                self.in_flight.push(InFlight {
                    frame: f,
                    sent: k,
                    due: at,
                    lost: false,
                    seen: false,
                });
            }
        }
        true
    }

    /// Marks every copy of `frame` still in flight as one the consumer has been given (or, with
    /// `drop_older`, has lost already).
    fn mark_seen(&mut self, frame: u64) {
        for e in self.in_flight.iter_mut().filter(|e| e.frame == frame) {
            e.seen = true;
        }
    }

    /// Settles the frames due at `k` by the policy; `refused`: a frame sent now found no room.
    fn settle(&mut self, k: u64, refused: bool) -> Release {
        let shown = self.shown.map(|(f, _)| f);
        let mut lost = refused;
        let mut best: Option<InFlight> = None;
        for i in 0..self.in_flight.len() {
            let e = self.in_flight[i];
            if e.due > k {
                continue;
            }
            if e.lost {
                lost = true;
                continue;
            }
            let eligible = match self.plan.policy {
                Policy::Newest => true,
                Policy::DropOlder => shown.is_none_or(|s| e.frame > s),
            };
            if !eligible {
                // A late frame the consumer never had is lost to it, once: its other copy, if
                // still to come, is then nothing, like a late copy of a frame it had.
                if !e.seen {
                    lost = true;
                    self.mark_seen(e.frame);
                }
                continue;
            }
            // The newest frame of those arriving together; of its copies, one not yet seen.
            let better = best.is_none_or(|b| e.frame > b.frame || (e.frame == b.frame && b.seen));
            if better {
                best = Some(e);
            }
        }
        self.in_flight.retain(|e| e.due > k);
        let Some(e) = best else {
            let (frame, delay_ticks) = self.shown.map_or((None, 0), |(f, d)| (Some(f), d));
            return Release {
                frame,
                status: if lost {
                    LinkStatus::Lost
                } else {
                    LinkStatus::Held
                },
                delay_ticks,
            };
        };
        let status = match shown {
            _ if e.seen => LinkStatus::Duplicate,
            Some(s) if e.frame == s => LinkStatus::Duplicate,
            Some(s) if e.frame < s => LinkStatus::Reordered,
            _ => LinkStatus::New,
        };
        self.mark_seen(e.frame);
        let delay_ticks = k - e.sent;
        self.shown = Some((e.frame, delay_ticks));
        Release {
            frame: Some(e.frame),
            status,
            delay_ticks,
        }
    }
}
