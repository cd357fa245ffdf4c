//! The events one step may raise: a fixed-capacity queue, so that raising an event never allocates
//! inside a step; what does not fit is counted, and [`EventQueue::close`] turns the count into
//! the step's last event, so it is not lost silently.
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
    /// Makes a loss visible: if events did not fit since the last clear, the last slot is
    /// replaced by `notice(n)`, with `n` the events not published (those dropped and the one
    /// replaced). Call it once, after the step's last push.
    pub fn close(&mut self, notice: impl FnOnce(u32) -> Event) {
        if self.dropped > 0 && self.len > 0 {
            let lost = self.dropped.saturating_add(1);
            self.events[self.len - 1] = notice(lost);
        }
    }
    /// Empties the queue.
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(code: u32) -> Event {
        Event {
            code,
            ..Event::default()
        }
    }

    #[test]
    fn events_past_the_capacity_are_counted_and_the_last_slot_says_how_many() {
        let mut q = EventQueue::default();
        for c in 0..(MAX_EVENTS_PER_STEP as u32 + 3) {
            q.push(event(c));
        }
        assert_eq!(q.dropped(), 3);
        q.close(|n| Event {
            value: f64::from(n),
            ..event(99)
        });
        let s = q.as_slice();
        assert_eq!(s.len(), MAX_EVENTS_PER_STEP);
        assert_eq!(s[MAX_EVENTS_PER_STEP - 1].code, 99);
        assert_eq!(
            s[MAX_EVENTS_PER_STEP - 1].value,
            4.0,
            "3 dropped and 1 replaced"
        );
        assert_eq!(s[0].code, 0);

        let mut fits = EventQueue::default();
        fits.push(event(1));
        fits.close(|_| event(99));
        assert_eq!(
            fits.as_slice()[0].code,
            1,
            "nothing dropped: nothing replaced"
        );
    }
}
