//! The step-core interface: what a component implements and what the runtime drives.
//!
//! A step core is a pure state machine: the node shell (or the in-process runner) hands it the
//! frame's time as a value and the inputs its links released, and it writes its outputs. It never
//! reads a clock, touches IPC, does I/O, allocates or blocks.
use crate::samples::*;
use crate::NodeRole;

/// The time of one frame, as values (no clock object is ever handed to a core).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameTime {
    /// The scheduler frame (tick number).
    pub frame: u64,
    /// Simulated time of the frame, seconds.
    pub t: f64,
    /// Time since this node's previous step, seconds (its rate group's period).
    pub dt: f64,
}

/// The inputs released to a node this frame: for every link it consumes, the sample the link
/// released (already validated), or the last valid one held; `None` until a first valid sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// From the plant.
    pub sensors: Option<Sensors>,
    /// From the estimator.
    pub estimate: Option<Estimate>,
    /// From the controller.
    pub command: Option<ActuatorCommand>,
    /// From the actuator.
    pub surfaces: Option<SurfacePositions>,
}

/// Capacity of the events one step may raise.
pub const MAX_EVENTS_PER_STEP: usize = 4;

/// A fixed-capacity queue of the events raised during one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventQueue {
    events: [Event; MAX_EVENTS_PER_STEP],
    len: usize,
    dropped: u32,
}

impl EventQueue {
    /// Queues an event; past the capacity the event is counted as dropped.
    pub fn push(&mut self, e: Event) {
        if self.len < MAX_EVENTS_PER_STEP {
            self.events[self.len] = e;
            self.len += 1;
        } else {
            self.dropped = self.dropped.saturating_add(1);
        }
    }
    /// The queued events.
    #[must_use]
    pub fn as_slice(&self) -> &[Event] {
        &self.events[..self.len]
    }
    /// The queued events, for the shell that stamps their headers.
    pub fn as_mut_slice(&mut self) -> &mut [Event] {
        &mut self.events[..self.len]
    }
    /// Events that did not fit since the last clear.
    #[must_use]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }
    /// Empties the queue.
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }
}

/// The outputs of one step. The core fills the payload of the samples it produces (the shell
/// stamps their headers: source, frame, sequence number, times, validity).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Plant output.
    pub sensors: Option<Sensors>,
    /// Estimator output.
    pub estimate: Option<Estimate>,
    /// Controller output.
    pub command: Option<ActuatorCommand>,
    /// Controller telemetry.
    pub telemetry: Option<ControllerTelemetry>,
    /// Actuator output.
    pub surfaces: Option<SurfacePositions>,
    /// Events raised during the step.
    pub events: EventQueue,
}

impl Outputs {
    /// Clears every output before a step.
    pub fn clear(&mut self) {
        self.sensors = None;
        self.estimate = None;
        self.command = None;
        self.telemetry = None;
        self.surfaces = None;
        self.events.clear();
    }
}

/// A block of the loop as a pure state machine.
///
/// Contract: `step` is called once per frame in which the node's rate group runs, with
/// monotonically increasing `time.frame`; it reads `inputs`, writes into `outputs` (cleared by the
/// caller) and returns. It must not allocate, block, read a clock or do I/O; a counting-allocator
/// test holds every core to this.
pub trait StepCore: Send {
    /// The role this core plays in the process group.
    fn role(&self) -> NodeRole;
    /// Advances the core by one frame.
    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs);
}
