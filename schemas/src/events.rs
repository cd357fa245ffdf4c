//! The events one step may raise: a fixed-capacity queue, so that raising an event never allocates
//! inside a step; what does not fit is counted, not lost silently.
use crate::samples::Event;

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
