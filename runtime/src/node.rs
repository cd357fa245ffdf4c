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
    frame: u64,
    arrival: Arrival,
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
    fn insert(&mut self, frame: u64, arrival: Arrival, sample: T) {
        self.ring[self.next] = Some(Entry {
            frame,
            arrival,
            sample,
        });
        self.next = (self.next + 1) % HISTORY;
    }

    /// What arrived for `frame`, with the sample.
    fn find(&self, frame: u64) -> Option<(Arrival, T)> {
        self.ring
            .iter()
            .flatten()
            .find(|e| e.frame == frame)
            .map(|e| (e.arrival, e.sample))
    }
}

/// What a node has received, per input topic.
#[derive(Debug, Clone, Default)]
pub struct Inbox {
    sensors: History<Sensors>,
    estimate: History<Estimate>,
    command: History<ActuatorCommand>,
    surfaces: History<SurfacePositions>,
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
    /// Files a received sample under its frame, validating it first. A sample that fails validation
    /// is remembered as rejected and one the producer marked "no output" as such, so the consumer
    /// holds its last valid input instead of waiting. Rejections are counted when a link releases
    /// the frame ([`NodeRunner::step`]), not here: arrival order must not show in the records.
    pub fn put<T: InputSample>(&mut self, sample: T) {
        let frame = sample.header().frame;
        let arrival = if sample.header().flags & flags::NO_OUTPUT != 0 {
            Arrival::NoOutput
        } else if sample.validate().is_ok() && sample.header().is_valid() {
            Arrival::Valid
        } else {
            Arrival::Rejected
        };
        T::history(self).insert(frame, arrival, sample);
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
    rejected: u64,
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
    // A "no output" placeholder stays invalid; everything else the core produced is valid.
    h.flags = if h.flags & flags::NO_OUTPUT != 0 {
        flags::NO_OUTPUT | extra_flags
    } else {
        flags::VALID | extra_flags
    };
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
            rejected: 0,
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
            self.rejected,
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
        let mut rejected_topic = None;
        for link in topology.inputs_of(self.role) {
            let released = tick.release(link.topic, self.role);
            let latched = match link.topic {
                Topic::Sensors => latch::<Sensors>(&mut self.latched, inbox, released),
                Topic::Estimate => latch::<Estimate>(&mut self.latched, inbox, released),
                Topic::ActuatorCommand => {
                    latch::<ActuatorCommand>(&mut self.latched, inbox, released)
                }
                Topic::SurfacePositions => {
                    latch::<SurfacePositions>(&mut self.latched, inbox, released)
                }
                _ => Latch::Fresh,
            };
            held_now |= latched != Latch::Fresh;
            if latched == Latch::Rejected {
                // Counted here, by released frame, so the count and the event land in the same
                // frame whatever the arrival order.
                self.rejected += 1;
                rejected_topic = Some(link.topic);
            }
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
        if let Some(topic) = rejected_topic {
            out.events.push(Event::new(
                severity::WARNING,
                event_code::INPUT_REJECTED,
                f64::from(topic as u16),
                "input rejected",
            ));
        }
        mark_missing_outputs(topology, self.role, out);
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
            self.rejected,
            self.held,
            t_ns,
        );
        Some(&self.produced)
    }
}

/// What a link gave a consumer this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Latch {
    /// A new valid sample.
    Fresh,
    /// Nothing new (no release, or the producer had no output): the last valid input is held.
    Held,
    /// The released sample failed validation: the last valid input is held.
    Rejected,
}

/// Latches the released sample of `T` into `inputs`.
fn latch<T: InputSample>(inputs: &mut Inputs, inbox: &Inbox, released: Option<u64>) -> Latch {
    match released.and_then(|f| T::history_ref(inbox).find(f)) {
        Some((Arrival::Valid, sample)) => {
            *T::slot(inputs) = Some(sample);
            Latch::Fresh
        }
        Some((Arrival::Rejected, _)) => Latch::Rejected,
        Some((Arrival::NoOutput, _)) | None => Latch::Held,
    }
}

/// For every linked topic `role` produces but the core left empty this step, a blank sample
/// flagged [`flags::NO_OUTPUT`] (and not valid): consumers waiting for the frame then go on and hold
/// their last valid input, instead of waiting for a sample that will never come.
fn mark_missing_outputs(topology: &Topology, role: NodeRole, out: &mut Outputs) {
    fn blank<T: Sample>(role: NodeRole) -> Option<T> {
        let mut s = T::blank(role);
        s.header_mut().flags = flags::NO_OUTPUT;
        Some(s)
    }
    for link in topology
        .links()
        .iter()
        .filter(|l| l.topic.producer() == Some(role))
    {
        match link.topic {
            Topic::Sensors if out.sensors.is_none() => out.sensors = blank(role),
            Topic::Estimate if out.estimate.is_none() => out.estimate = blank(role),
            Topic::ActuatorCommand if out.command.is_none() => out.command = blank(role),
            Topic::SurfacePositions if out.surfaces.is_none() => out.surfaces = blank(role),
            _ => {}
        }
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
