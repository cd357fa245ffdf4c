//! The node runner: the part of a node shell that involves no I/O — input histories, the release
//! check, validation, latching of held inputs, header stamping and the heartbeat. The process shell
//! ([`crate::shell`]) and the in-process runner ([`crate::inprocess`]) both drive cores through it,
//! which is why the two modes produce the same records.
use crate::topology::Topology;
use aeroloop_schemas::{
    event_code, flags, health, severity, ActuatorCommand, Estimate, Event, Heartbeat, Inputs,
    NodeRole, Outputs, Sample, Sensors, StepCore, SurfacePositions, Tick, Topic, Validate,
};

/// Samples of one input topic remembered by a consumer (a link may release an older frame).
pub const HISTORY: usize = 16;

/// One remembered upstream sample, or the record that the sample for a frame arrived but failed
/// validation.
#[derive(Debug, Clone, Copy)]
struct Entry<T> {
    frame: u64,
    valid: bool,
    sample: T,
}

/// A fixed-size ring of the last [`HISTORY`] samples of one topic, by frame.
#[derive(Debug, Clone)]
pub struct History<T: Sample> {
    ring: [Option<Entry<T>>; HISTORY],
    next: usize,
}

impl<T: Sample> Default for History<T> {
    fn default() -> Self {
        History {
            ring: [None; HISTORY],
            next: 0,
        }
    }
}

impl<T: Sample> History<T> {
    fn insert(&mut self, frame: u64, valid: bool, sample: T) {
        self.ring[self.next] = Some(Entry {
            frame,
            valid,
            sample,
        });
        self.next = (self.next + 1) % HISTORY;
    }

    /// The entry for `frame`: `Some(Some(sample))` valid, `Some(None)` arrived but rejected.
    fn find(&self, frame: u64) -> Option<Option<T>> {
        self.ring
            .iter()
            .flatten()
            .find(|e| e.frame == frame)
            .map(|e| e.valid.then_some(e.sample))
    }
}

/// What a node has received, per input topic.
#[derive(Debug, Clone, Default)]
pub struct Inbox {
    sensors: History<Sensors>,
    estimate: History<Estimate>,
    command: History<ActuatorCommand>,
    surfaces: History<SurfacePositions>,
    rejected: u64,
    last_rejection: Option<(Topic, aeroloop_schemas::SampleError)>,
}

/// An input sample type a node can consume.
pub trait InputSample: Sample + Validate {
    /// This type's history in an inbox.
    fn history(inbox: &mut Inbox) -> &mut History<Self>;
    /// This type's history in an inbox, read-only.
    fn history_ref(inbox: &Inbox) -> &History<Self>;
    /// This type's slot in [`Inputs`].
    fn slot(inputs: &mut Inputs) -> &mut Option<Self>;
}

macro_rules! input_sample {
    ($ty:ty, $field:ident) => {
        impl InputSample for $ty {
            fn history(inbox: &mut Inbox) -> &mut History<Self> {
                &mut inbox.$field
            }
            fn history_ref(inbox: &Inbox) -> &History<Self> {
                &inbox.$field
            }
            fn slot(inputs: &mut Inputs) -> &mut Option<Self> {
                &mut inputs.$field
            }
        }
    };
}
input_sample!(Sensors, sensors);
input_sample!(Estimate, estimate);
input_sample!(ActuatorCommand, command);
input_sample!(SurfacePositions, surfaces);

impl Inbox {
    /// Files a received sample under its frame, validating it first; a sample that fails validation
    /// is remembered as rejected (so the consumer holds its last valid input instead of waiting).
    pub fn put<T: InputSample>(&mut self, sample: T) {
        let frame = sample.header().frame;
        let verdict = sample.validate().and_then(|()| {
            if sample.header().is_valid() {
                Ok(())
            } else {
                // The producer itself marked the sample invalid.
                Err(aeroloop_schemas::SampleError::OutOfRange {
                    topic: T::TOPIC,
                    field: "header.flags",
                    index: 0,
                    value: 0.0,
                })
            }
        });
        match verdict {
            Ok(()) => T::history(self).insert(frame, true, sample),
            Err(e) => {
                self.rejected += 1;
                self.last_rejection = Some((T::TOPIC, e));
                T::history(self).insert(frame, false, sample);
            }
        }
    }

    /// Inputs rejected by validation so far.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    fn arrived(&self, topic: Topic, frame: u64) -> bool {
        match topic {
            Topic::Sensors => self.sensors.find(frame).is_some(),
            Topic::Estimate => self.estimate.find(frame).is_some(),
            Topic::ActuatorCommand => self.command.find(frame).is_some(),
            Topic::SurfacePositions => self.surfaces.find(frame).is_some(),
            _ => true,
        }
    }
}

/// The stamped samples one step produced, ready to publish, in canonical order.
#[derive(Debug, Clone, Copy, Default)]
pub struct Produced {
    /// Data outputs of the step (only those the core produced).
    pub outputs: Outputs,
    /// The node's heartbeat for the frame.
    pub heartbeat: Heartbeat,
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

/// Drives one [`StepCore`] through the frames of a run.
pub struct NodeRunner {
    role: NodeRole,
    core: Box<dyn StepCore>,
    latched: Inputs,
    produced: Produced,
    seq: Sequences,
    last_step: Option<u64>,
    steps: u64,
    held: u64,
    reported_rejections: u64,
}

impl core::fmt::Debug for NodeRunner {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("NodeRunner")
            .field("role", &self.role)
            .field("steps", &self.steps)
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
    h.flags = flags::VALID | extra_flags;
    h.publish_wall_ns = 0;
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
            steps: 0,
            held: 0,
            reported_rejections: 0,
        }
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

    /// A heartbeat in `state` reporting `frame_done`.
    #[must_use]
    pub fn heartbeat(&mut self, state: u16, frame_done: u64) -> Heartbeat {
        heartbeat_of(
            self.role,
            &mut self.seq,
            state,
            frame_done,
            self.steps,
            self.reported_rejections,
            self.held,
            0,
        )
    }

    /// Whether every input released to this node in `tick` has arrived (validated or rejected).
    #[must_use]
    pub fn ready(&self, topology: &Topology, tick: &Tick, inbox: &Inbox) -> bool {
        topology
            .inputs_of(self.role)
            .all(|link| match tick.release(link.topic, self.role) {
                Some(frame) => inbox.arrived(link.topic, frame),
                None => true,
            })
    }

    /// Steps the core for `tick` if it is scheduled in it (the caller has checked [`Self::ready`]);
    /// returns the stamped outputs and heartbeat. A node not scheduled produces nothing.
    pub fn step(&mut self, topology: &Topology, tick: &Tick, inbox: &Inbox) -> Option<&Produced> {
        if !tick.runs(self.role) {
            return None;
        }
        let k = tick.header.frame;
        let mut held_now = false;
        for link in topology.inputs_of(self.role) {
            let released = tick.release(link.topic, self.role);
            let fresh = match link.topic {
                Topic::Sensors => latch::<Sensors>(&mut self.latched, inbox, released),
                Topic::Estimate => latch::<Estimate>(&mut self.latched, inbox, released),
                Topic::ActuatorCommand => {
                    latch::<ActuatorCommand>(&mut self.latched, inbox, released)
                }
                Topic::SurfacePositions => {
                    latch::<SurfacePositions>(&mut self.latched, inbox, released)
                }
                _ => true,
            };
            held_now |= !fresh;
        }
        if held_now {
            self.held += 1;
        }
        let time = topology.frame_time(self.role, k, self.last_step);
        let out = &mut self.produced.outputs;
        out.clear();
        self.core.step(&time, &self.latched, out);
        self.last_step = Some(k);
        self.steps += 1;
        let rejected_new = inbox.rejected().saturating_sub(self.reported_rejections);
        if rejected_new > 0 {
            let topic = inbox.last_rejection.map(|(t, _)| t as u16).unwrap_or(0);
            out.events.push(Event::new(
                severity::WARNING,
                event_code::INPUT_REJECTED,
                f64::from(topic),
                "input rejected",
            ));
            self.reported_rejections = inbox.rejected();
        }
        let t_ns = topology.time_ns(k);
        let extra = if held_now { flags::INPUT_HELD } else { 0 };
        let (role, seq) = (self.role, &mut self.seq);
        if let Some(s) = out.sensors.as_mut() {
            stamp(s, role, seq.take(Topic::Sensors), k, t_ns, extra);
        }
        if let Some(s) = out.estimate.as_mut() {
            stamp(s, role, seq.take(Topic::Estimate), k, t_ns, extra);
        }
        if let Some(s) = out.command.as_mut() {
            stamp(s, role, seq.take(Topic::ActuatorCommand), k, t_ns, extra);
        }
        if let Some(s) = out.surfaces.as_mut() {
            stamp(s, role, seq.take(Topic::SurfacePositions), k, t_ns, extra);
        }
        if let Some(s) = out.telemetry.as_mut() {
            stamp(
                s,
                role,
                seq.take(Topic::ControllerTelemetry),
                k,
                t_ns,
                extra,
            );
        }
        for e in out.events.as_mut_slice() {
            stamp(e, role, seq.take(Topic::Event), k, t_ns, 0);
        }
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        self.produced.heartbeat = heartbeat_of(
            role,
            seq,
            state,
            k,
            self.steps,
            self.reported_rejections,
            self.held,
            t_ns,
        );
        Some(&self.produced)
    }
}

/// Latches the released sample of `T` into `inputs`; returns false when the link released nothing
/// new and valid this tick (the last valid input is held).
fn latch<T: InputSample>(inputs: &mut Inputs, inbox: &Inbox, released: Option<u64>) -> bool {
    match released.and_then(|f| T::history_ref(inbox).find(f)) {
        Some(Some(sample)) => {
            *T::slot(inputs) = Some(sample);
            true
        }
        _ => false,
    }
}

/// Builds a stamped heartbeat.
#[allow(clippy::too_many_arguments)] // one call site per mode; a struct would only rename the fields
fn heartbeat_of(
    role: NodeRole,
    seq: &mut Sequences,
    state: u16,
    frame_done: u64,
    steps: u64,
    rejected: u64,
    held: u64,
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
    hb.steps = steps;
    hb.rejected_inputs = rejected;
    hb.held_inputs = held;
    hb
}

/// Heartbeats for nodes that are not step cores (the logger): the same stamping and counters.
#[derive(Debug, Default)]
pub struct HeartbeatSource {
    seq: Sequences,
    steps: u64,
}

impl HeartbeatSource {
    /// A heartbeat of `role` in `state` for `frame_done` (u64::MAX before the first frame).
    pub fn beat(&mut self, role: NodeRole, state: u16, frame_done: u64, time_ns: i64) -> Heartbeat {
        if frame_done != u64::MAX {
            self.steps += 1;
        }
        heartbeat_of(
            role,
            &mut self.seq,
            state,
            frame_done,
            self.steps,
            0,
            0,
            time_ns,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::{standard_links, Topology};
    use aeroloop_schemas::FrameTime;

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
