//! The `[[link]]` description: what a scenario says about the network between a producer and
//! one consumer, its checks, and its resolution into a [`LinkPlan`] for one run.
//!
//! A frame's delay is the known part plus the unknown part (study 003's networked loop): the
//! known part is `known_delay_s` and the wait for the link's bus slot, the unknown part a random
//! draw (`unknown_delay`, optionally `correlation`-ed with the previous one); the sample's
//! transmission time, its size over `bandwidth_bytes_per_s`, is added. Frames may be lost
//! (`loss`), duplicated (`duplicate`) or cut off (`cut`), and any of these may change at given
//! times (`[[link.change]]`).
//!
//! Checks come in three layers, so a scenario loader can report every problem at once, each by
//! its key: [`LinkSpec::validate`] (values alone), [`LinkSpec::plan`] (against the run: its base
//! tick and length, and the empirical files, read there) and [`check_links`] (against the links
//! the topology has).
use super::bus::{ns, BusSchedule, BusSpec};
use super::delay::{Delay, DelaySpec};
use super::loss::LossSpec;
use aeroloop_schemas::{DataSample, Inputs, Latest, NodeRole, Topic, Visit};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::path::Path;

/// One problem with one value of a `[[link]]`, keyed relative to the link (`"known_delay_s"`,
/// `"change[1].loss.p"`) until placed in the scenario with [`LinkConfigError::within`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct LinkConfigError {
    /// The offending key, dotted, array elements by index.
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl LinkConfigError {
    /// An error for `key`.
    #[must_use]
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        LinkConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with its key placed under `parent` (`"p"` within `"loss"` is `"loss.p"`).
    #[must_use]
    pub fn within(mut self, parent: &str) -> Self {
        if !parent.is_empty() {
            self.key = format!("{parent}.{}", self.key);
        }
        self
    }
}

fn within_all(
    errors: Vec<LinkConfigError>,
    parent: &str,
) -> impl Iterator<Item = LinkConfigError> + '_ {
    errors.into_iter().map(move |e| e.within(parent))
}

pub(super) fn check_finite_at_least(out: &mut Vec<LinkConfigError>, key: &str, v: f64, min: f64) {
    if !(v.is_finite() && v >= min) {
        out.push(LinkConfigError::new(
            key,
            format!("must be finite and >= {min}, got {v}"),
        ));
    }
}

pub(super) fn check_positive(out: &mut Vec<LinkConfigError>, key: &str, v: f64) {
    if !(v.is_finite() && v > 0.0) {
        out.push(LinkConfigError::new(
            key,
            format!("must be finite and > 0, got {v}"),
        ));
    }
}

pub(super) fn check_probability(out: &mut Vec<LinkConfigError>, key: &str, v: f64) {
    if !(0.0..=1.0).contains(&v) {
        out.push(LinkConfigError::new(
            key,
            format!("must be a probability in [0, 1], got {v}"),
        ));
    }
}

fn check_correlation(out: &mut Vec<LinkConfigError>, key: &str, v: f64) {
    if !(0.0..1.0).contains(&v) {
        out.push(LinkConfigError::new(
            key,
            format!("must be in [0, 1), got {v}"),
        ));
    }
}

fn check_bandwidth(out: &mut Vec<LinkConfigError>, key: &str, v: f64) {
    // `inf` is allowed: no transmission time.
    if v.is_nan() || v <= 0.0 {
        out.push(LinkConfigError::new(
            key,
            format!("must be > 0 bytes/s, got {v}"),
        ));
    }
}

/// What a consumer is given when frames arrive out of order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Policy {
    /// The newest arrival is delivered, even a frame older than the one last delivered (it is
    /// flagged reordered): a receiver that keeps whatever came last.
    #[default]
    Newest,
    /// A frame not newer than the one last delivered is dropped (a late original is flagged
    /// lost): a receiver that checks sequence numbers.
    DropOlder,
}

/// A window in which the link is cut: nothing is delivered, and frames sent during it are lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CutSpec {
    /// Start of the cut, s of simulated time; ≥ 0.
    pub from_s: f64,
    /// End of the cut (excluded), s; > `from_s`.
    pub until_s: f64,
}

/// `[[link.change]]`: from `at_s` on, the given parameters replace the link's; the others stay.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChangeSpec {
    /// When the change applies, s of simulated time: to frames sent from the first tick at or
    /// after it. Changes in time order, each after the one before.
    pub at_s: f64,
    /// A new known delay, s.
    #[serde(default)]
    pub known_delay_s: Option<f64>,
    /// A new unknown delay.
    #[serde(default)]
    pub unknown_delay: Option<DelaySpec>,
    /// A new correlation of the unknown delay.
    #[serde(default)]
    pub correlation: Option<f64>,
    /// A new loss model (`{ kind = "none" }` ends loss).
    #[serde(default)]
    pub loss: Option<LossSpec>,
    /// A new duplication probability.
    #[serde(default)]
    pub duplicate: Option<f64>,
    /// A new bandwidth, bytes/s.
    #[serde(default)]
    pub bandwidth_bytes_per_s: Option<f64>,
    /// A new bus schedule.
    #[serde(default)]
    pub bus: Option<BusSpec>,
}

/// `[[link]]`: the network between the producer of `topic` and `consumer`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// The upstream topic.
    pub topic: Topic,
    /// The consuming node.
    pub consumer: NodeRole,
    /// What the consumer is given when frames arrive out of order; default `newest`.
    #[serde(default)]
    pub policy: Policy,
    /// The known (scheduled) delay, s; default 0, ≥ 0.
    #[serde(default)]
    pub known_delay_s: f64,
    /// The unknown (random) delay added to it; default none.
    #[serde(default)]
    pub unknown_delay: Option<DelaySpec>,
    /// Correlation of consecutive unknown delays (netem's), in [0, 1); default 0.
    #[serde(default)]
    pub correlation: f64,
    /// The longest a frame may take, s: a later one is lost (the receiver gives up on it).
    /// Required when the unknown delay is unbounded (exponential, normal, Pareto); it also
    /// bounds the frames in flight, so the consumer's history.
    #[serde(default)]
    pub max_delay_s: Option<f64>,
    /// Packet loss; default none.
    #[serde(default)]
    pub loss: LossSpec,
    /// Probability that a frame is sent twice (the copy has its own delay), in [0, 1]; default 0.
    #[serde(default)]
    pub duplicate: f64,
    /// The link's bandwidth, bytes/s: a sample's transmission time is its size over it; default
    /// none (no transmission time).
    #[serde(default)]
    pub bandwidth_bytes_per_s: Option<f64>,
    /// The bus schedule: the link delivers only in its slots; default none (any tick).
    #[serde(default)]
    pub bus: Option<BusSpec>,
    /// `[[link.cut]]`: windows in which the link is cut.
    #[serde(default)]
    pub cut: Vec<CutSpec>,
    /// `[[link.change]]`: scheduled changes, in time order.
    #[serde(default)]
    pub change: Vec<ChangeSpec>,
    /// The channels the model applies to — a sample's elements by index (a surface's command, a
    /// measurement): these arrive as the model says, the others as without a model, so a delay
    /// can be put into one loop of a multi-axis plant. Default: the whole sample.
    #[serde(default)]
    pub channels: Vec<usize>,
}

/// What a link plan is checked against: the run.
#[derive(Debug, Clone, Copy)]
pub struct LinkContext<'a> {
    /// The base tick, ns (the topology's).
    pub base_dt_ns: u64,
    /// The run's length, s.
    pub duration_s: f64,
    /// Where relative empirical-delay files are found: the scenario file's folder.
    pub base_dir: &'a Path,
}

/// The parameters in force from one tick on, resolved.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Phase {
    /// The first tick whose frames they apply to.
    pub(super) from: u64,
    pub(super) known_s: f64,
    pub(super) unknown: Option<Delay>,
    pub(super) correlation: f64,
    pub(super) loss: LossSpec,
    pub(super) duplicate: f64,
    pub(super) bandwidth: Option<f64>,
    pub(super) bus: Option<BusSchedule>,
}

impl Phase {
    /// The frame's transmission time, s.
    pub(super) fn transmission_s(&self, sample_bytes: usize) -> f64 {
        self.bandwidth.map_or(0.0, |b| sample_bytes as f64 / b)
    }

    /// The longest delay of the phase, ticks, or `None` when its unknown delay is unbounded.
    pub(super) fn bound_ticks(&self, dt_ns: u64, sample_bytes: usize) -> Option<u64> {
        let unknown = match &self.unknown {
            Some(d) => d.bound()?,
            None => 0.0,
        };
        let s = self.known_s + unknown + self.transmission_s(sample_bytes);
        Some(ticks(s, dt_ns) + self.bus.as_ref().map_or(0, BusSchedule::max_wait))
    }
}

/// A delay of `s` seconds in base ticks, rounded up: a sample cannot arrive before it was sent
/// plus its delay. Whole nanoseconds first, so 20 ms on a 1 ms tick is 20 ticks, not 21.
pub(super) fn ticks(s: f64, dt_ns: u64) -> u64 {
    ns(s).div_ceil(dt_ns)
}

/// The first tick at or after `s` seconds.
fn tick_at(s: f64, dt_ns: u64) -> u64 {
    ns(s).div_ceil(dt_ns)
}

/// A [`LinkSpec`] checked against and resolved for one run: what a
/// [`LinkModel`](super::LinkModel) is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkPlan {
    pub(super) topic: Topic,
    pub(super) consumer: NodeRole,
    pub(super) policy: Policy,
    pub(super) dt_ns: u64,
    /// `max_delay_s` in ticks.
    pub(super) cap_ticks: Option<u64>,
    /// Cut windows, ticks `[from, until)`.
    pub(super) cuts: Vec<(u64, u64)>,
    /// The initial parameters and each change's, by first tick; never empty.
    pub(super) phases: Vec<Phase>,
    /// The topic's sample size, bytes.
    pub(super) sample_bytes: usize,
    /// The channels the model applies to, bit i for channel i; 0: the whole sample.
    pub(super) channels: u64,
}

impl LinkPlan {
    /// The link's topic.
    #[must_use]
    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// The link's consumer.
    #[must_use]
    pub fn consumer(&self) -> NodeRole {
        self.consumer
    }

    /// The channels the model applies to, bit i for channel i; 0: the whole sample.
    #[must_use]
    pub fn channels(&self) -> u64 {
        self.channels
    }
}

impl LinkSpec {
    /// A link of `topic` to `consumer` with no delay, loss or schedule (a model that releases
    /// what the topology releases today).
    #[must_use]
    pub fn ideal(topic: Topic, consumer: NodeRole) -> Self {
        LinkSpec {
            topic,
            consumer,
            policy: Policy::Newest,
            known_delay_s: 0.0,
            unknown_delay: None,
            correlation: 0.0,
            max_delay_s: None,
            loss: LossSpec::None,
            duplicate: 0.0,
            bandwidth_bytes_per_s: None,
            bus: None,
            cut: Vec::new(),
            change: Vec::new(),
            channels: Vec::new(),
        }
    }

    /// Every problem of the values alone, keys relative to the link.
    #[must_use]
    pub fn validate(&self) -> Vec<LinkConfigError> {
        let mut out = Vec::new();
        check_finite_at_least(&mut out, "known_delay_s", self.known_delay_s, 0.0);
        if let Some(d) = &self.unknown_delay {
            out.extend(within_all(d.validate(), "unknown_delay"));
        }
        check_correlation(&mut out, "correlation", self.correlation);
        if let Some(m) = self.max_delay_s {
            check_positive(&mut out, "max_delay_s", m);
        }
        out.extend(within_all(self.loss.validate(), "loss"));
        check_probability(&mut out, "duplicate", self.duplicate);
        if let Some(b) = self.bandwidth_bytes_per_s {
            check_bandwidth(&mut out, "bandwidth_bytes_per_s", b);
        }
        if let Some(b) = &self.bus {
            out.extend(within_all(b.validate(), "bus"));
        }
        for (i, c) in self.cut.iter().enumerate() {
            check_finite_at_least(&mut out, &format!("cut[{i}].from_s"), c.from_s, 0.0);
            if !(c.until_s.is_finite() && c.until_s > c.from_s) {
                out.push(LinkConfigError::new(
                    format!("cut[{i}].until_s"),
                    format!("must be after from_s ({} s), got {}", c.from_s, c.until_s),
                ));
            }
        }
        for (i, c) in self.channels.iter().enumerate() {
            if self.channels[..i].contains(c) {
                out.push(LinkConfigError::new(
                    format!("channels[{i}]"),
                    format!("channel {c} is listed twice"),
                ));
            }
        }
        let mut previous: Option<f64> = None;
        for (i, c) in self.change.iter().enumerate() {
            out.extend(within_all(c.validate(previous), &format!("change[{i}]")));
            if c.at_s.is_finite() {
                previous = Some(previous.map_or(c.at_s, |p| p.max(c.at_s)));
            }
        }
        let unbounded = std::iter::once(&self.unknown_delay)
            .chain(self.change.iter().map(|c| &c.unknown_delay))
            .flatten()
            .find(|d| {
                matches!(
                    d,
                    DelaySpec::Exponential { .. }
                        | DelaySpec::Normal { .. }
                        | DelaySpec::Pareto { .. }
                )
            });
        if let (Some(d), None) = (unbounded, self.max_delay_s) {
            out.push(LinkConfigError::new(
                "max_delay_s",
                format!(
                    "is required: the {} unknown delay is unbounded, and the frames a link holds in flight must be bounded",
                    match d {
                        DelaySpec::Exponential { .. } => "exponential",
                        DelaySpec::Normal { .. } => "normal",
                        _ => "Pareto",
                    }
                ),
            ));
        }
        out
    }

    /// The link checked against the run and resolved: the empirical files read (relative to
    /// `ctx.base_dir`), the bus schedules and changes placed on the base tick, every delay
    /// checked against the run's length. Every problem, keys relative to the link.
    pub fn plan(&self, ctx: &LinkContext<'_>) -> Result<LinkPlan, Vec<LinkConfigError>> {
        let mut out = self.validate();
        if !out.is_empty() {
            return Err(out);
        }
        let dt = ctx.base_dt_ns;
        let sample_bytes = sample_bytes(self.topic);
        let resolve_delay = |d: &Option<DelaySpec>, key: &str, out: &mut Vec<LinkConfigError>| {
            d.as_ref().and_then(|d| {
                d.resolve(ctx.base_dir)
                    .map_err(|e| out.push(e.within(key)))
                    .ok()
            })
        };
        let resolve_bus = |b: &Option<BusSpec>, key: &str, out: &mut Vec<LinkConfigError>| {
            b.as_ref().and_then(|b| {
                BusSchedule::new(b, dt)
                    .map_err(|e| out.extend(within_all(e, key)))
                    .ok()
            })
        };
        let mut phases = vec![Phase {
            from: 0,
            known_s: self.known_delay_s,
            unknown: resolve_delay(&self.unknown_delay, "unknown_delay", &mut out),
            correlation: self.correlation,
            loss: self.loss,
            duplicate: self.duplicate,
            bandwidth: self.bandwidth_bytes_per_s,
            bus: resolve_bus(&self.bus, "bus", &mut out),
        }];
        for (i, c) in self.change.iter().enumerate() {
            let prefix = format!("change[{i}]");
            let mut p = phases.last().expect("the initial phase").clone();
            p.from = tick_at(c.at_s, dt);
            if let Some(v) = c.known_delay_s {
                p.known_s = v;
            }
            if c.unknown_delay.is_some() {
                p.unknown = resolve_delay(
                    &c.unknown_delay,
                    &format!("{prefix}.unknown_delay"),
                    &mut out,
                );
            }
            if let Some(v) = c.correlation {
                p.correlation = v;
            }
            if let Some(v) = c.loss {
                p.loss = v;
            }
            if let Some(v) = c.duplicate {
                p.duplicate = v;
            }
            if let Some(v) = c.bandwidth_bytes_per_s {
                p.bandwidth = Some(v);
            }
            if c.bus.is_some() {
                p.bus = resolve_bus(&c.bus, &format!("{prefix}.bus"), &mut out);
            }
            phases.push(p);
        }
        if !out.is_empty() {
            return Err(out);
        }
        // No delay may outlast the run: a frame that cannot arrive before the end says the
        // scenario is not what its author meant.
        let dt_s = dt as f64 * 1e-9;
        for (i, c) in self.change.iter().enumerate() {
            if c.at_s > ctx.duration_s {
                out.push(LinkConfigError::new(
                    format!("change[{i}].at_s"),
                    format!(
                        "is after the end of the run ({} s), got {}",
                        ctx.duration_s, c.at_s
                    ),
                ));
            }
        }
        if let Some(m) = self.max_delay_s.filter(|m| *m > ctx.duration_s) {
            out.push(LinkConfigError::new(
                "max_delay_s",
                format!("is longer than the run ({} s), got {m}", ctx.duration_s),
            ));
        }
        for (i, p) in phases.iter().enumerate() {
            let prefix = if i == 0 {
                String::new()
            } else {
                format!("change[{}].", i - 1)
            };
            let fixed = p.known_s + p.transmission_s(sample_bytes);
            if fixed > ctx.duration_s {
                out.push(LinkConfigError::new(
                    format!("{prefix}known_delay_s"),
                    format!(
                        "the known delay{} is longer than the run ({} s): {fixed} s",
                        if p.bandwidth.is_some() {
                            " with the transmission time"
                        } else {
                            ""
                        },
                        ctx.duration_s
                    ),
                ));
            } else if let Some(bound) = p.bound_ticks(dt, sample_bytes) {
                let bound_s = bound as f64 * dt_s;
                if self.max_delay_s.is_none() && bound_s > ctx.duration_s {
                    out.push(LinkConfigError::new(
                        format!("{prefix}unknown_delay"),
                        format!(
                            "the longest delay ({bound_s} s, known and unknown parts, transmission and bus wait) is longer than the run ({} s)",
                            ctx.duration_s
                        ),
                    ));
                }
            }
            if let Some(m) = self.max_delay_s.filter(|m| fixed > *m) {
                out.push(LinkConfigError::new(
                    "max_delay_s",
                    format!(
                        "is shorter than the known delay{} ({fixed} s): every frame would be lost, got {m}",
                        if i == 0 { String::new() } else { format!(" from change[{}]", i - 1) }
                    ),
                ));
            }
        }
        let capacity = channel_capacity(self.topic);
        if !self.channels.is_empty() && capacity == 0 {
            out.push(LinkConfigError::new(
                "channels",
                format!(
                    "{} samples have no channels: the model applies to the whole sample",
                    self.topic.name()
                ),
            ));
        }
        for (i, c) in self.channels.iter().enumerate() {
            if capacity > 0 && *c >= capacity {
                out.push(LinkConfigError::new(
                    format!("channels[{i}]"),
                    format!(
                        "channel {c} is beyond the {capacity} a {} sample carries",
                        self.topic.name()
                    ),
                ));
            }
        }
        for (i, c) in self.cut.iter().enumerate() {
            if c.from_s > ctx.duration_s {
                out.push(LinkConfigError::new(
                    format!("cut[{i}].from_s"),
                    format!(
                        "is after the end of the run ({} s), got {}",
                        ctx.duration_s, c.from_s
                    ),
                ));
            }
        }
        if !out.is_empty() {
            return Err(out);
        }
        Ok(LinkPlan {
            topic: self.topic,
            consumer: self.consumer,
            policy: self.policy,
            dt_ns: dt,
            cap_ticks: self.max_delay_s.map(|m| ticks(m, dt)),
            cuts: self
                .cut
                .iter()
                .map(|c| (tick_at(c.from_s, dt), tick_at(c.until_s, dt)))
                .collect(),
            phases,
            sample_bytes,
            channels: self.channels.iter().fold(0, |m, c| m | (1 << c)),
        })
    }
}

impl ChangeSpec {
    /// Value checks of one change, keys relative to it; `previous` is the time of the change
    /// before it.
    fn validate(&self, previous: Option<f64>) -> Vec<LinkConfigError> {
        let mut out = Vec::new();
        if !(self.at_s.is_finite() && self.at_s >= 0.0) {
            check_finite_at_least(&mut out, "at_s", self.at_s, 0.0);
        } else if let Some(p) = previous.filter(|p| self.at_s <= *p) {
            out.push(LinkConfigError::new(
                "at_s",
                format!(
                    "changes must be in time order: {} s is not after the previous change ({p} s)",
                    self.at_s
                ),
            ));
        }
        if let Some(v) = self.known_delay_s {
            check_finite_at_least(&mut out, "known_delay_s", v, 0.0);
        }
        if let Some(d) = &self.unknown_delay {
            out.extend(within_all(d.validate(), "unknown_delay"));
        }
        if let Some(v) = self.correlation {
            check_correlation(&mut out, "correlation", v);
        }
        if let Some(l) = &self.loss {
            out.extend(within_all(l.validate(), "loss"));
        }
        if let Some(v) = self.duplicate {
            check_probability(&mut out, "duplicate", v);
        }
        if let Some(v) = self.bandwidth_bytes_per_s {
            check_bandwidth(&mut out, "bandwidth_bytes_per_s", v);
        }
        if let Some(b) = &self.bus {
            out.extend(within_all(b.validate(), "bus"));
        }
        let nothing = ChangeSpec {
            at_s: self.at_s,
            ..ChangeSpec::default()
        };
        if *self == nothing {
            out.push(LinkConfigError::new(
                "at_s",
                "the change sets nothing: give at least one parameter to replace",
            ));
        }
        out
    }
}

/// Checks the `[[link]]` array at key `prefix` (e.g. `"link"`) against the links the topology
/// has, as (topic, consumer) pairs: each must name one of them, and none twice. Keys are full
/// (`link[2].consumer`).
#[must_use]
pub fn check_links(
    specs: &[LinkSpec],
    existing: &[(Topic, NodeRole)],
    prefix: &str,
) -> Vec<LinkConfigError> {
    let mut out = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let key = |f: &str| format!("{prefix}[{i}].{f}");
        let consumers: Vec<&str> = existing
            .iter()
            .filter(|(t, _)| *t == s.topic)
            .map(|(_, c)| c.name())
            .collect();
        if consumers.is_empty() {
            out.push(LinkConfigError::new(
                key("topic"),
                format!("no node consumes {} through a link", s.topic),
            ));
        } else if !consumers.contains(&s.consumer.name()) {
            out.push(LinkConfigError::new(
                key("consumer"),
                format!(
                    "{} does not consume {} (its consumers: {})",
                    s.consumer,
                    s.topic,
                    consumers.join(", ")
                ),
            ));
        } else if let Some(j) = specs[..i]
            .iter()
            .position(|o| o.topic == s.topic && o.consumer == s.consumer)
        {
            out.push(LinkConfigError::new(
                key("topic"),
                format!(
                    "the link {} → {} is already described by {prefix}[{j}]",
                    s.topic, s.consumer
                ),
            ));
        }
    }
    out
}

/// The size of `topic`'s sample, bytes (`size_of` of its type; 0 for a topic that carries no
/// data samples): what crosses the link, for its transmission time.
#[must_use]
pub fn sample_bytes(topic: Topic) -> usize {
    struct SizeOf {
        topic: Topic,
        bytes: usize,
    }
    impl Visit<Latest> for SizeOf {
        type Error = Infallible;
        fn visit<T: DataSample>(&mut self, _: &Option<T>) -> Result<(), Infallible> {
            if T::TOPIC == self.topic {
                self.bytes = core::mem::size_of::<T>();
            }
            Ok(())
        }
    }
    let mut v = SizeOf { topic, bytes: 0 };
    let Ok(()) = Inputs::default().visit(&mut v);
    v.bytes
}

/// How many channels `topic`'s sample carries ([`aeroloop_schemas::Channels::CHANNELS`]; 0 for a topic whose
/// samples are one piece, or that carries no data samples).
#[must_use]
pub fn channel_capacity(topic: Topic) -> usize {
    struct Capacity {
        topic: Topic,
        channels: usize,
    }
    impl Visit<Latest> for Capacity {
        type Error = Infallible;
        fn visit<T: DataSample>(&mut self, _: &Option<T>) -> Result<(), Infallible> {
            if T::TOPIC == self.topic {
                self.channels = T::CHANNELS;
            }
            Ok(())
        }
    }
    let mut v = Capacity { topic, channels: 0 };
    let Ok(()) = Inputs::default().visit(&mut v);
    v.channels
}
