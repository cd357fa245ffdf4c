//! The node runner: the part of a node shell that involves no I/O — the release check, latching
//! of held inputs, header stamping, placeholders for missing outputs and the heartbeat. The process
//! shell ([`crate::process::shell`]) and the in-process runner ([`crate::process::inprocess`]) both
//! drive cores through it, which is why the two modes produce the same records.
use super::inbox::{Inbox, Latch};
use crate::time::{Link, Topology};
use aeroloop_schemas::{
    event_code, flags, health, link_status, severity, CoreState, DataSample, Event, EventText,
    Heartbeat, Latest, LinkRelease, NodeRole, Sample, StepCore, Tick, Topic, Visit, VisitMut,
    HOP_TOPICS, MAX_CORE_STATE, MAX_LINKS, NO_RELEASE,
};
use aeroloop_schemas::{Estimate, Inputs, Outputs};
use core::convert::Infallible;
use core::fmt::Write as _;

/// The stamped samples one step produced, ready to publish, in canonical order.
#[derive(Debug, Clone, Copy, Default)]
pub struct Produced {
    /// Data outputs of the step (only those the core produced).
    pub outputs: Outputs,
    /// The node's heartbeat for the frame.
    pub heartbeat: Heartbeat,
}

/// Whether link `i` models some channels only and the frame its producer made for `k` without
/// the model — whose other channels the node is given — may still come.
fn awaits_undelayed(topology: &Topology, i: usize, link: &Link, k: u64, inbox: &Inbox) -> bool {
    topology.channels(i) != 0 && !inbox.arrived(link.topic, topology.release(link, k))
}

/// Makes a channel link's input: the undelayed sample with the modelled channels taken from the
/// sample the model released (held, if nothing new came). Before the model has released
/// anything, those channels read 0 — what a consumer without any input starts from.
struct Splicer<'a> {
    topic: Topic,
    channels: u64,
    undelayed: &'a Inputs,
}

impl VisitMut<Latest> for Splicer<'_> {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Option<T>) -> Result<(), Infallible> {
        if T::TOPIC != self.topic {
            return Ok(());
        }
        if let Some(undelayed) = self.undelayed.get::<T>() {
            let mut merged = *undelayed;
            match slot {
                Some(delayed) => merged.splice_channels(delayed, self.channels),
                None => merged.splice_channels(&T::default(), self.channels),
            }
            *slot = Some(merged);
        }
        Ok(())
    }
}

/// Per-topic sequence counters of one publisher node.
#[derive(Debug, Clone, Copy, Default)]
struct Sequences {
    next: [u64; 9],
}

impl Sequences {
    fn take(&mut self, topic: Topic) -> u64 {
        let slot = &mut self.next[topic as usize];
        let s = *slot;
        *slot += 1;
        s
    }
}

/// What a node counts over a run; every heartbeat carries the counts so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Steps taken.
    pub steps: u64,
    /// Released inputs rejected by validation.
    pub rejected: u64,
    /// Frames in which an input was held.
    pub held: u64,
    /// Real time: frames that ended after their deadline or started after it.
    pub overruns: u64,
    /// Real time: scheduled frames never stepped.
    pub frames_skipped: u64,
    /// Real time: frames stepped at the deadline with an input missing.
    pub late_inputs: u64,
}

/// How many overruns raise an event; later ones are only counted (the heartbeat carries them).
pub const OVERRUN_EVENTS: u64 = 3;

/// What one link gave the node at its last step: a frame released again later is not looked up
/// again (a long hold may outlast the history), and a modelled link's hold is told from a
/// slower producer's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seen {
    /// The frame released ([`NO_RELEASE`]: none).
    frame: u64,
    /// Whether that frame's sample is the one latched (it was valid).
    latched: bool,
}

impl Seen {
    const NONE: Seen = Seen {
        frame: NO_RELEASE,
        latched: false,
    };
}

/// How a restarted node's core began.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WarmStart {
    /// Built afresh: no state was kept for it (or it keeps none).
    Cold,
    /// From the state its predecessor saved after this frame.
    From(u64),
    /// A state was kept, but the core did not take it: built afresh.
    Refused,
}

/// Drives one [`StepCore`] through the frames of a run.
pub struct NodeRunner {
    role: NodeRole,
    core: Box<dyn StepCore>,
    latched: Inputs,
    produced: Produced,
    seq: Sequences,
    last_step: Option<u64>,
    counts: Counters,
    /// An overrun to report with the next step's events (how late, seconds).
    overrun_event: Option<f64>,
    /// The hop latencies of this frame's links, for the heartbeat ([`Heartbeat::hop_ns`]).
    hops: [u64; HOP_TOPICS],
    /// Per link, the upstream frame whose hop was reported last: a sample released again (a
    /// slower producer's, held by the link) is not received again.
    hop_frames: [u64; HOP_TOPICS],
    /// Per link of the topology (same index), what it gave at the node's last step.
    seen: [Seen; MAX_LINKS],
    /// For links whose model applies to some channels only: the sample the link releases
    /// without its model, whose other channels the node is given.
    undelayed: Inputs,
    /// Per topic, since when (frame time, ns) its latched input is stale
    /// ([`Topology::input_timeout_ns`]).
    stale_since: [Option<i64>; Topic::ALL.len()],
    /// A restarted node: its restart count, said with the first step's events.
    restart_event: Option<u32>,
    /// A restarted node: whether its core took up its predecessor's state.
    warm: WarmStart,
    /// The core for the node's slower rate group (`on_late = "slower_rate"`), until the node
    /// is moved there.
    slower: Option<Box<dyn StepCore>>,
    /// Moved to the slower rate group since the last step: its period (s) and whether the
    /// core went on warm, said with the step's events.
    rate_event: Option<(f64, bool)>,
    /// The core took to its backup law since the last step: why, said with the next step's
    /// events.
    backup_event: Option<&'static str>,
    /// The core flies its backup law (latched).
    on_backup_law: bool,
    /// The inputs stepped with while the raw measurements stand in for a stale estimate
    /// ([`Topology::raw_stand_in`]): the latched ones, the estimate's values the sensors'.
    stand_in: Inputs,
    /// The raw measurements stand in for the estimate now.
    on_raw: bool,
    /// Its restart count, carried by every heartbeat ([`Heartbeat::incarnation`]).
    incarnation: u16,
}

impl core::fmt::Debug for NodeRunner {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("NodeRunner")
            .field("role", &self.role)
            .field("counts", &self.counts)
            .finish()
    }
}

fn stamp<T: Sample>(
    s: &mut T,
    role: NodeRole,
    seq: u64,
    frame: u64,
    time_ns: i64,
    extra_flags: u16,
) {
    let h = s.header_mut();
    h.schema_id = T::TOPIC as u16;
    h.schema_version = T::VERSION;
    h.source = role as u16;
    h.frame = frame;
    h.seq = seq;
    h.sample_time_ns = time_ns;
    // A "no output" placeholder stays invalid; everything else the core produced is valid.
    h.flags = if h.flags & flags::NO_OUTPUT != 0 {
        flags::NO_OUTPUT | extra_flags
    } else {
        flags::VALID | extra_flags
    };
    h.publish_ns = 0;
}

impl NodeRunner {
    /// A runner for `core`.
    #[must_use]
    pub fn new(core: Box<dyn StepCore>) -> Self {
        NodeRunner {
            role: core.role(),
            core,
            latched: Inputs::default(),
            produced: Produced::default(),
            seq: Sequences::default(),
            last_step: None,
            counts: Counters::default(),
            overrun_event: None,
            hops: [0; HOP_TOPICS],
            hop_frames: [u64::MAX; HOP_TOPICS],
            seen: [Seen::NONE; MAX_LINKS],
            undelayed: Inputs::default(),
            stale_since: [None; Topic::ALL.len()],
            restart_event: None,
            warm: WarmStart::Cold,
            slower: None,
            rate_event: None,
            backup_event: None,
            on_backup_law: false,
            stand_in: Inputs::default(),
            on_raw: false,
            incarnation: 0,
        }
    }

    /// `self` with the core of the node's slower rate group (`on_late = "slower_rate"`), built
    /// for that group's period: it steps the node's frames after the one the scheduler moved it
    /// from ([`Topology::slowed_from`]; that frame is still its old group's, one old period after
    /// the last), warm-started from the state of the core before it where that core keeps one.
    #[must_use]
    pub fn with_slower(mut self, core: Box<dyn StepCore>) -> Self {
        self.slower = Some(core);
        self
    }

    /// Hands the frames from now on to the slower group's core: what the core before it has
    /// learned is taken up ([`StepCore::save_state`], [`StepCore::warm_start`]), a backup law
    /// it flew is flown on; said with this step's events.
    fn move_to_slower(&mut self, topology: &Topology, k: u64) {
        let Some(mut next) = self.slower.take() else {
            return;
        };
        let mut state = [0.0; MAX_CORE_STATE];
        let warm = self
            .core
            .save_state(&mut state)
            .is_some_and(|n| next.warm_start(&state[..n]));
        if self.on_backup_law {
            next.fall_back();
        }
        self.core = next;
        let period = f64::from(topology.divider_at(self.role, k)) * topology.base_dt_ns() as f64;
        self.rate_event = Some((period * 1e-9, warm));
    }

    /// This node was restarted (`incarnation` times, ≥ 1) and rejoins — its core built afresh
    /// (cold) or warm-started from its predecessor's state ([`NodeRunner::warm_start`], called
    /// before this), at whatever frame it gets first; with `backup_law` the core falls back to
    /// its backup law ([`StepCore::fall_back`]). Both are said with the first step's events
    /// ([`event_code::NODE_RESTARTED`], whose text says warm or cold, and
    /// [`event_code::BACKUP_LAW`]). Returns whether the core flies a backup law.
    pub fn restarted(&mut self, incarnation: u32, backup_law: bool) -> bool {
        self.restart_event = Some(incarnation);
        self.incarnation = u16::try_from(incarnation).unwrap_or(u16::MAX);
        backup_law && self.fall_back("backup law: baseline only")
    }

    /// A restarted node's core takes up the state its predecessor published last (`state`,
    /// kept by the launcher): returns whether it did. Refused, the core left cold, when the
    /// state is not a [`CoreState`] of this role or the core does not take it
    /// ([`StepCore::warm_start`]); either way said with the restart event.
    pub fn warm_start(&mut self, state: &CoreState) -> bool {
        let h = state.header;
        let ours = h.schema_id == Topic::CoreState as u16
            && h.schema_version == CoreState::VERSION
            && h.source == self.role as u16
            && state.values().len() == state.len as usize;
        self.warm = if ours && self.core.warm_start(state.values()) {
            WarmStart::From(h.frame)
        } else {
            WarmStart::Refused
        };
        matches!(self.warm, WarmStart::From(_))
    }

    /// After a step of `frame` (at `time_ns`): the core's learned state, stamped, in `out`
    /// ([`StepCore::save_state`]); `false` when the core keeps none. No allocation.
    pub fn save_state(&self, frame: u64, time_ns: i64, out: &mut CoreState) -> bool {
        let Some(len) = self.core.save_state(&mut out.values) else {
            return false;
        };
        let Ok(len) = u32::try_from(len) else {
            return false;
        };
        out.len = len;
        stamp(out, self.role, frame, frame, time_ns, 0);
        true
    }

    /// With the raw measurements standing in for a stale estimate ([`Topology::raw_stand_in`]):
    /// when the latched estimate of frame `k` is older than the input timeout (or there is none)
    /// and sensors are latched, fills `stand_in` — the latched inputs with the estimate's values
    /// the sensors' (what the pass-through estimator would make of them; its parameters the last
    /// estimate's) — and returns the estimate's age, s (infinite: none yet).
    fn raw_stand_in(&mut self, topology: &Topology, k: u64) -> Option<f64> {
        if !topology.raw_stand_in(self.role) {
            return None;
        }
        let timeout = topology.input_timeout_ns(self.role)? as i64;
        let sensors = self.latched.sensors.as_ref()?;
        let now_ns = topology.time_ns(k);
        let age_ns = self
            .latched
            .estimate
            .as_ref()
            .map(|e| now_ns.saturating_sub(e.header.sample_time_ns));
        if age_ns.is_some_and(|a| a <= timeout) {
            return None;
        }
        let mut estimate = self
            .latched
            .estimate
            .unwrap_or_else(|| Estimate::blank(NodeRole::Estimator));
        // Within capacity: both hold MAX_STATES values.
        let Ok(()) = estimate.set(sensors.values()) else {
            return None;
        };
        estimate.header.frame = sensors.header.frame;
        estimate.header.sample_time_ns = sensors.header.sample_time_ns;
        self.stand_in = self.latched;
        self.stand_in.estimate = Some(estimate);
        Some(age_ns.map_or(f64::INFINITY, |a| a as f64 * 1e-9))
    }

    /// The scheduler degraded this node to its backup law (it was late): the core falls back
    /// ([`StepCore::fall_back`]), said with the next step's [`event_code::BACKUP_LAW`] event —
    /// once; a core already on it stays. Returns whether the core flies a backup law.
    pub fn degrade(&mut self) -> bool {
        self.fall_back("backup law: degraded")
    }

    fn fall_back(&mut self, why: &'static str) -> bool {
        if !self.on_backup_law && self.core.fall_back() {
            self.on_backup_law = true;
            self.backup_event = Some(why);
        }
        self.on_backup_law
    }

    /// What the node has counted so far.
    #[must_use]
    pub fn counts(&self) -> Counters {
        self.counts
    }

    /// Counts an overrun of `late_s` seconds past a deadline; the first [`OVERRUN_EVENTS`] are
    /// reported with the next step's events.
    pub fn note_overrun(&mut self, late_s: f64) {
        self.counts.overruns += 1;
        if self.counts.overruns <= OVERRUN_EVENTS {
            self.overrun_event = Some(late_s);
        }
    }

    /// The tick of the next step was received `hop_ns` after the scheduler published it (its
    /// hop is reported with the step's heartbeat).
    pub fn note_tick_hop(&mut self, hop_ns: u64) {
        if let Some(i) = Heartbeat::hop_slot(Topic::Tick) {
            self.hops[i] = hop_ns;
        }
    }

    /// Counts `n` scheduled frames the node never stepped.
    pub fn note_skipped(&mut self, n: u64) {
        self.counts.frames_skipped += n;
    }

    /// The core's role.
    #[must_use]
    pub fn role(&self) -> NodeRole {
        self.role
    }

    /// The heartbeat announcing that the node has joined and waits for its first tick.
    #[must_use]
    pub fn starting_heartbeat(&mut self) -> Heartbeat {
        self.heartbeat(health::STARTING, u64::MAX)
    }

    /// A restarted node's announcement that it has rejoined, at the first tick it received
    /// (`tick`): stamped for that tick's frame (the logger files it there; frame 0 is long
    /// written), carrying its incarnation, no frame done yet.
    #[must_use]
    pub fn rejoining_heartbeat(&mut self, tick: &Tick) -> Heartbeat {
        let mut hb = self.starting_heartbeat();
        hb.header.frame = tick.header.frame;
        hb.header.sample_time_ns = tick.header.sample_time_ns;
        hb
    }

    /// A heartbeat in `state` reporting `frame_done`.
    #[must_use]
    pub fn heartbeat(&mut self, state: u16, frame_done: u64) -> Heartbeat {
        let mut hb = heartbeat_of(self.role, &mut self.seq, state, frame_done, &self.counts, 0);
        hb.incarnation = self.incarnation;
        hb
    }

    /// This node's links, with their index in the topology's link table.
    fn own_links<'t>(&self, topology: &'t Topology) -> impl Iterator<Item = (usize, &'t Link)> {
        let role = self.role;
        topology
            .links()
            .iter()
            .enumerate()
            .filter(move |(_, l)| l.consumer == role)
    }

    /// Whether link `i` releases in `tick` a frame not yet here that may still come: the only
    /// thing worth waiting for. A frame released at an earlier step is in hand (latched, or held
    /// from before), whatever became of it in the history since.
    fn awaits(&self, i: usize, link: &Link, tick: &Tick, inbox: &Inbox) -> bool {
        match tick.release(link.topic, self.role) {
            Some(frame) => frame != self.seen[i].frame && !inbox.arrived(link.topic, frame),
            None => false,
        }
    }

    /// Whether every input released to this node in `tick` has arrived (validated or rejected),
    /// or can no longer arrive (lost on the network or on the way): nothing to wait for.
    #[must_use]
    pub fn ready(&self, topology: &Topology, tick: &Tick, inbox: &Inbox) -> bool {
        self.own_links(topology).all(|(i, link)| {
            !self.awaits(i, link, tick, inbox)
                && !awaits_undelayed(topology, i, link, tick.header.frame, inbox)
        })
    }

    /// What link `i` gives the node in frame `k` of `tick`, latched into the inputs, and what
    /// to remember of it.
    ///
    /// A link without a network model is read as it always was: the released frame looked up
    /// (a slower producer's frame, released again, is latched again, fresh). A modelled link's
    /// frame released again is not looked up: the node steps with the same input again, flagged
    /// as held when a newer frame exists upstream (the link without its model would release a
    /// newer one: the network holds it back) or the frame was not valid; a slower producer's
    /// frame waiting for the next is not flagged, so an ideal link reads as no model. A frame
    /// the model lost is held and reported lost.
    fn take(
        &mut self,
        topology: &Topology,
        i: usize,
        link: &Link,
        tick: &Tick,
        inbox: &Inbox,
    ) -> Latch {
        let entry = tick.link(link.topic, self.role);
        let released = entry.and_then(LinkRelease::released);
        let seen = self.seen[i];
        let again = released.is_some_and(|f| f == seen.frame);
        let newest = topology.release(link, tick.header.frame);
        let modelled = entry.is_some_and(LinkRelease::modelled);
        let latch = if modelled && again {
            if seen.latched && newest == seen.frame {
                Latch::Fresh { hop_ns: 0 }
            } else {
                Latch::Held
            }
        } else {
            match inbox.latch(link.topic, released, &mut self.latched) {
                // Latched at an earlier step and evicted since: still the latched input.
                Latch::Lost if again && seen.latched => Latch::Fresh { hop_ns: 0 },
                l => l,
            }
        };
        self.seen[i] = Seen {
            frame: released.unwrap_or(NO_RELEASE),
            latched: if again {
                seen.latched
            } else {
                matches!(latch, Latch::Fresh { .. })
            },
        };
        let channels = topology.channels(i);
        if channels != 0 {
            // The model delays some channels only: the others are the sample the link releases
            // without its model (looked up like an unmodelled link's).
            let _ = inbox.latch(link.topic, Some(newest), &mut self.undelayed);
            let Ok(()) = self.latched.visit_mut(&mut Splicer {
                topic: link.topic,
                channels,
                undelayed: &self.undelayed,
            });
        }
        // The tick says a frame due now was lost: whatever the node holds, it is told (a frame
        // delivered since its last step, if any, is latched all the same).
        if entry.is_some_and(|e| e.modelled() && e.status == link_status::LOST) {
            return match latch {
                Latch::Fresh { .. } if !again => latch,
                _ => Latch::Lost,
            };
        }
        latch
    }

    /// Steps the core for `tick` if it is scheduled in it (the caller has checked [`Self::ready`]);
    /// returns the stamped outputs and heartbeat. A node not scheduled produces nothing.
    pub fn step(&mut self, topology: &Topology, tick: &Tick, inbox: &Inbox) -> Option<&Produced> {
        self.step_inner(topology, tick, inbox, false)
    }

    /// Steps the core for `tick` at its deadline, whatever has arrived: a released input that
    /// has not arrived is held like a rejected one — flagged, counted as a late input, and evented
    /// ([`event_code::INPUT_HELD`]).
    pub fn step_at_deadline(
        &mut self,
        topology: &Topology,
        tick: &Tick,
        inbox: &Inbox,
    ) -> Option<&Produced> {
        self.step_inner(topology, tick, inbox, true)
    }

    fn step_inner(
        &mut self,
        topology: &Topology,
        tick: &Tick,
        inbox: &Inbox,
        at_deadline: bool,
    ) -> Option<&Produced> {
        if !tick.runs(self.role) {
            return None;
        }
        let k = tick.header.frame;
        let mut held_now = false;
        let mut rejected_topic = None;
        let mut lost_topic = None;
        let mut late_topic = None;
        for (i, link) in self.own_links(topology) {
            let released = tick.release(link.topic, self.role);
            if at_deadline && self.awaits(i, link, tick, inbox) {
                late_topic = Some(link.topic);
            }
            let latched = self.take(topology, i, link, tick, inbox);
            held_now |= !matches!(latched, Latch::Fresh { .. });
            match latched {
                Latch::Fresh { hop_ns } => {
                    if let (Some(i), Some(f)) = (Heartbeat::hop_slot(link.topic), released) {
                        if self.hop_frames[i] != f {
                            self.hop_frames[i] = f;
                            self.hops[i] = hop_ns;
                        }
                    }
                }
                // Counted here, by released frame, so the count and the event land in the same
                // frame whatever the arrival order.
                Latch::Rejected => {
                    self.counts.rejected += 1;
                    rejected_topic = Some(link.topic);
                }
                Latch::Lost => lost_topic = Some(link.topic),
                Latch::Held => {}
            }
        }
        if held_now {
            self.counts.held += 1;
        }
        if late_topic.is_some() {
            self.counts.late_inputs += 1;
        }
        if self.slower.is_some() && topology.slowed_from(self.role).is_some_and(|from| k > from) {
            self.move_to_slower(topology, k);
        }
        let time = topology.frame_time(self.role, k, self.last_step);
        let raw_age = self.raw_stand_in(topology, k);
        let out = &mut self.produced.outputs;
        out.clear();
        let inputs = if raw_age.is_some() {
            &self.stand_in
        } else {
            &self.latched
        };
        // The sensor and surface faults injected from outside in force this frame.
        self.core.set_part_faults(tick.part_faults());
        self.core.step(&time, inputs, out);
        match (raw_age, self.on_raw) {
            (Some(age), false) => out.events.push(Event::new(
                severity::WARNING,
                event_code::RAW_MEASUREMENTS,
                age,
                "estimate lost: raw measurements",
            )),
            (None, true) => out.events.push(Event::new(
                severity::INFO,
                event_code::RAW_MEASUREMENTS,
                0.0,
                "estimate again",
            )),
            _ => {}
        }
        self.on_raw = raw_age.is_some();
        self.last_step = Some(k);
        self.counts.steps += 1;
        if let Some(topic) = rejected_topic {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::INPUT_REJECTED,
                f64::from(topic as u16),
                "input rejected",
            ));
        }
        if let Some(topic) = lost_topic {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::INPUT_LOST,
                f64::from(topic as u16),
                "input lost",
            ));
        }
        if let Some(topic) = late_topic {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::INPUT_HELD,
                f64::from(topic as u16),
                "input late: held",
            ));
        }
        if let Some(timeout) = topology.input_timeout_ns(self.role) {
            // Each input's age, its own sample time to this frame's: said once when it passes
            // the timeout (its producer lost or stopped; the node flies on with it), once when a
            // fresh one comes.
            let now_ns = topology.time_ns(k);
            let mut times = SampleTimes::default();
            let Ok(()) = self.latched.visit(&mut times);
            for (topic, made_ns) in times.of() {
                let slot = &mut self.stale_since[topic as usize];
                let age = now_ns.saturating_sub(made_ns);
                if age > timeout as i64 && slot.is_none() {
                    *slot = Some(now_ns);
                    out.events.push(Event::new(
                        severity::WARNING,
                        event_code::INPUT_STALE,
                        age as f64 * 1e-9,
                        topic.name(),
                    ));
                } else if age <= timeout as i64 {
                    if let Some(since) = slot.take() {
                        out.events.push(Event::new(
                            severity::INFO,
                            event_code::INPUT_FRESH,
                            (now_ns - since) as f64 * 1e-9,
                            topic.name(),
                        ));
                    }
                }
            }
        }
        if let Some(n) = self.restart_event.take() {
            let mut text = EventText::default();
            let _ = match self.warm {
                WarmStart::From(frame) => {
                    write!(text, "restarted: warm from frame {frame}, rejoined")
                }
                WarmStart::Cold => write!(text, "restarted: cold, rejoined"),
                WarmStart::Refused => write!(text, "restarted: cold (its state refused), rejoined"),
            };
            out.events.push(Event::new(
                severity::WARNING,
                event_code::NODE_RESTARTED,
                f64::from(n),
                text.as_str(),
            ));
        }
        if let Some((period, warm)) = self.rate_event.take() {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::RATE_CHANGED,
                period,
                if warm {
                    "rate group changed: slower, warm"
                } else {
                    "rate group changed: slower, cold"
                },
            ));
        }
        if let Some(why) = self.backup_event.take() {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::BACKUP_LAW,
                0.0,
                why,
            ));
        }
        if let Some(late_s) = self.overrun_event.take() {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::OVERRUN,
                late_s,
                "overrun",
            ));
        }
        out.events.close(|lost| {
            Event::new(
                severity::WARNING,
                event_code::EVENTS_DROPPED,
                f64::from(lost),
                "events dropped",
            )
        });
        mark_missing_outputs(topology, self.role, out);
        let t_ns = topology.time_ns(k);
        let extra = if held_now { flags::INPUT_HELD } else { 0 };
        let (role, seq) = (self.role, &mut self.seq);
        let Ok(()) = out.visit_mut(&mut Stamper {
            role,
            seq,
            frame: k,
            time_ns: t_ns,
            extra_flags: extra,
        });
        for e in out.events.as_mut_slice() {
            stamp(e, role, seq.take(Topic::Event), k, t_ns, 0);
        }
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        let mut hb = heartbeat_of(role, seq, state, k, &self.counts, t_ns);
        hb.hop_ns = core::mem::take(&mut self.hops);
        hb.incarnation = self.incarnation;
        self.produced.heartbeat = hb;
        Some(&self.produced)
    }

    /// Real time: instead of stepping `tick` (its deadline has passed), publishes the outputs of
    /// the last step again, stamped for this frame and flagged [`flags::REPUBLISHED`] (events are
    /// not repeated). Nothing before the first step.
    pub fn republish(&mut self, topology: &Topology, tick: &Tick) -> Option<&Produced> {
        if !tick.runs(self.role) || self.last_step.is_none() {
            return None;
        }
        let k = tick.header.frame;
        let t_ns = topology.time_ns(k);
        let (role, seq) = (self.role, &mut self.seq);
        let out = &mut self.produced.outputs;
        out.events.clear();
        let Ok(()) = out.visit_mut(&mut Stamper {
            role,
            seq,
            frame: k,
            time_ns: t_ns,
            extra_flags: flags::REPUBLISHED,
        });
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        let mut hb = heartbeat_of(role, seq, state, k, &self.counts, t_ns);
        hb.incarnation = self.incarnation;
        self.produced.heartbeat = hb;
        Some(&self.produced)
    }
}

/// For every linked topic `role` produces but the core left empty this step, a blank sample
/// flagged [`flags::NO_OUTPUT`] (and not valid): consumers waiting for the frame then go on and hold
/// their last valid input, instead of waiting for a sample that will never come.
fn mark_missing_outputs(topology: &Topology, role: NodeRole, out: &mut Outputs) {
    let Ok(()) = out.visit_mut(&mut Placeholders { topology, role });
}

/// Stamps the header of every output of one step.
struct Stamper<'a> {
    role: NodeRole,
    seq: &'a mut Sequences,
    frame: u64,
    time_ns: i64,
    extra_flags: u16,
}

impl VisitMut<Latest> for Stamper<'_> {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Option<T>) -> Result<(), Infallible> {
        if let Some(s) = slot.as_mut() {
            let seq = self.seq.take(T::TOPIC);
            stamp(
                s,
                self.role,
                seq,
                self.frame,
                self.time_ns,
                self.extra_flags,
            );
        }
        Ok(())
    }
}

/// The sample time of every input present, per topic (a visit of the latched inputs).
#[derive(Default)]
struct SampleTimes {
    times: [Option<i64>; Topic::ALL.len()],
}

impl SampleTimes {
    fn of(&self) -> impl Iterator<Item = (Topic, i64)> + '_ {
        Topic::ALL.into_iter().filter_map(|t| {
            self.times
                .get(t as usize)
                .copied()
                .flatten()
                .map(|n| (t, n))
        })
    }
}

impl Visit<Latest> for SampleTimes {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &Option<T>) -> Result<(), Infallible> {
        if let (Some(s), Some(t)) = (slot.as_ref(), self.times.get_mut(T::TOPIC as usize)) {
            *t = Some(s.header().sample_time_ns);
        }
        Ok(())
    }
}

/// Fills the "no output" placeholders of [`mark_missing_outputs`].
struct Placeholders<'a> {
    topology: &'a Topology,
    role: NodeRole,
}

impl VisitMut<Latest> for Placeholders<'_> {
    type Error = Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Option<T>) -> Result<(), Infallible> {
        let linked = self
            .topology
            .links()
            .iter()
            .any(|l| l.topic == T::TOPIC && l.topic.producer() == Some(self.role));
        if linked && slot.is_none() {
            let mut s = T::blank(self.role);
            s.header_mut().flags = flags::NO_OUTPUT;
            *slot = Some(s);
        }
        Ok(())
    }
}

/// Builds a stamped heartbeat.
fn heartbeat_of(
    role: NodeRole,
    seq: &mut Sequences,
    state: u16,
    frame_done: u64,
    counts: &Counters,
    time_ns: i64,
) -> Heartbeat {
    let mut hb = Heartbeat::blank(role);
    let frame = if frame_done == u64::MAX {
        0
    } else {
        frame_done
    };
    stamp(&mut hb, role, seq.take(Topic::Heartbeat), frame, time_ns, 0);
    hb.state = state;
    hb.frame_done = frame_done;
    hb.steps = counts.steps;
    hb.rejected_inputs = counts.rejected;
    hb.held_inputs = counts.held;
    hb.overruns = counts.overruns;
    hb.frames_skipped = counts.frames_skipped;
    hb.late_inputs = counts.late_inputs;
    hb
}

/// Heartbeats for nodes that are not step cores (the logger): the same stamping and counters.
#[derive(Debug, Default)]
pub struct HeartbeatSource {
    seq: Sequences,
    counts: Counters,
    /// Carried by every heartbeat ([`Heartbeat::incarnation`]).
    incarnation: u16,
}

impl HeartbeatSource {
    /// A source whose heartbeats say the process was restarted `incarnation` times.
    #[must_use]
    pub fn restarted(incarnation: u32) -> Self {
        HeartbeatSource {
            incarnation: u16::try_from(incarnation).unwrap_or(u16::MAX),
            ..HeartbeatSource::default()
        }
    }

    /// A heartbeat of `role` in `state` for `frame_done` (u64::MAX before the first frame).
    pub fn beat(&mut self, role: NodeRole, state: u16, frame_done: u64, time_ns: i64) -> Heartbeat {
        if frame_done != u64::MAX {
            self.counts.steps += 1;
        }
        let mut hb = heartbeat_of(
            role,
            &mut self.seq,
            state,
            frame_done,
            &self.counts,
            time_ns,
        );
        hb.incarnation = self.incarnation;
        hb
    }

    /// An event of `role`, stamped for `frame` with this source's event sequence.
    pub fn event(&mut self, role: NodeRole, mut e: Event, frame: u64, time_ns: i64) -> Event {
        stamp(&mut e, role, self.seq.take(Topic::Event), frame, time_ns, 0);
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::HISTORY;
    use crate::time::{standard_links, Topology};
    use aeroloop_schemas::{ActuatorCommand, FrameTime, Inputs, SurfacePositions};

    /// Echoes the command it sees as a surface position.
    struct Echo;
    impl StepCore for Echo {
        fn role(&self) -> NodeRole {
            NodeRole::Actuator
        }
        fn step(&mut self, _t: &FrameTime, inputs: &Inputs, out: &mut Outputs) {
            let u = inputs.command.map(|c| c.u_c[0]).unwrap_or(-1.0);
            let mut s = SurfacePositions::blank(NodeRole::Actuator);
            let _ = s.set(&[u], &[0.0]);
            out.surfaces = Some(s);
        }
    }

    fn command(frame: u64, u: f64) -> ActuatorCommand {
        let mut c = ActuatorCommand::blank(NodeRole::Controller);
        c.header.frame = frame;
        c.header.flags = flags::VALID;
        c.set(&[u]).unwrap();
        c
    }

    /// Commands only on even frames (as a controller withholding a non-finite command would).
    struct Sometimes;
    impl StepCore for Sometimes {
        fn role(&self) -> NodeRole {
            NodeRole::Controller
        }
        fn step(&mut self, t: &FrameTime, _inputs: &Inputs, out: &mut Outputs) {
            if t.frame.is_multiple_of(2) {
                let mut c = ActuatorCommand::blank(NodeRole::Controller);
                let _ = c.set(&[t.frame as f64]);
                out.command = Some(c);
            }
        }
    }

    /// A controller with a backup law: says whether it flies it in its command.
    struct WithBackup {
        backup: bool,
    }
    impl StepCore for WithBackup {
        fn role(&self) -> NodeRole {
            NodeRole::Controller
        }
        fn step(&mut self, _t: &FrameTime, _inputs: &Inputs, out: &mut Outputs) {
            let mut c = ActuatorCommand::blank(NodeRole::Controller);
            let _ = c.set(&[if self.backup { 1.0 } else { 0.0 }]);
            out.command = Some(c);
        }
        fn fall_back(&mut self) -> bool {
            self.backup = true;
            true
        }
    }

    #[test]
    fn a_restarted_node_says_so_at_its_first_step_only_and_falls_back_when_asked() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let codes = |p: &Produced| -> Vec<u32> {
            p.outputs.events.as_slice().iter().map(|e| e.code).collect()
        };
        // Restarted twice, on its backup law: both said at the first step, its heartbeats
        // carry the incarnation, the core flies the backup law.
        let mut r = NodeRunner::new(Box::new(WithBackup { backup: false }));
        assert!(r.restarted(2, true));
        assert_eq!(r.starting_heartbeat().incarnation, 2);
        let rejoin = r.rejoining_heartbeat(&topo.tick(40));
        assert_eq!((rejoin.header.frame, rejoin.frame_done), (40, u64::MAX));
        let p = r.step(&topo, &topo.tick(41), &Inbox::default()).unwrap();
        assert_eq!(
            codes(p),
            [event_code::NODE_RESTARTED, event_code::BACKUP_LAW]
        );
        assert_eq!(p.outputs.events.as_slice()[0].value, 2.0);
        assert_eq!(
            (p.heartbeat.incarnation, p.outputs.command.unwrap().u_c[0]),
            (2, 1.0)
        );
        let p = r.step(&topo, &topo.tick(42), &Inbox::default()).unwrap();
        assert!(codes(p).is_empty(), "said once");
        // Restarted on the same law: the restart said, no backup law, the core as it was.
        let mut r = NodeRunner::new(Box::new(WithBackup { backup: false }));
        assert!(!r.restarted(1, false));
        let p = r.step(&topo, &topo.tick(0), &Inbox::default()).unwrap();
        assert_eq!(codes(p), [event_code::NODE_RESTARTED]);
        assert_eq!(p.outputs.command.unwrap().u_c[0], 0.0);
        // A core without a backup law cannot fly one: no backup event.
        let mut r = NodeRunner::new(Box::new(Sometimes));
        assert!(!r.restarted(1, true));
        let p = r.step(&topo, &topo.tick(0), &Inbox::default()).unwrap();
        assert_eq!(codes(p), [event_code::NODE_RESTARTED]);
        // A first start says nothing, and its heartbeats are incarnation 0.
        let mut r = NodeRunner::new(Box::new(Sometimes));
        let p = r.step(&topo, &topo.tick(0), &Inbox::default()).unwrap();
        assert!(codes(p).is_empty() && p.heartbeat.incarnation == 0);
    }

    /// A controller that has learned one number (its command) and takes it up again.
    struct Learner {
        learned: f64,
    }
    impl StepCore for Learner {
        fn role(&self) -> NodeRole {
            NodeRole::Controller
        }
        fn step(&mut self, _t: &FrameTime, _inputs: &Inputs, out: &mut Outputs) {
            self.learned += 1.0;
            let mut c = ActuatorCommand::blank(NodeRole::Controller);
            let _ = c.set(&[self.learned]);
            out.command = Some(c);
        }
        fn save_state(&self, out: &mut [f64]) -> Option<usize> {
            *out.first_mut()? = self.learned;
            Some(1)
        }
        fn warm_start(&mut self, values: &[f64]) -> bool {
            match values {
                [v] if v.is_finite() => {
                    self.learned = *v;
                    true
                }
                _ => false,
            }
        }
    }

    #[test]
    fn a_restarted_node_says_whether_its_core_took_up_the_state_it_was_handed() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let restart_text = |p: &Produced| -> String {
            let e = p.outputs.events.as_slice();
            assert_eq!(e.len(), 1);
            assert_eq!(e[0].code, event_code::NODE_RESTARTED);
            e[0].text().to_string()
        };
        let mut before = NodeRunner::new(Box::new(Learner { learned: 0.0 }));
        for k in 0..5 {
            before
                .step(&topo, &topo.tick(k), &Inbox::default())
                .unwrap();
        }
        let mut state = CoreState::default();
        assert!(before.save_state(4, 4_000_000, &mut state));
        assert_eq!(
            (state.len, state.values(), state.header.frame),
            (1, &[5.0][..], 4)
        );
        assert_eq!(state.header.source, NodeRole::Controller as u16);

        // Taken up: the successor goes on from 5.
        let mut warm = NodeRunner::new(Box::new(Learner { learned: 0.0 }));
        assert!(warm.warm_start(&state));
        assert!(!warm.restarted(1, false));
        let p = warm.step(&topo, &topo.tick(90), &Inbox::default()).unwrap();
        assert_eq!(restart_text(p), "restarted: warm from frame 4, rejoined");
        assert_eq!(p.outputs.command.unwrap().u_c[0], 6.0);

        // Refused: another role's state, or one the core does not take; the core stays cold.
        for bad in [
            {
                let mut s = state;
                s.header.source = NodeRole::Estimator as u16;
                s
            },
            {
                let mut s = state;
                s.values[0] = f64::NAN;
                s
            },
            {
                let mut s = state;
                s.len = 2;
                s
            },
        ] {
            let mut cold = NodeRunner::new(Box::new(Learner { learned: 0.0 }));
            assert!(!cold.warm_start(&bad));
            cold.restarted(1, false);
            let p = cold.step(&topo, &topo.tick(90), &Inbox::default()).unwrap();
            assert_eq!(
                restart_text(p),
                "restarted: cold (its state refused), rejoined"
            );
            assert_eq!(p.outputs.command.unwrap().u_c[0], 1.0);
        }
        // None handed over; a core that keeps nothing saves nothing.
        let mut cold = NodeRunner::new(Box::new(Learner { learned: 0.0 }));
        cold.restarted(2, false);
        let p = cold.step(&topo, &topo.tick(90), &Inbox::default()).unwrap();
        assert_eq!(restart_text(p), "restarted: cold, rejoined");
        assert!(!NodeRunner::new(Box::new(Sometimes)).save_state(0, 0, &mut state));
    }

    #[test]
    fn a_degraded_node_falls_back_once_and_says_so_at_its_next_step() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let said = |p: &Produced| -> Vec<(u32, String)> {
            p.outputs
                .events
                .as_slice()
                .iter()
                .map(|e| (e.code, e.text().to_string()))
                .collect()
        };
        let mut r = NodeRunner::new(Box::new(WithBackup { backup: false }));
        let p = r.step(&topo, &topo.tick(0), &Inbox::default()).unwrap();
        assert_eq!(
            p.outputs.command.unwrap().u_c[0],
            0.0,
            "the adaptive law first"
        );
        assert!(r.degrade());
        let p = r.step(&topo, &topo.tick(1), &Inbox::default()).unwrap();
        assert_eq!(
            said(p),
            [(event_code::BACKUP_LAW, "backup law: degraded".to_string())]
        );
        assert_eq!(
            p.outputs.command.unwrap().u_c[0],
            1.0,
            "the backup law flies"
        );
        // Latched: degraded again (every tick says so), nothing more is said.
        assert!(r.degrade());
        let p = r.step(&topo, &topo.tick(2), &Inbox::default()).unwrap();
        assert!(said(p).is_empty());
        // A restarted node already on its backup law is not said to fall back twice.
        let mut r = NodeRunner::new(Box::new(WithBackup { backup: false }));
        assert!(r.restarted(1, true) && r.degrade());
        let p = r.step(&topo, &topo.tick(3), &Inbox::default()).unwrap();
        assert_eq!(
            said(p).iter().map(|(c, _)| *c).collect::<Vec<_>>(),
            [event_code::NODE_RESTARTED, event_code::BACKUP_LAW]
        );
        // A core without a backup law cannot be degraded to one.
        let mut r = NodeRunner::new(Box::new(Sometimes));
        assert!(!r.degrade());
    }

    #[test]
    fn the_heartbeat_reports_each_links_hop_from_publish_to_the_consumers_receive() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut actuator = NodeRunner::new(Box::new(Echo));
        let mut inbox = Inbox::default();
        // Frame 0: the command was published at 1_000 and taken from the subscriber at 4_500;
        // the tick went out at 200 and was received at 700.
        let mut c = command(0, 1.0);
        c.header.publish_ns = 1_000;
        inbox.put_received(c, 4_500);
        actuator.note_tick_hop(500);
        let tick = topo.tick(0);
        let hb = actuator.step(&topo, &tick, &inbox).unwrap().heartbeat;
        let slot = |t| Heartbeat::hop_slot(t).unwrap();
        assert_eq!(hb.hop_ns[slot(Topic::ActuatorCommand)], 3_500);
        assert_eq!(hb.hop_ns[slot(Topic::Tick)], 500);
        assert_eq!(hb.hop_ns.iter().filter(|h| **h > 0).count(), 2);
        // Frame 1: no new command (held) and nothing stamped: no hop is reported, none carried
        // over from the frame before.
        let hb = actuator
            .step(&topo, &topo.tick(1), &inbox)
            .unwrap()
            .heartbeat;
        assert_eq!(hb.hop_ns, [0; HOP_TOPICS]);
        // An unstamped sample (in-process) gives no hop either.
        inbox.put(command(2, 2.0));
        let hb = actuator
            .step(&topo, &topo.tick(2), &inbox)
            .unwrap()
            .heartbeat;
        assert_eq!(hb.hop_ns, [0; HOP_TOPICS]);
        assert_eq!(
            (
                Heartbeat::hop_topic(0),
                Heartbeat::hop_topic(5),
                Heartbeat::hop_topic(6)
            ),
            (Some(Topic::Tick), Some(Topic::ControllerTelemetry), None)
        );
    }

    /// Raises more events in one step than a step may publish.
    struct Chatty;
    impl StepCore for Chatty {
        fn role(&self) -> NodeRole {
            NodeRole::Controller
        }
        fn step(&mut self, _t: &FrameTime, _inputs: &Inputs, out: &mut Outputs) {
            for i in 0..aeroloop_schemas::MAX_EVENTS_PER_STEP + 2 {
                out.events
                    .push(Event::new(severity::INFO, 100 + i as u32, 0.0, "chatty"));
            }
        }
    }

    #[test]
    fn events_a_step_could_not_publish_are_counted_in_its_last_event() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut controller = NodeRunner::new(Box::new(Chatty));
        let p = controller
            .step(&topo, &topo.tick(0), &Inbox::default())
            .unwrap();
        let events = p.outputs.events.as_slice();
        assert_eq!(events.len(), aeroloop_schemas::MAX_EVENTS_PER_STEP);
        let last = events[events.len() - 1];
        assert_eq!(last.code, event_code::EVENTS_DROPPED);
        assert_eq!(
            last.value, 3.0,
            "two past the capacity and the one it replaced"
        );
        assert_eq!(last.header.frame, 0, "stamped like every event");
        assert_eq!(events[0].code, 100);
    }

    #[test]
    fn a_producer_without_output_releases_its_consumers_who_hold() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut controller = NodeRunner::new(Box::new(Sometimes));
        let mut actuator = NodeRunner::new(Box::new(Echo));
        let (ctl_inbox, mut act_inbox) = (Inbox::default(), Inbox::default());
        for k in 0..3 {
            let tick = topo.tick(k);
            let p = *controller.step(&topo, &tick, &ctl_inbox).unwrap();
            let c = p
                .outputs
                .command
                .expect("a command or its placeholder every frame");
            assert_eq!(c.header.frame, k);
            assert_eq!(c.header.is_valid(), k % 2 == 0);
            assert_eq!(c.header.flags & flags::NO_OUTPUT != 0, k % 2 == 1);
            act_inbox.put(c);
            assert!(
                actuator.ready(&topo, &tick, &act_inbox),
                "frame {k}: the actuator must not wait"
            );
            let a = *actuator.step(&topo, &tick, &act_inbox).unwrap();
            let u = a.outputs.surfaces.unwrap().u[0];
            // Frame 1 has no command: the one of frame 0 is held; frame 2 brings a new one.
            assert_eq!(u, [0.0, 0.0, 2.0][k as usize]);
            assert_eq!(
                a.heartbeat.rejected_inputs, 0,
                "a missing output is not a rejection"
            );
            assert!(a.outputs.events.as_slice().is_empty());
        }
        assert_eq!(actuator.heartbeat(health::RUNNING, 2).held_inputs, 1);
    }

    #[test]
    fn a_released_frame_that_can_no_longer_arrive_is_held_as_lost_not_waited_for() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut runner = NodeRunner::new(Box::new(Echo));
        let mut inbox = Inbox::default();
        inbox.put(command(0, 0.5));
        let _ = runner.step(&topo, &topo.tick(0), &inbox).unwrap();
        // Frame 1's command was dropped on the way (a full queue): frame 2's is in first.
        inbox.put(command(2, 0.7));
        let tick1 = topo.tick(1);
        assert!(
            runner.ready(&topo, &tick1, &inbox),
            "frame 1 can no longer arrive: nothing to wait for"
        );
        let p = runner.step(&topo, &tick1, &inbox).unwrap();
        let s = p.outputs.surfaces.unwrap();
        assert_eq!(s.u[0], 0.5, "the last valid command is held");
        assert_ne!(s.header.flags & flags::INPUT_HELD, 0);
        let events = p.outputs.events.as_slice();
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].code, event_code::INPUT_LOST);
        assert_eq!(events[0].value, f64::from(Topic::ActuatorCommand as u16));
        assert_eq!(
            (p.heartbeat.rejected_inputs, p.heartbeat.held_inputs),
            (0, 1)
        );
        // A frame not yet made is still waited for.
        assert!(!runner.ready(&topo, &topo.tick(3), &inbox));
        // Evicted from the history: frames 4..=20 arrive, frame 4 is pushed out of the ring.
        for k in 4..=(4 + HISTORY as u64) {
            inbox.put(command(k, 1.0));
        }
        assert!(runner.ready(&topo, &topo.tick(4), &inbox));
    }

    /// The tick of frame `k` with the actuator's command link as a model released it.
    fn modelled_tick(topo: &Topology, k: u64, frame: u64, status: u16) -> Tick {
        let mut t = topo.tick(k);
        for l in t.links.iter_mut() {
            if l.topic == Topic::ActuatorCommand as u16 && l.consumer == NodeRole::Actuator as u16 {
                l.link_flags = aeroloop_schemas::LINK_MODELLED;
                l.frame = frame;
                l.status = status;
            }
        }
        t
    }

    #[test]
    fn a_long_network_hold_stays_held_after_the_frame_left_the_history() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut runner = NodeRunner::new(Box::new(Echo));
        let mut inbox = Inbox::for_node(&topo, NodeRole::Actuator);
        inbox.put(command(0, 0.5));
        let first = runner
            .step(&topo, &modelled_tick(&topo, 0, 0, link_status::NEW), &inbox)
            .unwrap();
        assert_eq!(
            first.outputs.surfaces.unwrap().header.flags & flags::INPUT_HELD,
            0
        );
        // The network holds frame 0 back for far longer than the history: every later frame
        // arrives over shared memory and pushes it out, yet it stays the held input, never lost.
        for k in 1..=(3 * HISTORY as u64) {
            inbox.put(command(k, k as f64));
            let tick = modelled_tick(&topo, k, 0, link_status::HELD);
            assert!(
                runner.ready(&topo, &tick, &inbox),
                "frame {k}: nothing to wait for"
            );
            let p = runner.step(&topo, &tick, &inbox).unwrap();
            let s = p.outputs.surfaces.unwrap();
            assert_eq!(s.u[0], 0.5, "frame {k}: frame 0's command is held");
            assert_ne!(s.header.flags & flags::INPUT_HELD, 0, "frame {k}: flagged");
            assert!(
                p.outputs.events.as_slice().is_empty(),
                "frame {k}: not lost"
            );
        }
        // A frame the network lost is told once per tick that says so.
        let k = 3 * HISTORY as u64 + 1;
        inbox.put(command(k, 9.0));
        let p = runner
            .step(
                &topo,
                &modelled_tick(&topo, k, 0, link_status::LOST),
                &inbox,
            )
            .unwrap();
        assert_eq!(p.outputs.surfaces.unwrap().u[0], 0.5);
        let codes: Vec<u32> = p.outputs.events.as_slice().iter().map(|e| e.code).collect();
        assert_eq!(codes, vec![event_code::INPUT_LOST]);
        // Then a delayed frame is delivered: looked up, fresh.
        let k = k + 1;
        inbox.put(command(k, 10.0));
        let p = runner
            .step(
                &topo,
                &modelled_tick(&topo, k, k - 1, link_status::NEW),
                &inbox,
            )
            .unwrap();
        let s = p.outputs.surfaces.unwrap();
        assert_eq!((s.u[0], s.header.flags & flags::INPUT_HELD), (9.0, 0));
    }

    #[test]
    fn an_ideal_model_on_a_slower_producer_reads_as_no_model() {
        use crate::time::network::{LinkContext, LinkSpec};
        use crate::time::Releases;
        // The controller at 100 Hz, the actuator at 1 kHz: its command is released again for
        // nine ticks out of ten, with or without a model, and never flagged held.
        let plain = Topology::new(1000.0, [1, 1, 1, 10, 1, 1], standard_links(), 1.0).unwrap();
        let ctx = LinkContext {
            base_dt_ns: 1_000_000,
            duration_s: 1.0,
            base_dir: std::path::Path::new("."),
        };
        let spec = LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Actuator);
        let topo = plain
            .clone()
            .with_network(vec![spec.plan(&ctx).unwrap()], 5)
            .unwrap();
        let mut releases = Releases::new(&topo).unwrap();
        let (mut a, mut b) = (
            NodeRunner::new(Box::new(Echo)),
            NodeRunner::new(Box::new(Echo)),
        );
        let mut inbox = Inbox::for_node(&topo, NodeRole::Actuator);
        for k in 0..200 {
            if k % 10 == 0 {
                inbox.put(command(k, k as f64));
            }
            let (ta, tb) = (plain.tick(k), releases.tick(&topo, k));
            let pa = a
                .step(&plain, &ta, &inbox)
                .unwrap()
                .outputs
                .surfaces
                .unwrap();
            let pb = b
                .step(&topo, &tb, &inbox)
                .unwrap()
                .outputs
                .surfaces
                .unwrap();
            assert_eq!(pa, pb, "frame {k}");
        }
        assert_eq!(a.counts(), b.counts());
    }

    #[test]
    fn a_republished_frame_carries_the_last_outputs_restamped_and_flagged() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut runner = NodeRunner::new(Box::new(Echo));
        assert!(
            runner.republish(&topo, &topo.tick(0)).is_none(),
            "nothing to publish again before the first step"
        );
        let mut inbox = Inbox::default();
        inbox.put(command(0, 0.5));
        let first = *runner.step(&topo, &topo.tick(0), &inbox).unwrap();
        runner.note_overrun(0.002);
        let again = *runner.republish(&topo, &topo.tick(1)).unwrap();
        let (a, b) = (
            first.outputs.surfaces.unwrap(),
            again.outputs.surfaces.unwrap(),
        );
        assert_eq!(b.u[0], a.u[0], "the same content");
        assert_eq!(
            (b.header.frame, b.header.seq),
            (1, 1),
            "stamped for frame 1"
        );
        assert_ne!(b.header.flags & flags::REPUBLISHED, 0);
        assert!(b.header.is_valid());
        assert!(
            again.outputs.events.as_slice().is_empty(),
            "events are not repeated"
        );
        assert_eq!(again.heartbeat.frame_done, 1);
        assert_eq!(again.heartbeat.overruns, 1);
        assert_eq!(again.heartbeat.steps, 1, "republishing is not a step");
        // The overrun's event comes with the next real step, once.
        inbox.put(command(2, 0.7));
        let next = *runner.step(&topo, &topo.tick(2), &inbox).unwrap();
        let codes: Vec<u32> = next
            .outputs
            .events
            .as_slice()
            .iter()
            .map(|e| e.code)
            .collect();
        assert_eq!(codes, vec![event_code::OVERRUN]);
    }

    #[test]
    fn waits_for_released_input_then_latches_and_holds() {
        let topo = Topology::new(1000.0, [1, 1, 1, 1, 1, 1], standard_links(), 1.0).unwrap();
        let mut runner = NodeRunner::new(Box::new(Echo));
        let mut inbox = Inbox::default();
        let tick0 = topo.tick(0);
        assert!(
            !runner.ready(&topo, &tick0, &inbox),
            "command of frame 0 not yet here"
        );
        inbox.put(command(0, 0.5));
        assert!(runner.ready(&topo, &tick0, &inbox));
        let p = runner.step(&topo, &tick0, &inbox).unwrap();
        let s = p.outputs.surfaces.unwrap();
        assert_eq!((s.u[0], s.header.seq, s.header.frame), (0.5, 0, 0));
        assert_eq!(p.heartbeat.frame_done, 0);
        // A NaN command for frame 1 is rejected: the last valid command is held and flagged.
        inbox.put(command(1, f64::NAN));
        let tick1 = topo.tick(1);
        assert!(
            runner.ready(&topo, &tick1, &inbox),
            "a rejected sample still counts as arrived"
        );
        let p = runner.step(&topo, &tick1, &inbox).unwrap();
        let s = p.outputs.surfaces.unwrap();
        assert_eq!(s.u[0], 0.5);
        assert_ne!(s.header.flags & flags::INPUT_HELD, 0);
        assert_eq!(
            p.outputs.events.as_slice()[0].code,
            event_code::INPUT_REJECTED
        );
        assert_eq!(
            (p.heartbeat.rejected_inputs, p.heartbeat.held_inputs),
            (1, 1)
        );
        assert_eq!(s.header.seq, 1);
    }
}
