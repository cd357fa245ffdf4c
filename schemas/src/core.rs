//! The step-core interface: what a component implements and what the runtime drives.
//!
//! A step core is a pure state machine: the node shell (or the in-process runner) hands it the
//! frame's time as a value and the inputs its links released, and it writes its outputs. It never
//! reads a clock, touches IPC, does I/O, allocates or blocks.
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
    /// Switches to the core's backup law — for a controller, its fixed baseline with adaptation
    /// off for good — before its first step (a restarted controller, `backup_law`). Returns
    /// whether the core has one; by default it has none.
    fn fall_back(&mut self) -> bool {
        false
    }
    /// Before each step: the sensor and surface faults injected from outside in force this
    /// frame ([`crate::Tick::part_faults`], for every role — a core takes those of the parts it
    /// owns, the plant its sensors' and the actuator its surfaces'); empty when none. A fault in
    /// the list that was not in the last one begins at this step, one missing from it ends. Like
    /// `step`, it must not allocate. By default a core owns no such part (the scheduler names
    /// only the parts the scenario gives the node).
    fn set_part_faults(&mut self, _faults: &[crate::PartFault]) {}
    /// After a step: writes what the core has learned into `out` — the part of its state a
    /// restart would otherwise lose and the loop cannot get back within a few frames (an adaptive
    /// law's weights and whether adaptation is on) — and returns how many entries it wrote.
    /// `None`: the core keeps no such state (or it does not fit `out`), and a successor starts
    /// cold. Like `step`, it must not allocate. By default a core keeps none.
    fn save_state(&self, _out: &mut [f64]) -> Option<usize> {
        None
    }
    /// Before the first step of a restarted core: takes up the state its predecessor saved
    /// ([`StepCore::save_state`]). Returns whether it did; a state of the wrong length or with a
    /// value the core cannot take (not finite, out of range) is refused and the core is left as
    /// built (cold). By default a core takes none.
    fn warm_start(&mut self, _values: &[f64]) -> bool {
        false
    }
}
