//! The step-core interface: what a component implements and what the runtime drives.
//!
//! A step core is a pure state machine: the node shell (or the in-process runner) hands it the
//! frame's time as a value and the inputs its links released, and it writes its outputs. It never
//! reads a clock, touches IPC, does I/O, allocates or blocks.
use crate::samples::Event;
use crate::topics::{Inputs, Outputs};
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
